//! The crash test with a small N: a child commits in a loop and is SIGKILLed at
//! random moments; after every kill fsck is clean and every reported commit is
//! present. `twinvault bench store` runs it with N = 200.

use std::path::Path;

#[test]
fn sigkilled_commits_are_whole_or_absent() {
    let dir = tempfile::tempdir().unwrap();
    let exe = Path::new(env!("CARGO_BIN_EXE_twinvault"));
    let report = twinvault_api::crash::run_rounds(exe, dir.path(), 6, 42, |_| {}).unwrap();
    assert!(report.passed(), "{report:#?}");
    assert!(
        report.commits_reported > 0,
        "no commit finished before the kills: {report:#?}"
    );
}
