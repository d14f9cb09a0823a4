//! The crate's one error type: bad input names the file (or input), the field and the reason.

use std::path::PathBuf;

/// Everything diagnosis can refuse or fail at.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An image could not be decoded or encoded.
    #[error("{}: {reason}", path.display())]
    Image { path: PathBuf, reason: String },
    /// Input that is readable but wrong: `input: field: reason`.
    #[error("{input}: {field}: {reason}")]
    Invalid {
        input: String,
        field: String,
        reason: String,
    },
    /// A report, retrieval or segmentation backend (a chat endpoint, a model on
    /// ONNX Runtime) is missing, failed or answered something unusable.
    #[error("backend {backend}: {reason}")]
    Backend { backend: String, reason: String },
    /// A backend or feature that this build does not have yet.
    #[error("{what} is not built yet: {hint}")]
    NotBuilt { what: String, hint: String },
}

impl Error {
    /// Bad input: `input` names the file or argument, `field` the part of it.
    pub fn invalid(
        input: impl Into<String>,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Error::Invalid {
            input: input.into(),
            field: field.into(),
            reason: reason.into(),
        }
    }

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, Error>;
