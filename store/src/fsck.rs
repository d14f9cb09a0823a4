//! `fsck`: every object re-hashed, every reference resolved, the audit chain walked,
//! every signature verified.

use twinvault_schema::ObjectId;

use crate::graph::Node;
use crate::keys::{ASSET_ID_LEN, RefKind, VersionEntry};
use crate::{Result, Store};

/// What `fsck` found. Clean when `problems` is empty; leftovers of interrupted
/// writes are reported but harmless.
#[derive(Debug, Default, Clone, serde::Serialize)]
pub struct FsckReport {
    pub objects_checked: u64,
    pub objects_reachable: u64,
    pub versions_checked: u64,
    pub refs_checked: u64,
    pub audit_entries: u64,
    pub signatures_verified: u64,
    pub leftovers: Vec<String>,
    pub problems: Vec<String>,
}

impl FsckReport {
    pub fn is_clean(&self) -> bool {
        self.problems.is_empty()
    }
}

impl Store {
    /// Every object the index names directly: versions, epochs, asset concessions.
    pub(crate) fn index_roots(&self) -> Result<Vec<(Node, ObjectId)>> {
        let mut roots = Vec::new();
        for kv in self.trees.versions.iter() {
            roots.push((Node::Version, ObjectId::from_slice(&kv?.0)?));
        }
        for kv in self.trees.epochs.iter() {
            roots.push((Node::Epoch, ObjectId::from_slice(&kv?.1)?));
        }
        for kv in self.trees.knowledge.iter() {
            roots.push((
                Node::Leaf("knowledge document"),
                ObjectId::from_slice(&kv?.1)?,
            ));
        }
        for asset in self.assets()? {
            if let Some(c) = ObjectId::from_ref(asset.concession.as_ref())? {
                roots.push((Node::Concession, c));
            }
        }
        Ok(roots)
    }

    /// Checks the whole store; reports problems instead of stopping at the first.
    pub fn fsck(&self) -> Result<FsckReport> {
        let mut report = FsckReport::default();
        for id in self.objects().backend().list()? {
            report.objects_checked += 1;
            if let Err(e) = self.objects().get(&id) {
                report.problems.push(e.to_string());
            }
        }
        for kv in self.trees.versions.iter() {
            let (k, v) = kv?;
            report.versions_checked += 1;
            let id = ObjectId::from_slice(&k)?;
            if VersionEntry::decode(&v).is_none() {
                report
                    .problems
                    .push(format!("versions index: entry of {id} is malformed"));
            } else if let Err(e) = self.load_version(&id) {
                report.problems.push(e.to_string());
            }
            match self.verify_signature(&id) {
                Ok(Some(_)) => report.signatures_verified += 1,
                Ok(None) => {}
                Err(e) => report.problems.push(e.to_string()),
            }
        }
        let mut dangling = Vec::new();
        let reached = self.walk(self.index_roots()?, |node, id, reason| {
            dangling.push(format!("{} {id} is referenced but {reason}", node.name()));
        })?;
        report.objects_reachable = reached.len() as u64;
        report.problems.extend(dangling);
        for kv in self.trees.refs.iter() {
            let (k, v) = kv?;
            report.refs_checked += 1;
            let name =
                String::from_utf8_lossy(k.get(ASSET_ID_LEN + 1..).unwrap_or_default()).into_owned();
            let kind = k.get(ASSET_ID_LEN).and_then(|b| RefKind::from_byte(*b));
            let target = ObjectId::from_slice(&v)?;
            if !self.trees.versions.contains_key(target.as_bytes())? {
                let kind = kind.map_or("?", RefKind::prefix);
                report.problems.push(format!(
                    "ref {kind}/{name} points at {target}, which is not a version"
                ));
            }
        }
        for kv in self.trees.timeline.iter() {
            let (k, _) = kv?;
            let named = k.get(ASSET_ID_LEN + 8..).map(ObjectId::from_slice);
            match named {
                Some(Ok(id)) if self.trees.versions.contains_key(id.as_bytes())? => {}
                Some(Ok(id)) => report.problems.push(format!(
                    "main's timeline names {id}, which is not a version"
                )),
                _ => report
                    .problems
                    .push(format!("timeline: malformed key {}", hex::encode(&k))),
            }
        }
        match self.verify_audit_chain() {
            Ok(n) => report.audit_entries = n,
            Err(e) => report.problems.push(e.to_string()),
        }
        report.leftovers = self.objects().backend().leftovers()?;
        Ok(report)
    }
}
