//! End-to-end tests across crates, checked against golden files in `golden/`.
//!
//! A golden file holds the expected JSON of a run; `TWINVAULT_BLESS=1` rewrites
//! it after an intended change, and the diff then shows in review.
//!
//! ```
//! let value = serde_json::json!({ "versions": 3 });
//! assert!(twinvault_tests::golden_path("example").ends_with("golden/example.json"));
//! # let _ = value;
//! ```

use std::path::PathBuf;

pub fn golden_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("golden")
        .join(format!("{name}.json"))
}

/// `value` with every object's keys sorted: the golden text must not depend on
/// whether a dependency (lancedb does) turns on serde_json's `preserve_order`.
fn sorted_keys(value: &serde_json::Value) -> serde_json::Value {
    match value {
        serde_json::Value::Object(map) => {
            let mut entries: Vec<_> = map.iter().collect();
            entries.sort_by(|a, b| a.0.cmp(b.0));
            let sorted = entries
                .into_iter()
                .map(|(k, v)| (k.clone(), sorted_keys(v)));
            serde_json::Value::Object(sorted.collect())
        }
        serde_json::Value::Array(items) => items.iter().map(sorted_keys).collect(),
        other => other.clone(),
    }
}

/// Asserts `actual` equals the golden file `name` (or writes it when blessing).
pub fn assert_golden(name: &str, actual: &serde_json::Value) {
    let path = golden_path(name);
    let text = serde_json::to_string_pretty(&sorted_keys(actual)).expect("serialisable") + "\n";
    if std::env::var_os("TWINVAULT_BLESS").is_some() {
        std::fs::write(&path, &text).expect("write golden file");
        return;
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run with TWINVAULT_BLESS=1 to create it",
            path.display()
        )
    });
    assert!(
        expected == text,
        "{} differs from this run:\n--- expected\n{expected}\n--- actual\n{text}",
        path.display()
    );
}
