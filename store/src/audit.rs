//! The append-only, hash-chained audit log. Each entry carries the hash of the one
//! before it, so removing or editing any entry breaks every link after it; entries
//! are appended inside the same sled transaction as the change they record.

use sled::Transactional;
use sled::transaction::{TransactionalTree, UnabortableTransactionError};
use twinvault_schema::record::{AuditEntry, Signature};
use twinvault_schema::{ObjectId, decode_record, encode_record};

use crate::store::now;
use crate::{Result, Store, StoreError};

const HEAD_KEY: &[u8] = b"audit_head";
const GENESIS: [u8; 32] = [0; 32];

/// What an audit entry says; the chain fields are filled in on append.
#[derive(Debug, Clone)]
pub(crate) struct AuditNote {
    pub actor: String,
    pub action: String,
    pub subject: String,
    pub detail: String,
    pub signature: Option<Signature>,
}

impl AuditNote {
    pub(crate) fn new(actor: &str, action: &str, subject: &str, detail: &str) -> Self {
        Self {
            actor: actor.to_string(),
            action: action.to_string(),
            subject: subject.to_string(),
            detail: detail.to_string(),
            signature: None,
        }
    }
}

fn decode_head(bytes: &[u8]) -> (u64, [u8; 32]) {
    let mut seq = [0u8; 8];
    let mut hash = GENESIS;
    if bytes.len() == 40 {
        seq.copy_from_slice(&bytes[..8]);
        hash.copy_from_slice(&bytes[8..]);
    }
    (u64::from_be_bytes(seq), hash)
}

/// Appends `note` to the chain inside a transaction; returns its sequence number.
pub(crate) fn append_audit(
    meta: &TransactionalTree,
    audit: &TransactionalTree,
    note: AuditNote,
) -> Result<u64, UnabortableTransactionError> {
    let (seq, prev) = match meta.get(HEAD_KEY)? {
        Some(head) => {
            let (seq, hash) = decode_head(&head);
            (seq + 1, hash)
        }
        None => (0, GENESIS),
    };
    let entry = AuditEntry {
        seq,
        prev_hash: prev.to_vec(),
        recorded_at: now(),
        actor: note.actor,
        action: note.action,
        subject: note.subject,
        detail: note.detail,
        signature: note.signature,
    };
    let bytes = encode_record(&entry);
    let hash = ObjectId::of(&bytes);
    audit.insert(&seq.to_be_bytes(), bytes)?;
    let mut head = seq.to_be_bytes().to_vec();
    head.extend_from_slice(hash.as_bytes());
    meta.insert(HEAD_KEY, head)?;
    Ok(seq)
}

impl Store {
    /// Enters a change that no other store write records (a file staged by an
    /// upload, say) in the chain under `actor`; returns its sequence number.
    pub fn record_audit(
        &self,
        actor: &str,
        action: &str,
        subject: &str,
        detail: &str,
    ) -> Result<u64> {
        let t = &self.trees;
        let seq = [t.meta.clone(), t.audit.clone()].transaction(|tx| {
            let note = AuditNote::new(actor, action, subject, detail);
            Ok(append_audit(&tx[0], &tx[1], note)?)
        })?;
        self.flush()?;
        Ok(seq)
    }

    /// How many entries the chain holds. Every store write appends one, so a
    /// changed length says something changed: what derived caches key on.
    pub fn audit_len(&self) -> Result<u64> {
        Ok(match self.trees.meta.get(HEAD_KEY)? {
            Some(head) => decode_head(&head).0 + 1,
            None => 0,
        })
    }

    /// Audit entries with `seq >= from`, oldest first, at most `limit`.
    pub fn audit_entries(&self, from: u64, limit: usize) -> Result<Vec<(AuditEntry, ObjectId)>> {
        self.trees
            .audit
            .range(from.to_be_bytes()..)
            .take(limit)
            .map(|kv| {
                let (_, v) = kv?;
                Ok((decode_record(&v)?, ObjectId::of(&v)))
            })
            .collect()
    }

    /// Walks the whole chain: sequence numbers contiguous from 0, each entry's
    /// `prev_hash` the hash of the one before, the head pointing at the last.
    /// Returns the number of entries.
    pub fn verify_audit_chain(&self) -> Result<u64> {
        let mut expected_seq = 0u64;
        let mut prev = GENESIS;
        for kv in self.trees.audit.iter() {
            let (k, v) = kv?;
            let broken = |reason: String| StoreError::AuditChain {
                seq: expected_seq,
                reason,
            };
            let key_seq = <[u8; 8]>::try_from(k.as_ref())
                .map(u64::from_be_bytes)
                .map_err(|_| broken("malformed key".into()))?;
            let entry: AuditEntry = decode_record(&v).map_err(|e| broken(e.to_string()))?;
            if key_seq != expected_seq || entry.seq != expected_seq {
                return Err(broken(format!("found entry {} (key {key_seq})", entry.seq)));
            }
            if entry.prev_hash != prev {
                return Err(broken(
                    "prev_hash does not match the previous entry's hash".into(),
                ));
            }
            prev = *ObjectId::of(&v).as_bytes();
            expected_seq += 1;
        }
        let head = self.trees.meta.get(HEAD_KEY)?;
        match head {
            None if expected_seq == 0 => Ok(0),
            None => Err(StoreError::AuditChain {
                seq: expected_seq,
                reason: "entries exist but the head is missing".into(),
            }),
            Some(head) => {
                let (seq, hash) = decode_head(&head);
                if expected_seq == 0 || seq != expected_seq - 1 || hash != prev {
                    return Err(StoreError::AuditChain {
                        seq: expected_seq,
                        reason: format!(
                            "head names entry {seq}, chain ends at {}",
                            expected_seq.saturating_sub(1)
                        ),
                    });
                }
                Ok(expected_seq)
            }
        }
    }
}
