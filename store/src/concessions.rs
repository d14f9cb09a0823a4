//! Concession records (the contract's requirements as data), one per id in the
//! `concessions` tree; every put is entered in the audit chain with the record's hash.

use sled::Transactional;
use twinvault_schema::record::Concession;
use twinvault_schema::{ObjectId, decode_record, encode_record};

use crate::audit::{AuditNote, append_audit};
use crate::{Result, Store, StoreError};

/// The sled tree of concession records, keyed by `Concession.id`.
const TREE: &str = "concessions";

fn check_id(id: &str) -> Result<()> {
    if id.is_empty() || id.len() > 128 || id.contains(char::is_whitespace) {
        return Err(StoreError::invalid(
            "concession id",
            format!("{id:?}: use 1-128 characters without spaces"),
        ));
    }
    Ok(())
}

impl Store {
    fn concession_tree(&self) -> Result<sled::Tree> {
        // Opened by name (sled caches it), so the store's tree set stays as it is.
        Ok(self.trees.db.open_tree(TREE)?)
    }

    /// Stores `concession` (a new one, or an amendment replacing the record of its
    /// id); returns the hash of the stored record, which the audit entry names.
    pub fn put_concession(&self, concession: &Concession, actor: &str) -> Result<ObjectId> {
        check_id(&concession.id)?;
        let bytes = encode_record(concession);
        let hash = ObjectId::of(&bytes);
        let tree = self.concession_tree()?;
        let action = if tree.contains_key(concession.id.as_bytes())? {
            "concession.amend"
        } else {
            "concession.create"
        };
        let detail = hash.to_hex();
        let t = &self.trees;
        [tree, t.meta.clone(), t.audit.clone()].transaction(|tx| {
            tx[0].insert(concession.id.as_bytes(), bytes.as_slice())?;
            append_audit(
                &tx[1],
                &tx[2],
                AuditNote::new(actor, action, &concession.id, &detail),
            )?;
            Ok(())
        })?;
        self.flush()?;
        Ok(hash)
    }

    /// The concession `id`.
    pub fn concession(&self, id: &str) -> Result<Concession> {
        let bytes = self
            .concession_tree()?
            .get(id.as_bytes())?
            .ok_or_else(|| StoreError::invalid("concession", format!("{id:?} does not exist")))?;
        Ok(decode_record(&bytes)?)
    }

    /// Every concession, by id.
    pub fn concessions(&self) -> Result<Vec<Concession>> {
        self.concession_tree()?
            .iter()
            .map(|kv| Ok(decode_record(&kv?.1)?))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinvault_schema::record::DefectCategoryRequirement;

    #[test]
    fn concessions_round_trip_amend_and_are_audited() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::init(dir.path()).unwrap();
        let mut c = Concession {
            id: "c-2027".into(),
            end_date: "2052-01-01".into(),
            defect_requirements: vec![DefectCategoryRequirement {
                category: "crack".into(),
                rectification_days: 28,
                ..Default::default()
            }],
            ..Default::default()
        };
        let first = store.put_concession(&c, "authority").unwrap();
        assert_eq!(store.concession("c-2027").unwrap(), c);
        c.end_date = "2053-01-01".into();
        let second = store.put_concession(&c, "authority").unwrap();
        assert_ne!(first, second);
        assert_eq!(store.concessions().unwrap(), vec![c.clone()]);
        assert!(store.concession("nope").is_err());
        c.id = "has space".into();
        assert!(store.put_concession(&c, "authority").is_err());

        let entries = store.audit_entries(0, 10).unwrap();
        let actions: Vec<(&str, &str)> = entries
            .iter()
            .map(|(e, _)| (e.action.as_str(), e.detail.as_str()))
            .collect();
        assert_eq!(
            actions,
            [
                ("concession.create", first.to_hex().as_str()),
                ("concession.amend", second.to_hex().as_str())
            ]
        );
        assert_eq!(store.verify_audit_chain().unwrap(), 2);
        // Reopened, the record is still there.
        drop(store);
        let store = Store::open(dir.path()).unwrap();
        assert_eq!(store.concession("c-2027").unwrap().end_date, "2053-01-01");
    }
}
