//! Monte-Carlo and worst-case verification (`[verify]` settings).

use serde::{Deserialize, Serialize};

/// `[verify]` settings of a scenario file (placeholder until the verify issue lands).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct VerifySettings {}
