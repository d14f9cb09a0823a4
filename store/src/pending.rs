//! The commit point of a version. A sled transaction over several trees costs two
//! log writes, each synced (sled writes the batch's recovery marker apart from
//! the batch), so a commit first makes one small record durable, the version
//! and where it goes, then applies the transaction without waiting for it. If
//! the process dies before sled has written that transaction, opening the store
//! applies the record again: the version is then wholly visible, as the caller
//! was told it is.

use crate::{Result, StoreError};

/// The `meta` key of the commit in flight: at most one, commits are serialized.
pub(crate) const PENDING_KEY: &[u8] = b"pending_commit";

const LAYOUT: u8 = 1;

/// What a commit applies, as recorded at its commit point.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct PendingCommit {
    pub recorded_at: i64,
    pub branch: Option<String>,
    pub actor: String,
    /// The version record's canonical bytes (its id is their hash).
    pub version: Vec<u8>,
}

impl PendingCommit {
    /// `[layout][recorded_at i64][branch flag][branch len u16][branch][actor len
    /// u16][actor][version record]`, integers big-endian.
    pub(crate) fn encode(&self) -> Result<Vec<u8>> {
        let branch = self.branch.as_deref().unwrap_or_default();
        let mut out = Vec::with_capacity(14 + branch.len() + self.actor.len() + self.version.len());
        out.push(LAYOUT);
        out.extend_from_slice(&self.recorded_at.to_be_bytes());
        out.push(u8::from(self.branch.is_some()));
        for (field, text) in [
            ("commit.branch", branch),
            ("commit.actor", self.actor.as_str()),
        ] {
            let len = u16::try_from(text.len()).map_err(|_| {
                StoreError::invalid(field, format!("{} bytes; at most 65 535", text.len()))
            })?;
            out.extend_from_slice(&len.to_be_bytes());
            out.extend_from_slice(text.as_bytes());
        }
        out.extend_from_slice(&self.version);
        Ok(out)
    }

