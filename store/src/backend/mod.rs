//! Where object bytes live. A backend stores already-compressed bytes under their
//! id and knows nothing of hashing or records; [`crate::Objects`] does that above it,
//! so every backend gets the same verification.
//!
//! Every backend must pass [`conformance`]'s suite.

pub mod conformance;
mod local;
#[cfg(feature = "object-store")]
mod remote;

use std::fmt::Debug;
use std::time::SystemTime;

pub use local::LocalBackend;
#[cfg(feature = "object-store")]
pub use remote::ObjectStoreBackend;
use twinvault_schema::ObjectId;

use crate::Result;

/// Size and age of a stored object, for GC's grace period.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObjectMeta {
    pub stored_bytes: u64,
    pub modified: SystemTime,
}

/// A place to keep immutable objects by id.
pub trait ObjectBackend: Send + Sync + Debug {
    /// Durably stores `stored` under `id` unless an object with that id exists.
    /// Returns whether it wrote.
    fn put(&self, id: &ObjectId, stored: &[u8]) -> Result<bool> {
        self.put_many(&[(*id, stored)]).map(|n| n == 1)
    }

    /// Stores several objects, durably by the time it returns; backends batch the
    /// expensive part (directory syncs, requests). Returns how many it wrote.
    fn put_many(&self, objects: &[(ObjectId, &[u8])]) -> Result<usize>;

    /// The stored bytes of `id`, or `None` when absent.
    fn get(&self, id: &ObjectId) -> Result<Option<Vec<u8>>>;

    fn meta(&self, id: &ObjectId) -> Result<Option<ObjectMeta>>;

    fn contains(&self, id: &ObjectId) -> Result<bool> {
        self.meta(id).map(|m| m.is_some())
    }

    /// Removes `id`; removing an absent object is not an error.
    fn delete(&self, id: &ObjectId) -> Result<()>;

    /// Every stored id, in no particular order.
    fn list(&self) -> Result<Vec<ObjectId>>;

    /// Where the objects are, for messages: a folder or a URL.
    fn location(&self, id: Option<&ObjectId>) -> String;

    /// Leftovers of interrupted writes (temporary files), which GC may remove.
    fn leftovers(&self) -> Result<Vec<String>> {
        Ok(Vec::new())
    }

    /// Removes leftovers older than `older_than`; returns how many went.
    fn remove_leftovers(&self, _older_than: SystemTime) -> Result<usize> {
        Ok(0)
    }
}
