//! Content-addressed objects over a backend: BLAKE3 of the canonical bytes names
//! them, zstd shrinks them, and every read re-hashes what it decompressed.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use twinvault_schema::{ObjectId, StoredRecord, decode_record, encode_record};

use crate::backend::ObjectBackend;
use crate::{Result, StoreError};

/// zstd level: 1 keeps writes close to raw-disk speed; field bricks gain little
/// from higher levels.
const DEFAULT_LEVEL: i32 = 1;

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
}

impl Objects {
    pub fn new(backend: Arc<dyn ObjectBackend>) -> Self {
        Self {
            backend,
            level: DEFAULT_LEVEL,
            stats: Arc::default(),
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
        let mut pending: Vec<(ObjectId, Vec<u8>)> = Vec::new();
        for bytes in items {
            let id = ObjectId::of(bytes);
            ids.push(id);
            if pending.iter().any(|(p, _)| *p == id) || self.backend.contains(&id)? {
                continue;
            }
            let stored =
                zstd::bulk::compress(bytes, self.level).map_err(|e| StoreError::Backend {
                    backend: self.backend.location(None),
                    reason: format!("compressing {id}: {e}"),
                })?;
            pending.push((id, stored));
        }
        if pending.is_empty() {
            return Ok(ids);
        }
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
