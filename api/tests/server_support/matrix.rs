//! One cell of an auth matrix: a call as one role answers the expected code,
//! and a write that succeeds enters the audit chain under the calling token,
//! while anything else leaves the chain as it was.

use std::future::Future;

use tonic::{Code, Status};
use twinvault_store::Role;

use super::Fixture;

pub async fn check_cell(
    f: &Fixture,
    what: String,
    (role, token): (Role, &str),
    want: Code,
    is_write: bool,
    call: impl Future<Output = Result<(), Status>>,
) {
    let audit_before = f.store.audit_entries(0, 10_000).unwrap().len();
    let got = call.await;
    let code = got.as_ref().err().map_or(Code::Ok, |s| s.code());
    assert_eq!(code, want, "{what}: {got:?}");
    let audit_after = f.store.audit_entries(0, 10_000).unwrap();
    if is_write && code == Code::Ok {
        let id = token.split('_').nth(1).unwrap();
        let last = &audit_after.last().unwrap().0;
        assert_eq!(last.actor, format!("token:{id}/{role}"), "{what}");
    } else {
        assert_eq!(audit_after.len(), audit_before, "{what} wrote");
    }
}
