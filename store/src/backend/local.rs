//! The default backend: one file per object, `objects/<64 hex digits>`.
//!
//! A write goes to a temporary file in `objects/tmp/`, is fsynced and renamed into
//! place; the folder is fsynced once per batch, so an object is either absent or
//! whole after a crash. The folder is flat on purpose: with fan-out folders a batch
//! of k objects needs up to k folder syncs, which costs more than the writes
//! (ext4 and XFS index large folders, so lookups stay fast).

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::SystemTime;

use twinvault_schema::ObjectId;

use super::{ObjectBackend, ObjectMeta};
use crate::parallel::map_chunks;
use crate::{Result, StoreError};

/// Objects of one batch written at once; a few keep the device's queue busy.
const WRITER_THREADS: usize = 4;

#[derive(Debug)]
pub struct LocalBackend {
    root: PathBuf,
    tmp: PathBuf,
    counter: AtomicU64,
}

impl LocalBackend {
    /// Opens (creating if needed) the object folder `root`.
    pub fn open(root: impl Into<PathBuf>) -> Result<Self> {
        let root = root.into();
        let tmp = root.join("tmp");
        fs::create_dir_all(&tmp).map_err(|e| StoreError::io(&tmp, e))?;
        Ok(Self {
            root,
            tmp,
            counter: AtomicU64::new(0),
        })
    }

    fn path_of(&self, id: &ObjectId) -> PathBuf {
        self.root.join(id.to_hex())
    }

    fn write_temp(&self, id: &ObjectId, stored: &[u8]) -> Result<PathBuf> {
        let n = self.counter.fetch_add(1, Ordering::Relaxed);
        let tmp = self
            .tmp
            .join(format!("{}.{}.{n}.tmp", id.short(), std::process::id()));
        let mut file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| StoreError::io(&tmp, e))?;
        file.write_all(stored)
            .and_then(|()| file.sync_all())
            .map_err(|e| StoreError::io(&tmp, e))?;
        Ok(tmp)
    }
}

impl LocalBackend {
    /// Writes each object durably under its name; the caller syncs the folder.
    fn write_all(&self, objects: &[&(ObjectId, &[u8])]) -> Result<usize> {
        for (id, stored) in objects {
            let dest = self.path_of(id);
            let tmp = self.write_temp(id, stored)?;
            fs::rename(&tmp, &dest).map_err(|e| StoreError::io(&dest, e))?;
        }
        Ok(objects.len())
    }
}

fn sync_dir(dir: &Path) -> Result<()> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| StoreError::io(dir, e))
}

impl ObjectBackend for LocalBackend {
    fn put_many(&self, objects: &[(ObjectId, &[u8])]) -> Result<usize> {
        let missing: Vec<&(ObjectId, &[u8])> = objects
            .iter()
            .filter(|(id, _)| !self.path_of(id).exists())
            .collect();
        // fsyncs wait on the device, not the CPU: several in flight overlap.
        let written: usize = map_chunks(
            &missing,
            WRITER_THREADS,
            || self.location(None),
            "writing objects",
            |part| self.write_all(part),
        )?
        .into_iter()
        .sum();
        if written > 0 {
            sync_dir(&self.root)?;
        }
        Ok(written)
    }

    fn get(&self, id: &ObjectId) -> Result<Option<Vec<u8>>> {
        let path = self.path_of(id);
        match fs::read(&path) {
            Ok(bytes) => Ok(Some(bytes)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(StoreError::io(path, e)),
        }
    }

    fn meta(&self, id: &ObjectId) -> Result<Option<ObjectMeta>> {
        let path = self.path_of(id);
        match fs::metadata(&path) {
            Ok(m) => Ok(Some(ObjectMeta {
                stored_bytes: m.len(),
                modified: m.modified().map_err(|e| StoreError::io(&path, e))?,
            })),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(StoreError::io(path, e)),
        }
    }

    fn contains(&self, id: &ObjectId) -> Result<bool> {
        Ok(self.path_of(id).exists())
    }

    fn delete(&self, id: &ObjectId) -> Result<()> {
        let path = self.path_of(id);
        match fs::remove_file(&path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(StoreError::io(path, e)),
        }
    }

    fn list(&self) -> Result<Vec<ObjectId>> {
        let mut ids = Vec::new();
        let entries = fs::read_dir(&self.root).map_err(|e| StoreError::io(&self.root, e))?;
        for entry in entries {
            let entry = entry.map_err(|e| StoreError::io(&self.root, e))?;
            // Anything else in the folder (`tmp/`) is not an object.
            if let Ok(id) = entry.file_name().to_string_lossy().parse::<ObjectId>() {
                ids.push(id);
            }
        }
        Ok(ids)
    }

    fn location(&self, id: Option<&ObjectId>) -> String {
        match id {
            Some(id) => self.path_of(id).display().to_string(),
            None => self.root.display().to_string(),
        }
    }

    fn leftovers(&self) -> Result<Vec<String>> {
        let entries = fs::read_dir(&self.tmp).map_err(|e| StoreError::io(&self.tmp, e))?;
        let mut out = Vec::new();
        for entry in entries {
            let entry = entry.map_err(|e| StoreError::io(&self.tmp, e))?;
            out.push(entry.path().display().to_string());
        }
        out.sort();
        Ok(out)
    }

    fn remove_leftovers(&self, older_than: SystemTime) -> Result<usize> {
        let mut removed = 0;
        let entries = fs::read_dir(&self.tmp).map_err(|e| StoreError::io(&self.tmp, e))?;
        for entry in entries {
            let path = entry.map_err(|e| StoreError::io(&self.tmp, e))?.path();
            let modified = fs::metadata(&path)
                .and_then(|m| m.modified())
                .map_err(|e| StoreError::io(&path, e))?;
            if modified < older_than {
                fs::remove_file(&path).map_err(|e| StoreError::io(&path, e))?;
                removed += 1;
            }
        }
        Ok(removed)
    }
}
