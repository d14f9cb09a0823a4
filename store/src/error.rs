use std::path::PathBuf;

use twinvault_schema::{ObjectId, SchemaError};

/// Everything the store can refuse or fail at. Messages name the file or record,
/// the field and the reason, because they reach an operator's terminal.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{path}: not a twinvault store ({reason}); run `twinvault init` to create one")]
    NotAStore { path: PathBuf, reason: String },
    #[error("{path}: a twinvault store already exists")]
    AlreadyExists { path: PathBuf },
    #[error("{path}: store format {found} is newer than this build's {supported}")]
    FutureFormat {
        path: PathBuf,
        found: u32,
        supported: u32,
    },
    #[error("object {id} is corrupt at {location}: {reason}")]
    Corrupt {
        id: ObjectId,
        location: String,
        reason: String,
    },
    #[error("object {0} is missing")]
    MissingObject(ObjectId),
    #[error("object {id}: {source}")]
    Record {
        id: ObjectId,
        #[source]
        source: SchemaError,
    },
    #[error(transparent)]
    Schema(#[from] SchemaError),
    #[error("asset {0:?} does not exist")]
    UnknownAsset(String),
    #[error("asset {0:?} already exists")]
    AssetExists(String),
    #[error("job {0} does not exist")]
    UnknownJob(String),
    #[error("job {job} has already ended ({state})")]
    JobEnded { job: String, state: String },
    #[error("{field}: {reason}")]
    InvalidInput { field: String, reason: String },
    #[error("{what} {name:?} does not resolve to a version of asset {asset:?}")]
    UnknownRev {
        what: &'static str,
        asset: String,
        name: String,
    },
    #[error("tag {name:?} of asset {asset:?} already exists (points at {target}); tags never move")]
    TagExists {
        asset: String,
        name: String,
        target: ObjectId,
    },
    #[error("version {version} references missing {what} {target}")]
    DanglingReference {
        version: String,
        what: &'static str,
        target: ObjectId,
    },
    #[error(
        "ref {name:?} of asset {asset:?} moved to {actual} while this commit expected {expected}; reload and retry"
    )]
    StaleRef {
        asset: String,
        name: String,
        expected: String,
        actual: String,
    },
    #[error("signature on version {version} by {party:?} does not verify: {reason}")]
    BadSignature {
        version: ObjectId,
        party: String,
        reason: String,
    },
    #[error("audit chain broken at entry {seq}: {reason}")]
    AuditChain { seq: u64, reason: String },
    #[error("index: {0}")]
    Index(#[from] sled::Error),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("object backend {backend}: {reason}")]
    Backend { backend: String, reason: String },
    #[error("parquet export of {table}: {reason}")]
    Export { table: String, reason: String },
}

impl StoreError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidInput {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Transactions that never abort fail only in storage.
impl From<sled::transaction::TransactionError<std::convert::Infallible>> for StoreError {
    fn from(e: sled::transaction::TransactionError<std::convert::Infallible>) -> Self {
        match e {
            sled::transaction::TransactionError::Storage(e) => e.into(),
            sled::transaction::TransactionError::Abort(never) => match never {},
        }
    }
}

/// The result of a transaction closure that never aborts.
pub(crate) type Unabortable =
    sled::transaction::ConflictableTransactionResult<(), std::convert::Infallible>;

pub type Result<T, E = StoreError> = std::result::Result<T, E>;
