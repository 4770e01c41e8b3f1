//! Errors for routes, importers and the provider. Each names the file (or input), row and value.

/// A route or route file that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RouteError {
    /// A malformed or out-of-range value in an input file.
    #[error("{file}: row {row}: `{field}` = {value:?}: {reason}")]
    BadValue {
        file: String,
        row: usize,
        field: String,
        value: String,
        reason: String,
    },
    /// A structural problem with an input (missing column, no rows, unreadable file).
    #[error("{file}: {reason}")]
    BadInput { file: String, reason: String },
    /// A route parameter out of range.
    #[error("route parameter `{field}` = {value}: {reason}")]
    BadParameter {
        field: String,
        value: String,
        reason: String,
    },
}

impl RouteError {
    pub(crate) fn param(field: &str, value: impl ToString, reason: impl Into<String>) -> Self {
        RouteError::BadParameter {
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    pub(crate) fn input(file: &str, reason: impl Into<String>) -> Self {
        RouteError::BadInput {
            file: file.to_string(),
            reason: reason.into(),
        }
    }
}
