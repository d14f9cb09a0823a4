//! Committing a version: objects first (durable), then the commit point (one
//! record in the index, flushed; see [`crate::pending`]), then one sled
//! transaction that records the version, moves the branch, extends the timeline,
//! indexes the defects and appends the audit entry. A crash anywhere leaves the
//! version wholly visible or absent; objects written before a crash that never got
//! their commit point are unreachable and GC collects them after its grace period.

use std::collections::BTreeSet;

use ed25519_dalek::{Signer, SigningKey, Verifier, VerifyingKey};
use sled::Transactional;
use sled::transaction::{ConflictableTransactionError, TransactionError};
use twinvault_schema::record::{DefectSet, Signature, TwinVersion};
use twinvault_schema::{ObjectId, decode_record, encode_record};

use crate::audit::{AuditNote, append_audit};
use crate::error::Unabortable;
use crate::keys::{RefKind, VersionEntry, ref_key, timeline_key, track_key};
use crate::pending::{PENDING_KEY, PendingCommit};
use crate::store::now;
use crate::tracks::{Observation, observations, observe};
use crate::{Result, Store, StoreError};

/// A version to commit.
#[derive(Debug, Clone)]
pub struct NewVersion<'a> {
    pub asset: &'a str,
    /// The record; `asset_id` is filled in, `defects` is set from `defects` below.
    pub version: TwinVersion,
    /// The branch to advance; its current target must be the first parent. A
    /// branch that does not exist yet is created at this version.
    pub branch: Option<&'a str>,
    /// Defects observed at this version's epoch; indexed into tracks.
    pub defects: Option<DefectSet>,
    pub actor: &'a str,
}

/// What a commit did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Committed {
    pub id: ObjectId,
    /// False when an identical version was already committed (same inputs, same hash).
    pub created: bool,
}

#[derive(Debug)]
enum Refusal {
    Stale { actual: Option<ObjectId> },
    CorruptTrack(u64),
}

/// Everything a commit's transaction writes, derived from its commit point.
struct Prepared {
    id: ObjectId,
    asset: crate::keys::AssetId,
    slug: String,
    /// The audit entry's subject, `slug@hash`.
    subject: String,
    version: TwinVersion,
    /// The `versions` value: its head and the record.
    entry: Vec<u8>,
    first_parent: Option<ObjectId>,
    seen: Vec<Observation>,
    branch: Option<String>,
    actor: String,
}

impl Prepared {
    fn new(
        slug: &str,
        version: TwinVersion,
        pending: &PendingCommit,
        defects: Option<&DefectSet>,
    ) -> Result<Self> {
        let id = ObjectId::of(&pending.version);
        let asset = version_asset(&version)?;
        let first_parent = version
            .parents
            .first()
            .map(|p| ObjectId::from_slice(&p.hash))
            .transpose()?;
        let entry = VersionEntry {
            asset,
            valid_time: version.valid_time,
            recorded_at: pending.recorded_at,
        }
        .encode_with(&pending.version);
        Ok(Self {
            id,
            asset,
            slug: slug.to_string(),
            subject: format!("{slug}@{}", id.to_hex()),
            version,
            entry,
            first_parent,
            seen: defects.map(observations).unwrap_or_default(),
            branch: pending.branch.clone(),
            actor: pending.actor.clone(),
        })
    }
}

