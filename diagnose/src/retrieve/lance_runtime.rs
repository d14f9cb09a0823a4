//! The async runtime LanceDB's calls run on, so the knowledge index's callers stay
//! synchronous. Futures are spawned on one process-wide runtime of its own and
//! the caller waits for the result without entering a runtime, so a call from a
//! plain thread, a `spawn_blocking` thread or even a server's worker thread never
//! hits tokio's "cannot start a runtime from within a runtime" panic.

use std::future::Future;
use std::sync::OnceLock;

use tokio::runtime::{Builder, Runtime};

use crate::{Error, Result};

/// Worker threads of the LanceDB runtime: searches are short and CI has two cores.
const WORKERS: usize = 2;

/// The error of the LanceDB backend with `reason`.
pub(crate) fn lance_error(reason: impl std::fmt::Display) -> Error {
    Error::Backend {
        backend: "knowledge index (LanceDB)".into(),
        reason: reason.to_string(),
    }
}

fn runtime() -> Result<&'static Runtime> {
    static RUNTIME: OnceLock<std::result::Result<Runtime, String>> = OnceLock::new();
    RUNTIME
        .get_or_init(|| {
            Builder::new_multi_thread()
                .worker_threads(WORKERS)
                .thread_name("twinvault-lance")
                .enable_all()
                .build()
                .map_err(|e| e.to_string())
        })
        .as_ref()
        .map_err(|e| lance_error(format!("starting its runtime: {e}")))
}

/// Runs `future` on the LanceDB runtime and waits for its output.
pub(crate) fn run<F, T>(future: F) -> Result<T>
where
    F: Future<Output = Result<T>> + Send + 'static,
    T: Send + 'static,
{
    let task = runtime()?.spawn(future);
    // A plain executor parks this thread; it enters no tokio runtime, so it nests anywhere.
    futures::executor::block_on(task).map_err(|e| lance_error(format!("its task failed: {e}")))?
}
