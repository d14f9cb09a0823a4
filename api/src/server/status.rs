//! The one place store errors become gRPC statuses, and the helpers that name the
//! offending request field in a status message.

use tonic::{Code, Status};
use twinvault_store::StoreError;

/// Maps a store error to the status a client should act on.
pub(crate) fn from_store(e: StoreError) -> Status {
    let code = match &e {
        StoreError::UnknownAsset(_) | StoreError::UnknownRev { .. } | StoreError::UnknownJob(_) => {
            Code::NotFound
        }
        StoreError::JobEnded { .. } => Code::FailedPrecondition,
        StoreError::InvalidInput { .. } | StoreError::Schema(_) => Code::InvalidArgument,
        StoreError::AssetExists(_) | StoreError::TagExists { .. } => Code::AlreadyExists,
        StoreError::StaleRef { .. } => Code::Aborted,
        StoreError::Corrupt { .. }
        | StoreError::MissingObject(_)
        | StoreError::Record { .. }
        | StoreError::DanglingReference { .. }
        | StoreError::AuditChain { .. } => Code::DataLoss,
        _ => Code::Internal,
    };
    Status::new(code, e.to_string())
}

/// Maps a diagnosis error: bad input is the caller's, the rest the server's.
pub(crate) fn from_diagnose(e: twinvault_diagnose::Error) -> Status {
    use twinvault_diagnose::Error as E;
    let code = match &e {
        E::Invalid { .. } => Code::InvalidArgument,
        E::NotBuilt { .. } => Code::Unimplemented,
        E::Backend { .. } => Code::Unavailable,
        E::Io { .. } | E::Image { .. } => Code::Internal,
    };
    Status::new(code, e.to_string())
}

/// Maps an error of a CLI command reused by a handler: the store's and the
/// diagnosis's keep their codes; the command's own refusals (no epochs yet)
/// are unmet preconditions.
pub(crate) fn from_command(e: anyhow::Error) -> Status {
    match e.downcast::<StoreError>() {
        Ok(store) => from_store(store),
        Err(e) => match e.downcast::<twinvault_diagnose::Error>() {
            Ok(diagnose) => from_diagnose(diagnose),
            Err(e) => Status::failed_precondition(format!("{e:#}")),
        },
    }
}

/// INVALID_ARGUMENT naming `field`.
pub(crate) fn invalid(field: &str, reason: impl std::fmt::Display) -> Status {
    Status::invalid_argument(format!("{field}: {reason}"))
}

/// A required string field left empty.
pub(crate) fn required<'a>(field: &str, value: &'a str) -> Result<&'a str, Status> {
    if value.is_empty() {
        Err(invalid(field, "required"))
    } else {
        Ok(value)
    }
}

/// Runs blocking store work off the async workers: writes (they flush), object
/// reads and long computations. Index reads that sled answers from its page
/// cache in microseconds run in place instead, since the hop to the blocking
/// pool costs more than the read (`bench api`: ~8 k → ~14 k requests/s).
pub(crate) async fn blocking<T, F>(f: F) -> Result<T, Status>
where
    F: FnOnce() -> Result<T, Status> + Send + 'static,
    T: Send + 'static,
{
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| Status::internal(format!("worker: {e}")))?
}
