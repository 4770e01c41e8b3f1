//! Errors raised while loading and validating a vehicle. Each names the file, the field and the value.

use std::path::PathBuf;

/// A vehicle file or map that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    /// (The OS reason is the source: printed once, after this, in the error chain.)
    #[error("{file}: cannot read")]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not well-formed (TOML or CSV syntax, missing column, not a number).
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    /// A value parsed but is physically or structurally unacceptable.
    #[error("{file}: field `{field}` = {value}: {reason}")]
    Invalid {
        file: PathBuf,
        field: String,
        value: String,
        reason: String,
    },
}

impl ModelError {
    pub(crate) fn invalid(
        file: impl Into<PathBuf>,
        field: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        ModelError::Invalid {
            file: file.into(),
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
