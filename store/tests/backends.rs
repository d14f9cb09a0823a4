//! Every object backend passes the same conformance suite.

use std::sync::Arc;

use twinvault_store::backend::{LocalBackend, ObjectBackend, conformance};

#[test]
fn local_folder_backend() {
    let root = tempfile::tempdir().unwrap();
    let counter = std::sync::atomic::AtomicUsize::new(0);
    conformance::run(&|| {
        let n = counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Arc::new(LocalBackend::open(root.path().join(n.to_string())).unwrap())
            as Arc<dyn ObjectBackend>
    });
}

#[cfg(feature = "object-store")]
#[test]
fn object_store_in_memory_backend() {
    use twinvault_store::backend::ObjectStoreBackend;
    conformance::run(&|| {
        let store = Arc::new(object_store::memory::InMemory::new());
        Arc::new(ObjectStoreBackend::new(store, "objects", "memory").unwrap())
            as Arc<dyn ObjectBackend>
    });
}

#[cfg(feature = "object-store")]
#[test]
fn object_store_local_file_backend() {
    use twinvault_store::backend::ObjectStoreBackend;
    let root = tempfile::tempdir().unwrap();
    let counter = std::sync::atomic::AtomicUsize::new(0);
    conformance::run(&|| {
        let n = counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = root.path().join(n.to_string());
        std::fs::create_dir_all(&dir).unwrap();
        let store = Arc::new(object_store::local::LocalFileSystem::new_with_prefix(&dir).unwrap());
        Arc::new(
            ObjectStoreBackend::new(store, "objects", format!("file://{}", dir.display())).unwrap(),
        ) as Arc<dyn ObjectBackend>
    });
}