impl Store {
    fn check_references(&self, label: &str, version: &TwinVersion) -> Result<()> {
        let asset = self.slug_of(&version_asset(version)?)?;
        for parent in &version.parents {
            let parent = ObjectId::from_slice(&parent.hash)?;
            let entry = self.version_entry(&parent)?;
            if entry.is_none_or(|e| e.asset.as_slice() != version.asset_id.as_slice()) {
                return Err(StoreError::UnknownRev {
                    what: "parent version",
                    asset,
                    name: parent.to_hex(),
                });
            }
        }
        let singles = [
            ("epoch", version.epoch.as_ref()),
            ("field tree", version.field.as_ref()),
            ("mesh tree", version.mesh.as_ref()),
            ("defect set", version.defects.as_ref()),
            ("point set", version.points.as_ref()),
        ];
        let masks = version
            .change_masks
            .iter()
            .map(|m| ("change mask", Some(m)));
        let registered = version
            .registrations
            .iter()
            .map(|r| ("registered image", r.image.as_ref()));
        for (what, r) in singles.into_iter().chain(masks).chain(registered) {
            if let Some(target) = ObjectId::from_ref(r)?
                && !self.objects().contains(&target)?
            {
                return Err(StoreError::DanglingReference {
                    version: label.to_string(),
                    what,
                    target,
                });
            }
        }
        Ok(())
    }

    /// Commits `new`; see the module docs for the order of writes.
    pub fn commit(&self, new: NewVersion<'_>) -> Result<Committed> {
        // One commit at a time: the commit point below holds one version.
        let _serial = self.commit_lock.lock().unwrap_or_else(|e| e.into_inner());
        let asset = self.asset_key(new.asset)?;
        let mut version = new.version;
        version.asset_id = asset.to_vec();
        if let Some(defects) = &new.defects {
            check_defects(defects)?;
            version.defects = Some(self.objects().put_record(defects)?.to_ref());
        }
        let bytes = encode_record(&version);
        let id = ObjectId::of(&bytes);
        if self.version_entry(&id)?.is_some() {
            return Ok(Committed { id, created: false });
        }
        let label = format!("{}@{}", new.asset, id.short());
        self.check_references(&label, &version)?;
        let pending = PendingCommit {
            recorded_at: now(),
            branch: new.branch.map(str::to_string),
            actor: new.actor.to_string(),
            version: bytes,
        };
        let point = pending.encode()?;
        let prepared = Prepared::new(new.asset, version, &pending, new.defects.as_ref())?;
        // The commit point: once this is durable, the version is committed.
        self.trees.meta.insert(PENDING_KEY, point)?;
        if let Err(e) = self.flush() {
            // Not to be made durable by a later flush. Whether the failed one
            // wrote it is unknown, as after any failed sync; opening decides.
            let _ = self.trees.meta.remove(PENDING_KEY);
            return Err(e);
        }
        let applied = self.apply(&prepared);
        self.trees.meta.remove(PENDING_KEY)?;
        if applied.is_err() {
            // Refused: the commit point must not outlive the refusal.
            self.flush()?;
        }
        applied?;
        Ok(Committed { id, created: true })
    }

    /// Applies the commit whose commit point survived a crash, unless sled had
    /// already written it; then clears the point.
    pub(crate) fn recover_pending_commit(&self) -> Result<()> {
        let Some(bytes) = self.trees.meta.get(PENDING_KEY)? else {
            return Ok(());
        };
        let pending = PendingCommit::decode(&bytes)?;
        let id = ObjectId::of(&pending.version);
        if self.version_entry(&id)?.is_none() {
            let version: TwinVersion = decode_record(&pending.version)
                .map_err(|source| StoreError::Record { id, source })?;
            let defects: Option<DefectSet> = ObjectId::from_ref(version.defects.as_ref())?
                .map(|set| self.objects().get_record(&set))
                .transpose()?;
            let slug = self.slug_of(&version_asset(&version)?)?;
            let prepared = Prepared::new(&slug, version, &pending, defects.as_ref())?;
            match self.apply(&prepared) {
                // The branch had moved, or a track did not decode, before the
                // transaction ran: the commit was refused then, its caller told so.
                Err(e @ (StoreError::StaleRef { .. } | StoreError::InvalidInput { .. })) => {
                    tracing::warn!(
                        "dropped the refused commit {} found at open: {e}",
                        id.short()
                    );
                }
                other => other?,
            }
        }
        self.trees.meta.remove(PENDING_KEY)?;
        self.flush()
    }

