use std::path::{Path, PathBuf};

/// Why an input was refused. Every variant names the file; most name the field
/// and say why, because the message reaches whoever has to fix the file.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    #[error("{}: {field}: {reason}", file.display())]
    Invalid {
        file: PathBuf,
        field: String,
        reason: String,
    },
    #[error("{}: {source}", file.display())]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Store(#[from] twinvault_store::StoreError),
}

impl IngestError {
    /// `file`'s `field` is wrong for `reason`.
    pub fn invalid(file: &Path, field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            file: file.to_path_buf(),
            field: field.into(),
            reason: reason.into(),
        }
    }

    pub fn io(file: &Path, source: std::io::Error) -> Self {
        Self::Io {
            file: file.to_path_buf(),
            source,
        }
    }
}

pub type Result<T, E = IngestError> = std::result::Result<T, E>;
