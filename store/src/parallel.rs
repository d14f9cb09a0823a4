//! Work split over scoped threads, for batches whose parts are independent.

use crate::{Result, StoreError};

/// Runs `work` on up to `threads` contiguous chunks of `items` at once and
/// returns the chunks' results in order; a panicking thread becomes an error
/// naming `backend` and `what` the thread was doing.
pub(crate) fn map_chunks<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    backend: impl Fn() -> String,
    what: &str,
    work: impl Fn(&[T]) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    if threads <= 1 || items.len() <= 1 {
        return Ok(vec![work(items)?]);
    }
    let chunk = items.len().div_ceil(threads);
    let work = &work;
    std::thread::scope(|scope| {
        let handles: Vec<_> = items
            .chunks(chunk)
            .map(|part| scope.spawn(move || work(part)))
            .collect();
        handles
            .into_iter()
            .map(|handle| {
                handle.join().map_err(|_| StoreError::Backend {
                    backend: backend(),
                    reason: format!("a thread {what} panicked"),
                })?
            })
            .collect()
    })
}