    /// The transaction of a commit: the version record, the branch, the
    /// timeline, the defect tracks and the audit entry, all or nothing.
    fn apply(&self, p: &Prepared) -> Result<()> {
        let t = &self.trees;
        let trees = [
            t.versions.clone(),
            t.refs.clone(),
            t.timeline.clone(),
            t.tracks.clone(),
            t.meta.clone(),
            t.audit.clone(),
        ];
        let result = trees.transaction(|tx| {
            let (versions, refs, timeline, tracks, meta, audit) =
                (&tx[0], &tx[1], &tx[2], &tx[3], &tx[4], &tx[5]);
            versions.insert(p.id.as_bytes().as_slice(), p.entry.as_slice())?;
            if let Some(branch) = &p.branch {
                let key = ref_key(&p.asset, RefKind::Branch, branch);
                let actual = refs.get(&key)?.and_then(|v| ObjectId::from_slice(&v).ok());
                // A branch that does not exist yet starts at the first parent.
                if actual.is_some() && actual != p.first_parent {
                    return Err(ConflictableTransactionError::Abort(Refusal::Stale {
                        actual,
                    }));
                }
                refs.insert(key, p.id.as_bytes().as_slice())?;
                if branch == "main" {
                    timeline.insert(timeline_key(&p.asset, p.version.valid_time, &p.id), &[])?;
                }
            }
            for observation in &p.seen {
                let key = track_key(&p.asset, observation.track_id());
                let existing = tracks.get(&key)?;
                let track = observe(existing.as_deref(), &p.version.asset_id, observation)
                    .map_err(|_| {
                        ConflictableTransactionError::Abort(Refusal::CorruptTrack(
                            observation.track_id(),
                        ))
                    })?;
                tracks.insert(key, encode_record(&track))?;
            }
            let detail = format!(
                "branch={} parents={}",
                p.branch.as_deref().unwrap_or("-"),
                p.version.parents.len()
            );
            append_audit(
                meta,
                audit,
                AuditNote::new(&p.actor, "version.commit", &p.subject, &detail),
            )?;
            Ok(())
        });
        match result {
            Ok(()) => Ok(()),
            Err(TransactionError::Abort(Refusal::Stale { actual })) => Err(StoreError::StaleRef {
                asset: p.slug.clone(),
                name: p.branch.clone().unwrap_or_default(),
                expected: p.first_parent.map_or("no version".into(), |id| id.to_hex()),
                actual: actual.map_or("no version".into(), |id| id.to_hex()),
            }),
            Err(TransactionError::Abort(Refusal::CorruptTrack(track))) => Err(StoreError::invalid(
                "tracks index",
                format!("the stored record of track {track} does not decode; run fsck"),
            )),
            Err(TransactionError::Storage(e)) => Err(e.into()),
        }
    }

    /// Reads a version record, verifying its signature when it has one.
    pub fn version(&self, id: &ObjectId) -> Result<TwinVersion> {
        let version = self.load_version(id)?;
        self.verify_signature(id)?;
        Ok(version)
    }

    /// Reads a version record from the index, checking it against its hash.
    pub(crate) fn load_version(&self, id: &ObjectId) -> Result<TwinVersion> {
        let raw = self
            .trees
            .versions
            .get(id.as_bytes())?
            .ok_or(StoreError::MissingObject(*id))?;
        let bytes = raw.get(VersionEntry::LEN..).unwrap_or_default();
        let actual = ObjectId::of(bytes);
        if actual != *id {
            return Err(StoreError::Corrupt {
                id: *id,
                location: format!("{} (versions index)", self.root().display()),
                reason: format!("record hashes to {actual}"),
            });
        }
        decode_record(bytes).map_err(|source| StoreError::Record { id: *id, source })
    }

