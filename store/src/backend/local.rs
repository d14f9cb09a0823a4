//! The default backend: one file per object under `objects/ab/cdef…`.
//!
//! A write goes to a temporary file in `objects/tmp/`, is fsynced, renamed into
//! place, and the destination directories are fsynced once per batch, so an object
//! is either absent or whole after a crash.

use std::collections::BTreeSet;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::SystemTime;

use twinvault_schema::ObjectId;

use super::{ObjectBackend, ObjectMeta};
use crate::{Result, StoreError};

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
        let hex = id.to_hex();
        self.root.join(&hex[..2]).join(&hex[2..])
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

fn sync_dir(dir: &Path) -> Result<()> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| StoreError::io(dir, e))
}

impl ObjectBackend for LocalBackend {
    fn put_many(&self, objects: &[(ObjectId, &[u8])]) -> Result<usize> {
        let mut dirs = BTreeSet::new();
        let mut written = 0;
        for (id, stored) in objects {
            let dest = self.path_of(id);
            if dest.exists() {
                continue;
            }
            let dir = dest.parent().unwrap_or(&self.root).to_path_buf();
            if !dir.exists() {
                fs::create_dir_all(&dir).map_err(|e| StoreError::io(&dir, e))?;
                dirs.insert(self.root.clone());
            }
            let tmp = self.write_temp(id, stored)?;
            fs::rename(&tmp, &dest).map_err(|e| StoreError::io(&dest, e))?;
            dirs.insert(dir);
            written += 1;
        }
        for dir in &dirs {
            sync_dir(dir)?;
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
            let prefix = entry.file_name().to_string_lossy().into_owned();
            if prefix.len() != 2 || !entry.path().is_dir() {
                continue;
            }
            let dir = entry.path();
            for file in fs::read_dir(&dir).map_err(|e| StoreError::io(&dir, e))? {
                let file = file.map_err(|e| StoreError::io(&dir, e))?;
                let name = format!("{prefix}{}", file.file_name().to_string_lossy());
                // Anything else in the folder is not ours to interpret.
                if let Ok(id) = name.parse::<ObjectId>() {
                    ids.push(id);
                }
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
