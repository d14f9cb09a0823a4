//! Questions over history: the log of a revision, the version current at a time,
//! what changed between two versions, and how one defect evolved.

use std::collections::{BTreeMap, BinaryHeap};

use twinvault_schema::record::{
    DefectSet, DefectTrack, FieldTree, Measurement, MeshTree, TwinVersion,
};
use twinvault_schema::{ObjectId, decode_record};

use crate::bricks::changed_bricks;
use crate::keys::{ASSET_ID_LEN, concat, time_key, track_key};
use crate::tiles::changed_tiles;
use crate::{Result, Store, StoreError};

/// How two versions differ.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct VersionDiff {
    pub from: String,
    pub to: String,
    /// Brick indices whose content differs; `None` when the grids do not correspond
    /// (different geometry) or either version has no field.
    pub changed_bricks: Option<Vec<u32>>,
    pub total_bricks: usize,
    pub field_changed: bool,
    pub changed_tiles: Vec<[i32; 3]>,
    pub mesh_changed: bool,
    pub defects_added: Vec<u64>,
    pub defects_removed: Vec<u64>,
    pub defects_changed: Vec<u64>,
}

#[derive(PartialEq, Eq, PartialOrd, Ord)]
struct Pending(i64, ObjectId);

impl Store {
    /// The ancestry of `rev`, newest first (by valid time, then id), at most `limit`.
    pub fn log(&self, slug: &str, rev: &str, limit: usize) -> Result<Vec<(ObjectId, TwinVersion)>> {
        let head = self.resolve(slug, rev)?;
        let mut heap = BinaryHeap::new();
        let mut loaded: BTreeMap<ObjectId, TwinVersion> = BTreeMap::new();
        let first = self.version(&head)?;
        heap.push(Pending(first.valid_time, head));
        loaded.insert(head, first);
        let mut out = Vec::new();
        while let Some(Pending(_, id)) = heap.pop() {
            if out.len() >= limit {
                break;
            }
            let Some(version) = loaded.get(&id).cloned() else {
                continue;
            };
            for parent in &version.parents {
                let parent = ObjectId::from_slice(&parent.hash)?;
                if let std::collections::btree_map::Entry::Vacant(slot) = loaded.entry(parent) {
                    let record = self.version(&parent)?;
                    heap.push(Pending(record.valid_time, parent));
                    slot.insert(record);
                }
            }
            out.push((id, version));
        }
        Ok(out)
    }

    /// The version of `slug`'s `main` that described the asset at `time` (seconds,
    /// UTC): the latest one whose valid time is not after it.
    pub fn as_of(&self, slug: &str, time: i64) -> Result<Option<(ObjectId, TwinVersion)>> {
        let asset = self.asset_key(slug)?;
        // Every key of this asset with valid time <= `time` sorts before `end`.
        let end = concat(&[&asset, &time_key(time.saturating_add(1))]);
        let Some(kv) = self.trees.timeline.range(asset.to_vec()..end).next_back() else {
            return Ok(None);
        };
        let (k, _) = kv?;
        let id = ObjectId::from_slice(&k[ASSET_ID_LEN + 8..])?;
        Ok(Some((id, self.version(&id)?)))
    }

    /// The track `track` of `slug` and its measurements in epoch order: one index
    /// lookup, so the cost follows the track's own length, not the store's.
    pub fn track_history(&self, slug: &str, track: u64) -> Result<(DefectTrack, Vec<Measurement>)> {
        let asset = self.asset_key(slug)?;
        let key = track_key(&asset, track);
        let record = self
            .trees
            .tracks
            .get(&key)?
            .ok_or_else(|| StoreError::UnknownRev {
                what: "defect track",
                asset: slug.to_string(),
                name: track.to_string(),
            })?;
        let mut record: DefectTrack = decode_record(&record)?;
        let measurements = std::mem::take(&mut record.measurements);
        Ok((record, measurements))
    }

    /// Tracks of `slug`, in id order.
    pub fn tracks(&self, slug: &str) -> Result<Vec<DefectTrack>> {
        let asset = self.asset_key(slug)?;
        self.trees
            .tracks
            .scan_prefix(asset)
            .map(|kv| Ok(decode_record(&kv?.1)?))
            .collect()
    }

    /// What changed from `from` to `to`.
    pub fn diff(&self, slug: &str, from: &str, to: &str) -> Result<VersionDiff> {
        let (a_id, b_id) = (self.resolve(slug, from)?, self.resolve(slug, to)?);
        let (a, b) = (self.version(&a_id)?, self.version(&b_id)?);
        let mut diff = VersionDiff {
            from: a_id.to_hex(),
            to: b_id.to_hex(),
            ..Default::default()
        };
        diff.field_changed = a.field != b.field;
        if let (Some(fa), Some(fb)) = (
            ObjectId::from_ref(a.field.as_ref())?,
            ObjectId::from_ref(b.field.as_ref())?,
        ) {
            let (ta, tb): (FieldTree, FieldTree) = (
                self.objects().get_record(&fa)?,
                self.objects().get_record(&fb)?,
            );
            diff.total_bricks = tb.bricks.len();
            diff.changed_bricks = changed_bricks(&ta, &tb);
        }
        diff.mesh_changed = a.mesh != b.mesh;
        let mesh_of = |v: &TwinVersion| -> Result<MeshTree> {
            match ObjectId::from_ref(v.mesh.as_ref())? {
                Some(id) => self.objects().get_record(&id),
                None => Ok(MeshTree::default()),
            }
        };
        if diff.mesh_changed {
            diff.changed_tiles = changed_tiles(&mesh_of(&a)?, &mesh_of(&b)?);
        }
        let defects_of =
            |v: &TwinVersion| -> Result<BTreeMap<u64, twinvault_schema::record::Defect>> {
                let set: DefectSet = match ObjectId::from_ref(v.defects.as_ref())? {
                    Some(id) => self.objects().get_record(&id)?,
                    None => DefectSet::default(),
                };
                // Compare what was observed, not where or when it was photographed.
                Ok(set
                    .defects
                    .into_iter()
                    .map(|mut d| {
                        d.mask = None;
                        d.source_image.clear();
                        if let Some(m) = d.measurement.as_mut() {
                            m.epoch_date.clear();
                        }
                        (d.track_id, d)
                    })
                    .collect())
            };
        let (da, db) = (defects_of(&a)?, defects_of(&b)?);
        for (track, defect) in &db {
            match da.get(track) {
                None => diff.defects_added.push(*track),
                Some(old) if old != defect => diff.defects_changed.push(*track),
                Some(_) => {}
            }
        }
        diff.defects_removed = da.keys().filter(|t| !db.contains_key(t)).copied().collect();
        Ok(diff)
    }
}
