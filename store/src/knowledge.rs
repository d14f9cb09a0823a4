//! Knowledge documents (code provisions and expert cases) by id. A document's id
//! names one text forever: a revised provision gets a new id, so a report that
//! cited it can always be checked against what it cited.

use sled::Transactional;
use sled::transaction::TransactionError;
use twinvault_schema::record::KnowledgeDoc;
use twinvault_schema::{ObjectId, encode_record};

use crate::audit::{AuditNote, append_audit};
use crate::{Result, Store, StoreError};

impl Store {
    /// Stores `docs` all or none; returns how many were new. A known id with the
    /// same content is a no-op; with other content it is refused.
    pub fn put_knowledge(&self, docs: &[KnowledgeDoc], actor: &str) -> Result<usize> {
        let encoded: Vec<Vec<u8>> = docs.iter().map(encode_record).collect();
        for (doc, bytes) in docs.iter().zip(&encoded) {
            if let Some(existing) = self.trees.knowledge.get(doc.id.as_bytes())?
                && existing.as_ref() != ObjectId::of(bytes).as_bytes()
            {
                return Err(StoreError::invalid(
                    format!("knowledge document {:?}", doc.id),
                    "is stored with other content; give the revision a new id",
                ));
            }
        }
        let ids = self.objects().put_many(encoded.iter().map(Vec::as_slice))?;
        let t = &self.trees;
        let new = [t.knowledge.clone(), t.meta.clone(), t.audit.clone()]
            .transaction(|tx| {
                let mut new = 0;
                for (doc, id) in docs.iter().zip(&ids) {
                    if tx[0]
                        .insert(doc.id.as_bytes(), id.as_bytes().as_slice())?
                        .is_none()
                    {
                        new += 1;
                    }
                }
                let detail = format!("{new} new of {}", docs.len());
                append_audit(
                    &tx[1],
                    &tx[2],
                    AuditNote::new(actor, "knowledge.put", "knowledge", &detail),
                )?;
                Ok(new)
            })
            .map_err(|e: TransactionError<std::convert::Infallible>| StoreError::from(e))?;
        self.flush()?;
        Ok(new)
    }

    /// The document `id`, if stored.
    pub fn knowledge_doc(&self, id: &str) -> Result<Option<KnowledgeDoc>> {
        match self.trees.knowledge.get(id.as_bytes())? {
            Some(object) => Ok(Some(
                self.objects().get_record(&ObjectId::from_slice(&object)?)?,
            )),
            None => Ok(None),
        }
    }

    /// Every stored document id, sorted.
    pub fn knowledge_ids(&self) -> Result<Vec<String>> {
        self.trees
            .knowledge
            .iter()
            .keys()
            .map(|k| Ok(String::from_utf8_lossy(&k?).into_owned()))
            .collect()
    }
}
