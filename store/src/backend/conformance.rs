//! The shared suite every [`ObjectBackend`] must pass, in the spirit of quickwit's
//! storage test suite: call [`run`] from a backend's tests with a factory of empty
//! backends. It panics with the name of the failing case.

use std::sync::Arc;

use twinvault_schema::ObjectId;

use super::ObjectBackend;
use crate::{Objects, StoreError};

/// Runs every case, each against a fresh backend from `make`.
type Case = fn(Arc<dyn ObjectBackend>);

pub fn run(make: &dyn Fn() -> Arc<dyn ObjectBackend>) {
    let cases: [(&str, Case); 6] = [
        ("round_trip", round_trip),
        ("second_put_is_a_no_op", second_put_is_a_no_op),
        ("absent_and_delete", absent_and_delete),
        ("list_and_meta", list_and_meta),
        ("damaged_bytes_are_detected", damaged_bytes_are_detected),
        ("truncated_bytes_are_detected", truncated_bytes_are_detected),
    ];
    for (name, case) in cases {
        let backend = make();
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| case(backend)));
        if let Err(panic) = result {
            let backend = make();
            panic!(
                "backend conformance case `{name}` failed on {}: {:?}",
                backend.location(None),
                panic
                    .downcast_ref::<String>()
                    .map(String::as_str)
                    .or_else(|| panic.downcast_ref::<&str>().copied())
            );
        }
    }
}

fn payload(n: usize, seed: u8) -> Vec<u8> {
    (0..n).map(|i| (i as u8).wrapping_mul(31) ^ seed).collect()
}

fn round_trip(backend: Arc<dyn ObjectBackend>) {
    let objects = Objects::new(backend);
    let small = payload(10, 1);
    let large = payload(300_000, 2);
    let ids = objects
        .put_many([small.as_slice(), large.as_slice(), b"".as_slice()])
        .unwrap();
    assert_eq!(ids[0], ObjectId::of(&small));
    assert_eq!(objects.get(&ids[0]).unwrap(), small);
    assert_eq!(objects.get(&ids[1]).unwrap(), large);
    assert_eq!(objects.get(&ids[2]).unwrap(), b"");
    assert_eq!(objects.stats().objects(), 3);
}

fn second_put_is_a_no_op(backend: Arc<dyn ObjectBackend>) {
    let objects = Objects::new(backend.clone());
    let bytes = payload(5000, 3);
    objects.put(&bytes).unwrap();
    let stored_once = objects.stats().stored_bytes();
    let id = objects.put(&bytes).unwrap();
    assert_eq!(objects.stats().objects(), 1);
    assert_eq!(objects.stats().stored_bytes(), stored_once);
    let stored = backend.get(&id).unwrap().unwrap();
    assert!(
        !backend.put(&id, &stored).unwrap(),
        "backend rewrote an existing object"
    );
    assert_eq!(backend.list().unwrap(), vec![id]);
}

fn absent_and_delete(backend: Arc<dyn ObjectBackend>) {
    let objects = Objects::new(backend.clone());
    let missing = ObjectId::of(b"never stored");
    assert!(backend.get(&missing).unwrap().is_none());
    assert!(!backend.contains(&missing).unwrap());
    assert!(matches!(objects.get(&missing), Err(StoreError::MissingObject(id)) if id == missing));
    let id = objects.put(b"to delete").unwrap();
    assert!(backend.contains(&id).unwrap());
    backend.delete(&id).unwrap();
    backend.delete(&id).unwrap();
    assert!(!backend.contains(&id).unwrap());
}

fn list_and_meta(backend: Arc<dyn ObjectBackend>) {
    let objects = Objects::new(backend.clone());
    let mut ids: Vec<ObjectId> = (0..20u8)
        .map(|i| objects.put(&payload(100 + i as usize, i)).unwrap())
        .collect();
    ids.sort();
    let mut listed = backend.list().unwrap();
    listed.sort();
    assert_eq!(listed, ids);
    let meta = backend.meta(&ids[0]).unwrap().unwrap();
    assert!(meta.stored_bytes > 0);
    assert!(meta.modified <= std::time::SystemTime::now() + std::time::Duration::from_secs(5));
    assert!(backend.meta(&ObjectId::of(b"x")).unwrap().is_none());
}

/// Flips each of a few bits of a stored object: every flip must fail the read.
fn damaged_bytes_are_detected(backend: Arc<dyn ObjectBackend>) {
    let objects = Objects::new(backend.clone());
    let bytes = payload(4096, 9);
    let id = objects.put(&bytes).unwrap();
    let stored = backend.get(&id).unwrap().unwrap();
    for bit in [0, 7, stored.len() * 4, stored.len() * 8 - 1] {
        let mut damaged = stored.clone();
        damaged[bit / 8] ^= 1 << (bit % 8);
        backend.delete(&id).unwrap();
        backend.put(&id, &damaged).unwrap();
        let err = objects.get(&id).unwrap_err();
        assert!(
            matches!(err, StoreError::Corrupt { .. }),
            "bit {bit}: {err}"
        );
    }
}

fn truncated_bytes_are_detected(backend: Arc<dyn ObjectBackend>) {
    let objects = Objects::new(backend.clone());
    let id = objects.put(&payload(10_000, 4)).unwrap();
    let stored = backend.get(&id).unwrap().unwrap();
    backend.delete(&id).unwrap();
    backend.put(&id, &stored[..stored.len() / 2]).unwrap();
    let err = objects.get(&id).unwrap_err();
    assert!(matches!(err, StoreError::Corrupt { .. }), "{err}");
    assert!(err.to_string().contains(&id.to_hex()), "{err}");
}
