//! `[bounds]` settings of a scenario file.

use serde::{Deserialize, Serialize};

/// How `rled bounds` samples and fits (placeholder until the bounds issue lands).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct BoundsSettings {}
