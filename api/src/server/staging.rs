//! Resumable uploads on disk: one `.part` file per (asset, file hash) under the
//! store's `staging/uploads/`, appended chunk by chunk and synced, so that what a
//! dropped connection delivered survives; a complete file becomes an object.

use std::collections::HashSet;
use std::fs::{self, OpenOptions};
use std::io::Write;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use tonic::Status;
use twinvault_schema::ObjectId;
use twinvault_store::Store;

use super::status::{from_store, invalid};

/// Largest chunk a client may send.
pub const MAX_CHUNK: usize = 1 << 20;
/// Largest file an upload accepts.
pub const MAX_FILE: u64 = 1 << 32;

pub(crate) fn part_path(store: &Store, asset: &str, file_hash: &str) -> PathBuf {
    store
        .root()
        .join("staging")
        .join("uploads")
        .join(asset)
        .join(format!("{file_hash}.part"))
}

/// Bytes of the file the server holds: its size once stored as an object.
pub(crate) fn received(store: &Store, asset: &str, hash: &ObjectId) -> Result<(u64, bool), Status> {
    if let Some(bytes) = store.objects().try_get(hash).map_err(from_store)? {
        return Ok((bytes.len() as u64, true));
    }
    let part = part_path(store, asset, &hash.to_hex());
    Ok((fs::metadata(&part).map(|m| m.len()).unwrap_or(0), false))
}

/// What appending a chunk did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Appended {
    /// Bytes held so far; the file is not complete.
    Partial(u64),
    /// Every byte arrived, the hash checked, and the file is an object.
    Stored(u64),
}

/// Appends `data`, which starts at `offset` of the file, to its part file; bytes
/// the server already holds are skipped (a resent stream), a gap is refused.
pub(crate) fn append(
    store: &Store,
    asset: &str,
    hash: &ObjectId,
    file_size: u64,
    offset: u64,
    data: &[u8],
) -> Result<Appended, Status> {
    let (have, complete) = received(store, asset, hash)?;
    if complete {
        return Ok(Appended::Stored(have));
    }
    if offset > have {
        return Err(Status::failed_precondition(format!(
            "offset: {offset}, but the server holds {have} bytes of {}; resume from UploadStatus",
            hash.to_hex()
        )));
    }
    let path = part_path(store, asset, &hash.to_hex());
    let skip = (have - offset) as usize;
    if skip < data.len() {
        let io = |e: std::io::Error| Status::internal(format!("{}: {e}", path.display()));
        if let Some(dir) = path.parent() {
            fs::create_dir_all(dir).map_err(io)?;
        }
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(io)?;
        file.write_all(&data[skip..]).map_err(io)?;
        file.sync_data().map_err(io)?;
    }
    let have = have.max(offset + data.len() as u64);
    if have < file_size {
        return Ok(Appended::Partial(have));
    }
    finish(store, &path, hash).map(|()| Appended::Stored(have))
}

/// Checks the whole file's hash and stores it; a mismatch discards the part file,
/// so nothing of a corrupt file is kept.
fn finish(store: &Store, path: &PathBuf, hash: &ObjectId) -> Result<(), Status> {
    let bytes = fs::read(path).map_err(|e| Status::internal(format!("{}: {e}", path.display())))?;
    let actual = ObjectId::of(&bytes);
    if actual != *hash {
        let _ = fs::remove_file(path);
        return Err(Status::data_loss(format!(
            "file_hash: the file's bytes hash to {}, not {}; its upload was discarded",
            actual.to_hex(),
            hash.to_hex()
        )));
    }
    store.objects().put(&bytes).map_err(from_store)?;
    let _ = fs::remove_file(path);
    Ok(())
}

/// Parses a hex BLAKE3 hash named `field`.
pub(crate) fn parse_hash(field: &str, hex_text: &str) -> Result<ObjectId, Status> {
    let bytes = hex::decode(hex_text).map_err(|_| invalid(field, "not hex"))?;
    ObjectId::from_slice(&bytes).map_err(|_| invalid(field, "not a 32-byte BLAKE3 hash"))
}

/// Files being uploaded now: one stream per file at a time.
#[derive(Debug, Default, Clone)]
pub(crate) struct Active(Arc<Mutex<HashSet<PathBuf>>>);

/// Holds a file's upload slot until dropped.
#[derive(Debug)]
pub(crate) struct Slot {
    active: Active,
    path: PathBuf,
}

impl Active {
    pub(crate) fn take(&self, path: PathBuf) -> Result<Slot, Status> {
        let mut set = self.0.lock().unwrap_or_else(|p| p.into_inner());
        if !set.insert(path.clone()) {
            return Err(Status::aborted(
                "file_hash: another stream is uploading this file",
            ));
        }
        Ok(Slot {
            active: self.clone(),
            path,
        })
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        let mut set = self.active.0.lock().unwrap_or_else(|p| p.into_inner());
        set.remove(&self.path);
    }
}
