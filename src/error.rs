//! The one error type of the `rled` crate, with the evidence as data: which setting,
//! argument or file, the value as written, and why. Its text is what the command line
//! prints after `error: ` (exit code 2); the Python module maps the variants to its
//! exception classes.

use rled_synth::SynthError;
use std::path::{Path, PathBuf};

/// An error of the `rled` library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A setting, argument or environment variable that cannot be used:
    /// `field = value: reason`.
    #[error(transparent)]
    Input(#[from] SynthError),
    /// An argument or setting named as it is given rather than assigned: a flag and its
    /// value, `--out x.json: reason`, or a setting without one value (a limit, a missing
    /// periodic reference), `verify.samples: reason` (`value` is empty), or none at all
    /// (`no shard reports given`: `field` and `value` are empty).
    #[error("{}", argument_text(.0))]
    Argument(SynthError),
    /// A file or directory that cannot be read, written or created, or that is not what it
    /// should be (a scenario that does not parse, `not an rled verify report`).
    #[error("{message}")]
    File {
        /// The file or directory.
        path: PathBuf,
        /// Why it cannot be used.
        reason: String,
        /// The operating system's error, if one was the cause.
        #[source]
        source: Option<std::io::Error>,
        /// The whole message, naming the path and the reason.
        message: String,
    },
    /// A document given as text (not a file) that does not parse: the parser's reason.
    #[error("{0}")]
    Parse(String),
    /// An inner error in a context: `examples/x.toml: …`, `shard 2: …`. The kind and the
    /// evidence are the inner error's.
    #[error("{context}: {inner}")]
    Context {
        /// What the inner error is about.
        context: String,
        /// The error itself.
        inner: Box<Error>,
    },
    /// JSON that cannot be read into, or written from, a value.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A figure that cannot be drawn.
    #[error(transparent)]
    Figure(#[from] rled_reports::FigureError),
    /// A value that cannot be written as TOML.
    #[error(transparent)]
    Toml(#[from] toml::ser::Error),
    /// A state the program should not reach (a bug, not a mistake of the user).
    #[error("{0}")]
    Internal(String),
}

/// A `Result` of the `rled` library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

fn argument_text(e: &SynthError) -> String {
    if e.field.is_empty() && e.value.is_empty() {
        e.reason.clone()
    } else if e.value.is_empty() {
        format!("{}: {}", e.field, e.reason)
    } else {
        format!("{} {}: {}", e.field, e.value, e.reason)
    }
}

impl Error {
    /// A setting that cannot be used: `field = value: reason`.
    pub fn input(
        field: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        Self::Input(SynthError::new(field, value, reason))
    }

    /// A flag and its value that cannot be used: `flag value: reason`.
    pub fn argument(
        flag: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        Self::Argument(SynthError::new(flag, value, reason))
    }

    /// A setting without one value that cannot be used: `field: reason`.
    pub fn setting(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Argument(SynthError::new(field, "", reason))
    }

    /// A file that cannot be used, with the whole message.
    pub fn file(
        path: impl AsRef<Path>,
        reason: impl Into<String>,
        source: Option<std::io::Error>,
        message: impl Into<String>,
    ) -> Self {
        Self::File {
            path: path.as_ref().to_path_buf(),
            reason: reason.into(),
            source,
            message: message.into(),
        }
    }

    /// `doing path: e`, e.g. `cannot read scenario file x.toml: No such file or directory`.
    pub fn io(doing: &str, path: impl AsRef<Path>, e: std::io::Error) -> Self {
        let path = path.as_ref();
        let reason = e.to_string();
        let message = format!("{doing} {}: {reason}", path.display());
        Self::file(path, reason, Some(e), message)
    }

    /// `flag path: reason`: the path given to `flag` (`--out`) cannot be used.
    pub fn output(flag: &str, path: impl AsRef<Path>, reason: impl Into<String>) -> Self {
        let path = path.as_ref();
        let reason = reason.into();
        let message = format!("{flag} {}: {reason}", path.display());
        Self::file(path, reason, None, message)
    }

    /// `path: reason`: a file that is not what it should be.
    pub fn invalid(path: impl AsRef<Path>, reason: impl Into<String>) -> Self {
        let path = path.as_ref();
        let reason = reason.into();
        let message = format!("{}: {reason}", path.display());
        Self::file(path, reason, None, message)
    }

    /// This error in a context: `context: self`.
    pub fn context(self, context: impl Into<String>) -> Self {
        Self::Context {
            context: context.into(),
            inner: Box::new(self),
        }
    }

    /// The error under every context.
    pub fn innermost(&self) -> &Error {
        match self {
            Self::Context { inner, .. } => inner.innermost(),
            e => e,
        }
    }

    /// The setting, argument or variable of an input error (under any context), as
    /// `(field, value, reason)`.
    pub fn evidence(&self) -> Option<&SynthError> {
        match self.innermost() {
            Self::Input(e) | Self::Argument(e) => Some(e),
            _ => None,
        }
    }
}

impl From<std::string::FromUtf8Error> for Error {
    fn from(e: std::string::FromUtf8Error) -> Self {
        Self::Internal(format!("not UTF-8: {e}"))
    }
}

/// Put an error in a context (`.context("x.toml")`), as for any error convertible into
/// [`Error`].
pub trait Context<T> {
    /// `context: error`.
    fn context(self, context: impl Into<String>) -> Result<T>;
    /// `context(): error`, the context built only on error.
    fn with_context<C: Into<String>>(self, context: impl FnOnce() -> C) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, context: impl Into<String>) -> Result<T> {
        self.map_err(|e| e.into().context(context))
    }

    fn with_context<C: Into<String>>(self, context: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| e.into().context(context()))
    }
}