    pub(crate) fn decode(bytes: &[u8]) -> Result<Self> {
        let bad = |reason: &str| StoreError::invalid("index meta pending_commit", reason);
        let mut rest = bytes;
        let mut take = |n: usize| -> Result<&[u8]> {
            if rest.len() < n {
                return Err(bad("truncated record"));
            }
            let (head, tail) = rest.split_at(n);
            rest = tail;
            Ok(head)
        };
        if take(1)?[0] != LAYOUT {
            return Err(bad("unknown layout (written by a newer twinvault?)"));
        }
        let recorded_at = i64::from_be_bytes(take(8)?.try_into().expect("8 bytes"));
        let has_branch = take(1)?[0] == 1;
        let mut text = || -> Result<String> {
            let len = u16::from_be_bytes(take(2)?.try_into().expect("2 bytes")) as usize;
            String::from_utf8(take(len)?.to_vec()).map_err(|_| bad("text is not UTF-8"))
        };
        let branch = text()?;
        let actor = text()?;
        Ok(Self {
            recorded_at,
            branch: has_branch.then_some(branch),
            actor,
            version: rest.to_vec(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_refuses_damage() {
        let pending = PendingCommit {
            recorded_at: -5,
            branch: Some("main".into()),
            actor: "inspector-ü".into(),
            version: vec![1, 2, 3],
        };
        let bytes = pending.encode().unwrap();
        assert_eq!(PendingCommit::decode(&bytes).unwrap(), pending);
        let detached = PendingCommit {
            branch: None,
            ..pending
        };
        assert_eq!(
            PendingCommit::decode(&detached.encode().unwrap()).unwrap(),
            detached
        );
        let long = PendingCommit {
            actor: "a".repeat(70_000),
            ..detached
        };
        let err = long.encode().unwrap_err().to_string();
        assert!(err.contains("actor") && err.contains("70000"), "{err}");
        let err = PendingCommit::decode(&bytes[..12]).unwrap_err().to_string();
        assert!(
            err.contains("pending_commit") && err.contains("truncated"),
            "{err}"
        );
        let mut future = bytes.clone();
        future[0] = 9;
        assert!(PendingCommit::decode(&future).is_err());
    }
}

/// A process that died between its commit point and sled writing the transaction
/// leaves the point alone in the index; these tests leave it so by hand.
#[cfg(test)]
mod recovery_tests {
    use twinvault_schema::record::{AssetKind, Defect, DefectSet, Measurement, TwinVersion};
    use twinvault_schema::{ObjectId, encode_record};

    use super::*;
    use crate::{NewVersion, RefKind, Store};

    fn store_with_asset(dir: &std::path::Path) -> Store {
        let store = Store::init(dir).unwrap();
        store
            .create_asset("b", AssetKind::Bridge, "bridge", "test")
            .unwrap();
        store
    }

    /// Writes the commit point of a version of `b` on `main` and nothing else.
    fn leave_commit_point(store: &Store, parent: Option<ObjectId>, day: i64) -> ObjectId {
        let set = DefectSet {
            epoch_date: "2027-03-01".into(),
            defects: vec![Defect {
                track_id: 42,
                measurement: Some(Measurement {
                    length_mm: 120.0,
                    ..Default::default()
                }),
                ..Default::default()
            }],
        };
        let version = TwinVersion {
            asset_id: crate::asset_id_for("b").to_vec(),
            parents: parent.iter().map(ObjectId::to_ref).collect(),
            defects: Some(store.objects().put_record(&set).unwrap().to_ref()),
            valid_time: day * 86_400,
            ..Default::default()
        };
        let bytes = encode_record(&version);
        let pending = PendingCommit {
            recorded_at: 7,
            branch: Some("main".into()),
            actor: "crashed".into(),
            version: bytes.clone(),
        };
        store
            .trees
            .meta
            .insert(PENDING_KEY, pending.encode().unwrap())
            .unwrap();
        store.flush().unwrap();
        ObjectId::of(&bytes)
    }

    fn commit_plain(store: &Store, parent: Option<ObjectId>, day: i64) -> ObjectId {
        store
            .commit(NewVersion {
                asset: "b",
                version: TwinVersion {
                    parents: parent.iter().map(ObjectId::to_ref).collect(),
                    valid_time: day * 86_400,
                    ..Default::default()
                },
                branch: Some("main"),
                defects: None,
                actor: "test",
            })
            .unwrap()
            .id
    }

    #[test]
    fn open_applies_a_commit_point_sled_never_wrote() {
        let dir = tempfile::tempdir().unwrap();
        let id = {
            let store = store_with_asset(dir.path());
            leave_commit_point(&store, None, 1)
        };
        let store = Store::open(dir.path()).unwrap();
        assert_eq!(
            store.get_ref("b", RefKind::Branch, "main").unwrap(),
            Some(id)
        );
        assert_eq!(store.as_of("b", 86_400).unwrap().map(|(v, _)| v), Some(id));
        let (_, measurements) = store.track_history("b", 42).unwrap();
        assert_eq!(measurements.len(), 1);
        assert_eq!(measurements[0].epoch_date, "2027-03-01");
        let last = store.audit_entries(0, 100).unwrap().pop().unwrap().0;
        assert_eq!(
            (last.action.as_str(), last.actor.as_str()),
            ("version.commit", "crashed")
        );
        assert!(store.trees.meta.get(PENDING_KEY).unwrap().is_none());
        let report = store.fsck().unwrap();
        assert!(report.is_clean(), "{:?}", report.problems);
    }

    #[test]
    fn open_leaves_an_applied_commit_as_it_is() {
        let dir = tempfile::tempdir().unwrap();
        let audit_len = {
            let store = store_with_asset(dir.path());
            let id = leave_commit_point(&store, None, 1);
            drop(store);
            let store = Store::open(dir.path()).unwrap();
            // The same point again, as if its removal had not reached the disk.
            assert_eq!(leave_commit_point(&store, None, 1), id);
            store.audit_len().unwrap()
        };
        let store = Store::open(dir.path()).unwrap();
        assert_eq!(store.audit_len().unwrap(), audit_len, "applied twice");
        assert_eq!(store.version_ids("b").unwrap().len(), 1);
    }

    #[test]
    fn open_drops_a_commit_point_whose_branch_had_moved() {
        let dir = tempfile::tempdir().unwrap();
        let (stale, head) = {
            let store = store_with_asset(dir.path());
            let first = commit_plain(&store, None, 1);
            let head = commit_plain(&store, Some(first), 2);
            // A point made on `first` after `main` had moved on to `head`.
            (leave_commit_point(&store, Some(first), 3), head)
        };
        let store = Store::open(dir.path()).unwrap();
        assert_eq!(
            store.get_ref("b", RefKind::Branch, "main").unwrap(),
            Some(head)
        );
        assert!(store.version_ids("b").unwrap().iter().all(|v| *v != stale));
        assert!(store.trees.meta.get(PENDING_KEY).unwrap().is_none());
    }
}