    /// The version's signature, checked: `Ok(None)` when unsigned.
    pub fn verify_signature(&self, id: &ObjectId) -> Result<Option<Signature>> {
        let Some(bytes) = self.trees.signatures.get(id.as_bytes())? else {
            return Ok(None);
        };
        let sig: Signature = prost::Message::decode(bytes.as_ref())
            .map_err(|e| StoreError::invalid("signature", format!("{id}: {e}")))?;
        let bad = |reason: &str| StoreError::BadSignature {
            version: *id,
            party: sig.party.clone(),
            reason: reason.to_string(),
        };
        let registered = self
            .party(&sig.party)?
            .ok_or_else(|| bad("party is not registered"))?;
        if registered.public_key != sig.public_key {
            return Err(bad("key differs from the party's registered key"));
        }
        let key_bytes: [u8; 32] = sig
            .public_key
            .as_slice()
            .try_into()
            .map_err(|_| bad("key is not 32 bytes"))?;
        let key =
            VerifyingKey::from_bytes(&key_bytes).map_err(|_| bad("key is not an ed25519 point"))?;
        let signature = ed25519_dalek::Signature::from_slice(&sig.signature)
            .map_err(|_| bad("malformed signature"))?;
        key.verify(id.as_bytes(), &signature)
            .map_err(|_| bad("signature does not match the version hash"))?;
        Ok(Some(sig))
    }

    /// Signs version `id` as `party` (whose registered key must be `key`'s).
    pub fn sign_version(&self, id: &ObjectId, party: &str, key: &SigningKey) -> Result<Signature> {
        if self.version_entry(id)?.is_none() {
            return Err(StoreError::MissingObject(*id));
        }
        let public = key.verifying_key().to_bytes().to_vec();
        let registered = self.party(party)?.ok_or_else(|| StoreError::BadSignature {
            version: *id,
            party: party.to_string(),
            reason: "party is not registered".into(),
        })?;
        if registered.public_key != public {
            return Err(StoreError::BadSignature {
                version: *id,
                party: party.to_string(),
                reason: "signing key differs from the party's registered key".into(),
            });
        }
        let signature = Signature {
            party: party.to_string(),
            public_key: public,
            signature: key.sign(id.as_bytes()).to_bytes().to_vec(),
        };
        let bytes = prost::Message::encode_to_vec(&signature);
        let t = &self.trees;
        [t.signatures.clone(), t.meta.clone(), t.audit.clone()].transaction(
            |tx| -> Unabortable {
                tx[0].insert(id.as_bytes().as_slice(), bytes.as_slice())?;
                let mut note = AuditNote::new(party, "version.sign", &id.to_hex(), "");
                note.signature = Some(signature.clone());
                append_audit(&tx[1], &tx[2], note)?;
                Ok(())
            },
        )?;
        self.flush()?;
        Ok(signature)
    }

    /// Every version id of `slug` recorded in the index.
    pub fn version_ids(&self, slug: &str) -> Result<Vec<ObjectId>> {
        let asset = self.asset_key(slug)?;
        let mut out = Vec::new();
        for kv in self.trees.versions.iter() {
            let (k, v) = kv?;
            if VersionEntry::decode(&v).is_some_and(|e| e.asset == asset) {
                out.push(ObjectId::from_slice(&k)?);
            }
        }
        Ok(out)
    }
}

fn version_asset(version: &TwinVersion) -> Result<crate::keys::AssetId> {
    version
        .asset_id
        .as_slice()
        .try_into()
        .map_err(|_| StoreError::invalid("version.asset_id", "not 16 bytes"))
}

fn check_defects(defects: &DefectSet) -> Result<()> {
    twinvault_schema::time::parse_date(&defects.epoch_date)?;
    let mut seen = BTreeSet::new();
    for d in &defects.defects {
        if !seen.insert(d.track_id) {
            return Err(StoreError::invalid(
                "defect_set.defects.track_id",
                format!(
                    "track {} appears twice in epoch {}",
                    d.track_id, defects.epoch_date
                ),
            ));
        }
    }
    Ok(())
}
