//! Running the real `twinvault` binary against a store, for the CLI tests.

use std::path::Path;
use std::process::{Command, Output};

pub fn twinvault(store: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_twinvault"))
        .arg("--store")
        .arg(store)
        .args(args)
        .output()
        .unwrap()
}

/// Runs with `--json`, asserts success and parses what it printed.
pub fn ok_json(store: &Path, args: &[&str]) -> serde_json::Value {
    let mut all = vec!["--json"];
    all.extend_from_slice(args);
    let out = twinvault(store, &all);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{args:?}: {e}: {}", String::from_utf8_lossy(&out.stdout)))
}
