//! Content-addressed objects over a backend: BLAKE3 of the canonical bytes names
//! them, zstd shrinks them, and every read re-hashes what it decompressed.

use std::collections::BTreeSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use twinvault_schema::{ObjectId, StoredRecord, decode_record, encode_record};

use crate::backend::ObjectBackend;
use crate::parallel::map_chunks;
use crate::{Result, StoreError};

/// zstd level: 1 keeps writes close to raw-disk speed; field bricks gain little
/// from higher levels.
const DEFAULT_LEVEL: i32 = 1;

/// Below this many bytes a batch compresses on one thread; spawning costs more.
const PARALLEL_BYTES: usize = 256 << 10;

/// What this handle has written since it was opened.
#[derive(Debug, Default)]
pub struct WriteStats {
    objects: AtomicU64,
    stored_bytes: AtomicU64,
}

impl WriteStats {
    pub fn objects(&self) -> u64 {
        self.objects.load(Ordering::Relaxed)
    }

    /// Bytes that reached the backend (compressed).
    pub fn stored_bytes(&self) -> u64 {
        self.stored_bytes.load(Ordering::Relaxed)
    }
}

#[derive(Debug, Clone)]
pub struct Objects {
    backend: Arc<dyn ObjectBackend>,
    level: i32,
    stats: Arc<WriteStats>,
    /// Cores to compress on, read once: the lookup costs syscalls.
    threads: usize,
}

impl Objects {
    pub fn new(backend: Arc<dyn ObjectBackend>) -> Self {
        Self {
            backend,
            level: DEFAULT_LEVEL,
            stats: Arc::default(),
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }

    pub fn backend(&self) -> &Arc<dyn ObjectBackend> {
        &self.backend
    }

    pub fn stats(&self) -> &WriteStats {
        &self.stats
    }

    /// Stores `bytes`; storing bytes that are already there writes nothing.
    pub fn put(&self, bytes: &[u8]) -> Result<ObjectId> {
        let ids = self.put_many([bytes])?;
        Ok(ids[0])
    }

    /// Stores several objects with one durable batch; ids in input order.
    pub fn put_many<'a>(&self, items: impl IntoIterator<Item = &'a [u8]>) -> Result<Vec<ObjectId>> {
        let mut ids = Vec::new();
        let mut fresh: Vec<(ObjectId, &[u8])> = Vec::new();
        let mut queued = BTreeSet::new();
        for bytes in items {
            let id = ObjectId::of(bytes);
            ids.push(id);
            if !queued.contains(&id) && !self.backend.contains(&id)? {
                queued.insert(id);
                fresh.push((id, bytes));
            }
        }
        if fresh.is_empty() {
            return Ok(ids);
        }
        let pending = self.compress_all(&fresh)?;
        let batch: Vec<(ObjectId, &[u8])> =
            pending.iter().map(|(id, s)| (*id, s.as_slice())).collect();
        let written = self.backend.put_many(&batch)?;
        self.stats
            .objects
            .fetch_add(written as u64, Ordering::Relaxed);
        let stored: u64 = pending.iter().map(|(_, s)| s.len() as u64).sum();
        self.stats.stored_bytes.fetch_add(stored, Ordering::Relaxed);
        Ok(ids)
    }

    /// Compresses on every core: a batch's compression then costs less than its
    /// fsyncs, which are what a write is waiting on.
    fn compress_all(&self, fresh: &[(ObjectId, &[u8])]) -> Result<Vec<(ObjectId, Vec<u8>)>> {
        let compress = |(id, bytes): &(ObjectId, &[u8])| {
            zstd::bulk::compress(bytes, self.level)
                .map(|stored| (*id, stored))
                .map_err(|e| StoreError::Backend {
                    backend: self.backend.location(None),
                    reason: format!("compressing {id}: {e}"),
                })
        };
        let total: usize = fresh.iter().map(|(_, b)| b.len()).sum();
        let threads = self.threads;
        if threads == 1 || total < PARALLEL_BYTES {
            return fresh.iter().map(compress).collect();
        }
        let parts = map_chunks(
            fresh,
            threads,
            || self.backend.location(None),
            "compressing objects",
            |part| part.iter().map(compress).collect::<Result<Vec<_>>>(),
        )?;
        Ok(parts.into_iter().flatten().collect())
    }

    pub fn put_record<R: StoredRecord>(&self, record: &R) -> Result<ObjectId> {
        self.put(&encode_record(record))
    }

    pub fn contains(&self, id: &ObjectId) -> Result<bool> {
        self.backend.contains(id)
    }

    /// The canonical bytes of `id`, verified against the id.
    pub fn get(&self, id: &ObjectId) -> Result<Vec<u8>> {
        let stored = self
            .backend
            .get(id)?
            .ok_or(StoreError::MissingObject(*id))?;
        self.decode_stored(id, &stored)
    }

    /// Like [`Objects::get`] but `None` when absent.
    pub fn try_get(&self, id: &ObjectId) -> Result<Option<Vec<u8>>> {
        match self.backend.get(id)? {
            Some(stored) => self.decode_stored(id, &stored).map(Some),
            None => Ok(None),
        }
    }

    fn decode_stored(&self, id: &ObjectId, stored: &[u8]) -> Result<Vec<u8>> {
        let corrupt = |reason: String| StoreError::Corrupt {
            id: *id,
            location: self.backend.location(Some(id)),
            reason,
        };
        let bytes = zstd::stream::decode_all(stored)
            .map_err(|e| corrupt(format!("cannot decompress ({e}); truncated or damaged")))?;
        let actual = ObjectId::of(&bytes);
        if actual != *id {
            return Err(corrupt(format!("content hashes to {actual}")));
        }
        Ok(bytes)
    }

    pub fn get_record<R: StoredRecord>(&self, id: &ObjectId) -> Result<R> {
        let bytes = self.get(id)?;
        decode_record(&bytes).map_err(|source| StoreError::Record { id: *id, source })
    }
}
