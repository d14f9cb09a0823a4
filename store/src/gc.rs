//! Garbage collection: mark from every ref, tag and named version, from every
//! version still inside the retention period, and from every epoch; sweep objects
//! that nothing marked and that are older than the grace period (so objects of a
//! commit in flight survive). Nothing reachable is ever deleted.

use std::collections::BTreeSet;
use std::time::{Duration, SystemTime};

use sled::Transactional;
use sled::transaction::TransactionError;
use twinvault_schema::ObjectId;

use crate::audit::{AuditNote, append_audit};
use crate::error::Unabortable;
use crate::graph::Node;
use crate::keys::VersionEntry;
use crate::store::now;
use crate::{Result, Store, StoreError};

/// What GC may collect.
#[derive(Debug, Clone, Copy)]
pub struct GcPolicy {
    /// Objects younger than this are kept even when unreachable.
    pub grace: Duration,
    /// Committed versions that no ref reaches are kept this long after their commit.
    pub keep_unreferenced_versions: Duration,
    /// Report what would be freed and change nothing.
    pub dry_run: bool,
}

impl Default for GcPolicy {
    fn default() -> Self {
        Self {
            grace: Duration::from_secs(3600),
            keep_unreferenced_versions: Duration::from_secs(365 * 86_400),
            dry_run: false,
        }
    }
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct GcReport {
    pub dry_run: bool,
    pub objects_total: u64,
    pub objects_reachable: u64,
    /// Objects freed (or, in a dry run, that would be).
    pub freed: Vec<String>,
    pub freed_bytes: u64,
    /// Versions dropped from the index because nothing reaches them.
    pub versions_dropped: Vec<String>,
    pub leftovers_removed: usize,
}

impl Store {
    /// Runs GC under `policy`.
    pub fn gc(&self, policy: GcPolicy, actor: &str) -> Result<GcReport> {
        let now_s = now();
        let retention =
            i64::try_from(policy.keep_unreferenced_versions.as_secs()).unwrap_or(i64::MAX);
        let mut roots: Vec<(Node, ObjectId)> = Vec::new();
        for kv in self.trees.refs.iter() {
            roots.push((Node::Version, ObjectId::from_slice(&kv?.1)?));
        }
        let mut retained_versions = Vec::new();
        for kv in self.trees.versions.iter() {
            let (k, v) = kv?;
            let entry = VersionEntry::decode(&v);
            if entry.is_none_or(|e| now_s.saturating_sub(e.recorded_at) < retention) {
                retained_versions.push(ObjectId::from_slice(&k)?);
            }
        }
        roots.extend(retained_versions.iter().map(|id| (Node::Version, *id)));
        let non_versions = self
            .index_roots()?
            .into_iter()
            .filter(|(n, _)| *n != Node::Version);
        roots.extend(non_versions);
        // A reference GC cannot follow would make it blind to what lies behind it.
        let mut unreadable = Vec::new();
        let marked = self.walk(roots, |node, id, reason| {
            if reason != "absent" {
                unreadable.push(format!("{} {id}: {reason}", node.name()));
            }
        })?;
        if !unreadable.is_empty() {
            return Err(StoreError::invalid(
                "gc",
                format!(
                    "refusing to collect while objects are unreadable (run fsck): {}",
                    unreadable.join("; ")
                ),
            ));
        }

        let mut report = GcReport {
            dry_run: policy.dry_run,
            objects_reachable: marked.len() as u64,
            ..Default::default()
        };
        // `main` only moves forward and cannot be deleted, so every version on its
        // timeline stays reachable and no timeline entry is ever dropped here.
        let mut dropped = BTreeSet::new();
        for kv in self.trees.versions.iter() {
            let id = ObjectId::from_slice(&kv?.0)?;
            if !marked.contains(&id) {
                dropped.insert(id);
            }
        }
        let cutoff = SystemTime::now()
            .checked_sub(policy.grace)
            .unwrap_or(SystemTime::UNIX_EPOCH);
        let mut doomed = Vec::new();
        for id in self.objects().backend().list()? {
            report.objects_total += 1;
            if marked.contains(&id) {
                continue;
            }
            let Some(meta) = self.objects().backend().meta(&id)? else {
                continue;
            };
            if meta.modified < cutoff {
                report.freed_bytes += meta.stored_bytes;
                doomed.push(id);
            }
        }
        doomed.sort();
        report.freed = doomed.iter().map(ObjectId::to_hex).collect();
        report.versions_dropped = dropped.iter().map(ObjectId::to_hex).collect();
        if policy.dry_run {
            return Ok(report);
        }
        // Index first, objects after: no index entry ever names a deleted object.
        if !dropped.is_empty() {
            let t = &self.trees;
            [t.versions.clone(), t.meta.clone(), t.audit.clone()].transaction(
                |tx| -> Unabortable {
                    for id in &dropped {
                        tx[0].remove(id.as_bytes().as_slice())?;
                    }
                    let detail = format!("{} versions, {} objects", dropped.len(), doomed.len());
                    append_audit(
                        &tx[1],
                        &tx[2],
                        AuditNote::new(actor, "gc", "store", &detail),
                    )?;
                    Ok(())
                },
            )?;
            self.flush()?;
        }
        for id in &doomed {
            self.objects().backend().delete(id)?;
        }
        report.leftovers_removed = self.objects().backend().remove_leftovers(cutoff)?;
        Ok(report)
    }

    /// Removes a branch or a named version. Tags are permanent, and `main` is the
    /// asset's history (`as_of` reads its timeline), so neither can be removed.
    pub fn delete_ref(
        &self,
        slug: &str,
        kind: crate::RefKind,
        name: &str,
        actor: &str,
    ) -> Result<()> {
        if kind == crate::RefKind::Tag {
            return Err(StoreError::invalid(
                "ref kind",
                "tags are permanent and cannot be deleted",
            ));
        }
        if kind == crate::RefKind::Branch && name == "main" {
            return Err(StoreError::invalid(
                "ref name",
                "main is the asset's history and cannot be deleted",
            ));
        }
        let asset = self.asset_key(slug)?;
        let key = crate::keys::ref_key(&asset, kind, name);
        let t = &self.trees;
        let result = [t.refs.clone(), t.meta.clone(), t.audit.clone()].transaction(|tx| {
            let Some(old) = tx[0].remove(key.as_slice())? else {
                return sled::transaction::abort(());
            };
            let subject = format!("{slug}:{}/{name}", kind.prefix());
            append_audit(
                &tx[1],
                &tx[2],
                AuditNote::new(actor, "ref.delete", &subject, &hex::encode(&old)),
            )?;
            Ok(())
        });
        match result {
            Ok(()) => self.flush(),
            Err(TransactionError::Abort(())) => Err(StoreError::UnknownRev {
                what: "ref",
                asset: slug.to_string(),
                name: name.to_string(),
            }),
            Err(TransactionError::Storage(e)) => Err(e.into()),
        }
    }
}
