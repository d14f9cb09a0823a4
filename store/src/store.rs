//! The store: one folder holding the object files, the sled index and a marker
//! file that says which format wrote it.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use sled::Transactional;
use twinvault_schema::record::{Asset, AssetKind, Epoch, Party};
use twinvault_schema::{ObjectId, decode_record, encode_record};

use crate::audit::{AuditNote, append_audit};
use crate::backend::{LocalBackend, ObjectBackend};
use crate::keys::{ASSET_ID_LEN, AssetId, RefKind, VersionEntry, concat, ref_key};
use crate::{Objects, Result, StoreError};

/// The on-disk format this build writes and the newest it reads. 2: a commit
/// leaves a commit point in the index that opening applies (older builds would
/// ignore it); a format-1 store is marked 2 when this build opens it.
pub const STORE_FORMAT: u32 = 2;
const MARKER: &str = "twinvault.store";

/// The sled trees of the index, one per kind of key.
#[derive(Debug, Clone)]
pub(crate) struct Trees {
    pub db: sled::Db,
    pub meta: sled::Tree,
    pub assets: sled::Tree,
    pub asset_ids: sled::Tree,
    pub epochs: sled::Tree,
    pub versions: sled::Tree,
    pub refs: sled::Tree,
    pub timeline: sled::Tree,
    pub tracks: sled::Tree,
    pub jobs: sled::Tree,
    pub signatures: sled::Tree,
    pub parties: sled::Tree,
    pub knowledge: sled::Tree,
    pub audit: sled::Tree,
    pub tokens: sled::Tree,
}

impl Trees {
    fn open(path: &Path) -> Result<Self> {
        let config = sled::Config::new()
            .path(path)
            .mode(sled::Mode::LowSpace)
            .cache_capacity(index_cache_bytes())
            // Every write path flushes itself before returning; a background
            // flusher would only add fsyncs that collide with theirs.
            .flush_every_ms(None);
        let db = open_waiting_for_lock(&config)?;
        let t = |name: &str| db.open_tree(name);
        Ok(Self {
            meta: t("meta")?,
            assets: t("assets")?,
            asset_ids: t("asset_ids")?,
            epochs: t("epochs")?,
            versions: t("versions")?,
            refs: t("refs")?,
            timeline: t("timeline")?,
            tracks: t("tracks")?,
            jobs: t("jobs")?,
            signatures: t("signatures")?,
            parties: t("parties")?,
            knowledge: t("knowledge")?,
            audit: t("audit")?,
            tokens: t("tokens")?,
            db,
        })
    }
}

/// How long opening waits for the index lock: a store dropped in this process
/// releases it only once sled's deferred cleanup has run, a moment later.
const LOCK_WAIT: std::time::Duration = std::time::Duration::from_secs(2);

/// Opens the index, retrying while its file lock is held; then the error says
/// another process has the store open.
fn open_waiting_for_lock(config: &sled::Config) -> Result<sled::Db> {
    let start = std::time::Instant::now();
    loop {
        match config.open() {
            Err(sled::Error::Io(e))
                if e.to_string().contains("could not acquire lock")
                    && start.elapsed() < LOCK_WAIT =>
            {
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            other => return Ok(other?),
        }
    }
}

/// A twinvault store: content-addressed objects plus the sled index over them.
#[derive(Debug, Clone)]
pub struct Store {
    root: PathBuf,
    objects: Objects,
    pub(crate) trees: Trees,
    /// Serializes commits (see [`crate::pending`]); clones share it.
    pub(crate) commit_lock: Arc<std::sync::Mutex<()>>,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Marker {
    format: u32,
    created_at: i64,
}

/// sled's page cache. History queries stay flat only while the hot part of the
/// index is cached; `TWINVAULT_INDEX_CACHE_MB` sets it (default 1024, an upper
/// bound: sled holds only what it has read).
fn index_cache_bytes() -> u64 {
    let mb = std::env::var("TWINVAULT_INDEX_CACHE_MB")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(1024);
    mb << 20
}

pub(crate) fn now() -> i64 {
    chrono::Utc::now().timestamp()
}

/// The id of the asset named `slug`: derived from the slug so that the same asset
/// set up twice gets the same id, and so the same version hashes.
pub fn asset_id_for(slug: &str) -> AssetId {
    let hash = blake3::hash(format!("twinvault asset {slug}").as_bytes());
    let mut id = [0u8; ASSET_ID_LEN];
    id.copy_from_slice(&hash.as_bytes()[..ASSET_ID_LEN]);
    id
}

fn check_slug(slug: &str) -> Result<()> {
    let ok = !slug.is_empty()
        && slug.len() <= 64
        && slug
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
        && !slug.starts_with('-');
    if ok {
        Ok(())
    } else {
        Err(StoreError::invalid(
            "asset name",
            format!("{slug:?}: use 1-64 lowercase letters, digits, '-' or '_'"),
        ))
    }
}

fn check_ref_name(name: &str) -> Result<()> {
    if name.is_empty()
        || name.len() > 128
        || name.contains(char::is_whitespace)
        || name.contains('/')
    {
        return Err(StoreError::invalid(
            "ref name",
            format!("{name:?}: use 1-128 characters, no spaces or '/'"),
        ));
    }
    Ok(())
}

/// Writes the marker of the current format: temp file, fsync, rename, fsync of
/// the folder, so a crash leaves the old marker or the new one.
fn write_marker(root: &Path, created_at: i64) -> Result<()> {
    let marker = root.join(MARKER);
    let text = serde_json::to_string_pretty(&Marker {
        format: STORE_FORMAT,
        created_at,
    })
    .map_err(|e| StoreError::invalid("marker", e.to_string()))?;
    let tmp = root.join(format!("{MARKER}.tmp"));
    fs::write(&tmp, text)
        .and_then(|()| fs::File::open(&tmp)?.sync_all())
        .and_then(|()| fs::rename(&tmp, &marker))
        .and_then(|()| fs::File::open(root)?.sync_all())
        .map_err(|e| StoreError::io(&marker, e))
}

/// A ref of an asset and the version it points at.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct RefEntry {
    pub kind: RefKind,
    pub name: String,
    pub target: String,
}

impl Store {
    /// Creates a new store in `dir` (created if missing; must not hold a store).
    pub fn init(dir: impl AsRef<Path>) -> Result<Self> {
        let root = dir.as_ref().to_path_buf();
        let marker = root.join(MARKER);
        if marker.exists() {
            return Err(StoreError::AlreadyExists { path: root });
        }
        fs::create_dir_all(&root).map_err(|e| StoreError::io(&root, e))?;
        let objects = Objects::new(Arc::new(LocalBackend::open(root.join("objects"))?));
        let trees = Trees::open(&root.join("index"))?;
        // The marker goes last: a folder with a marker is a complete store.
        write_marker(&root, now())?;
        Ok(Self {
            root,
            objects,
            trees,
            commit_lock: Arc::default(),
        })
    }

    /// Opens the store in `dir` with objects in its own `objects/` folder.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self> {
        let root = dir.as_ref().to_path_buf();
        Self::check_marker(&root)?;
        let backend = Arc::new(LocalBackend::open(root.join("objects"))?);
        Self::open_with_backend(root, backend)
    }

    /// Opens the store in `dir` with its objects in `backend` (an S3 bucket, say);
    /// the index stays in `dir`.
    pub fn open_with_backend(
        dir: impl AsRef<Path>,
        backend: Arc<dyn ObjectBackend>,
    ) -> Result<Self> {
        let root = dir.as_ref().to_path_buf();
        let marker = Self::check_marker(&root)?;
        let trees = Trees::open(&root.join("index"))?;
        // Under the index lock, so no other process upgrades it at the same time.
        if marker.format < STORE_FORMAT {
            write_marker(&root, marker.created_at)?;
        }
        let store = Self {
            root,
            objects: Objects::new(backend),
            trees,
            commit_lock: Arc::default(),
        };
        store.recover_pending_commit()?;
        Ok(store)
    }

    fn check_marker(root: &Path) -> Result<Marker> {
        let not_a_store = |reason: String| StoreError::NotAStore {
            path: root.to_path_buf(),
            reason,
        };
        if !root.is_dir() {
            return Err(not_a_store("no such folder".into()));
        }
        let text = fs::read_to_string(root.join(MARKER))
            .map_err(|e| not_a_store(format!("{MARKER}: {e}")))?;
        let marker: Marker =
            serde_json::from_str(&text).map_err(|e| not_a_store(format!("{MARKER}: {e}")))?;
        if marker.format > STORE_FORMAT {
            return Err(StoreError::FutureFormat {
                path: root.to_path_buf(),
                found: marker.format,
                supported: STORE_FORMAT,
            });
        }
        Ok(marker)
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn objects(&self) -> &Objects {
        &self.objects
    }

    /// Makes everything committed so far durable.
    pub fn flush(&self) -> Result<()> {
        self.trees.db.flush()?;
        Ok(())
    }

    // ----- assets -----

    /// Registers a new asset.
    pub fn create_asset(
        &self,
        slug: &str,
        kind: AssetKind,
        name: &str,
        actor: &str,
    ) -> Result<Asset> {
        check_slug(slug)?;
        let asset = Asset {
            id: asset_id_for(slug).to_vec(),
            slug: slug.to_string(),
            kind: kind as i32,
            name: name.to_string(),
            created_at: now(),
            ..Default::default()
        };
        self.put_asset(&asset, actor, true)?;
        Ok(asset)
    }

    /// Replaces an asset's record (components, location, concession).
    pub fn update_asset(&self, asset: &Asset, actor: &str) -> Result<()> {
        self.put_asset(asset, actor, false)
    }

    fn put_asset(&self, asset: &Asset, actor: &str, create: bool) -> Result<()> {
        let bytes = encode_record(asset);
        let t = &self.trees;
        let result = [
            t.assets.clone(),
            t.asset_ids.clone(),
            t.meta.clone(),
            t.audit.clone(),
        ]
        .transaction(|tx| {
            let (assets, ids, meta, audit) = (&tx[0], &tx[1], &tx[2], &tx[3]);
            let exists = assets.get(asset.slug.as_bytes())?.is_some();
            if exists == create {
                return sled::transaction::abort(());
            }
            assets.insert(asset.slug.as_bytes(), bytes.as_slice())?;
            ids.insert(asset.id.as_slice(), asset.slug.as_bytes())?;
            let action = if create {
                "asset.create"
            } else {
                "asset.update"
            };
            append_audit(meta, audit, AuditNote::new(actor, action, &asset.slug, ""))?;
            Ok(())
        });
        match result {
            Ok(()) => self.flush(),
            Err(sled::transaction::TransactionError::Abort(())) if create => {
                Err(StoreError::AssetExists(asset.slug.clone()))
            }
            Err(sled::transaction::TransactionError::Abort(())) => {
                Err(StoreError::UnknownAsset(asset.slug.clone()))
            }
            Err(sled::transaction::TransactionError::Storage(e)) => Err(e.into()),
        }
    }

    pub fn asset(&self, slug: &str) -> Result<Asset> {
        let bytes = self
            .trees
            .assets
            .get(slug.as_bytes())?
            .ok_or_else(|| StoreError::UnknownAsset(slug.to_string()))?;
        Ok(decode_record(&bytes)?)
    }

    pub(crate) fn asset_key(&self, slug: &str) -> Result<AssetId> {
        let asset = self.asset(slug)?;
        asset
            .id
            .as_slice()
            .try_into()
            .map_err(|_| StoreError::invalid("asset.id", format!("{slug}: not 16 bytes")))
    }

    pub(crate) fn slug_of(&self, asset: &AssetId) -> Result<String> {
        let slug = self
            .trees
            .asset_ids
            .get(asset)?
            .ok_or_else(|| StoreError::UnknownAsset(hex::encode(asset)))?;
        Ok(String::from_utf8_lossy(&slug).into_owned())
    }

    pub fn assets(&self) -> Result<Vec<Asset>> {
        self.trees
            .assets
            .iter()
            .map(|kv| Ok(decode_record(&kv?.1)?))
            .collect()
    }

    // ----- epochs -----

    /// Records an epoch of `slug`; the epoch record (and its images) must already be
    /// objects or are written here. One epoch per date.
    pub fn add_epoch(&self, slug: &str, epoch: &Epoch, actor: &str) -> Result<ObjectId> {
        let asset = self.asset_key(slug)?;
        twinvault_schema::time::parse_date(&epoch.date)?;
        for image in &epoch.images {
            let id = ObjectId::from_slice(&image.hash)?;
            if !self.objects.contains(&id)? {
                return Err(StoreError::MissingObject(id));
            }
        }
        let mut record = epoch.clone();
        record.asset_id = asset.to_vec();
        let id = self.objects.put_record(&record)?;
        let key = concat(&[&asset, epoch.date.as_bytes()]);
        let t = &self.trees;
        let result = [t.epochs.clone(), t.meta.clone(), t.audit.clone()].transaction(|tx| {
            if let Some(existing) = tx[0].get(&key)? {
                return sled::transaction::abort(existing.to_vec());
            }
            tx[0].insert(key.as_slice(), id.as_bytes().as_slice())?;
            let note = AuditNote::new(
                actor,
                "epoch.add",
                &format!("{slug}@{}", epoch.date),
                &id.to_hex(),
            );
            append_audit(&tx[1], &tx[2], note)?;
            Ok(())
        });
        match result {
            Ok(()) => {
                self.flush()?;
                Ok(id)
            }
            Err(sled::transaction::TransactionError::Abort(existing)) => Err(StoreError::invalid(
                "epoch date",
                format!(
                    "{slug} already has an epoch on {} ({})",
                    epoch.date,
                    ObjectId::from_slice(&existing)
                        .map(|i| i.short())
                        .unwrap_or_default()
                ),
            )),
            Err(sled::transaction::TransactionError::Storage(e)) => Err(e.into()),
        }
    }

    /// The epochs of `slug` by date.
    pub fn epochs(&self, slug: &str) -> Result<Vec<(String, ObjectId)>> {
        let asset = self.asset_key(slug)?;
        self.trees
            .epochs
            .scan_prefix(asset)
            .map(|kv| {
                let (k, v) = kv?;
                let date = String::from_utf8_lossy(&k[ASSET_ID_LEN..]).into_owned();
                Ok((date, ObjectId::from_slice(&v)?))
            })
            .collect()
    }

    pub fn epoch(&self, slug: &str, date: &str) -> Result<(ObjectId, Epoch)> {
        let asset = self.asset_key(slug)?;
        let key = concat(&[&asset, date.as_bytes()]);
        let id = self
            .trees
            .epochs
            .get(key)?
            .ok_or_else(|| StoreError::UnknownRev {
                what: "epoch",
                asset: slug.to_string(),
                name: date.to_string(),
            })?;
        let id = ObjectId::from_slice(&id)?;
        Ok((id, self.objects.get_record(&id)?))
    }

    // ----- parties -----

    /// Registers a party whose public key verifies its signatures. A party keeps
    /// its key: replacing it would silently unverify every signature it made.
    pub fn register_party(&self, party: &Party, actor: &str) -> Result<()> {
        if party.public_key.len() != 32 {
            return Err(StoreError::invalid(
                "party.public_key",
                format!("{} bytes, an ed25519 key has 32", party.public_key.len()),
            ));
        }
        let bytes = prost::Message::encode_to_vec(party);
        let t = &self.trees;
        [t.parties.clone(), t.meta.clone(), t.audit.clone()]
            .transaction(|tx| {
                let existing = tx[0].get(party.name.as_bytes())?;
                let other_key = existing.is_some_and(|e| {
                    <Party as prost::Message>::decode(e.as_ref())
                        .map_or(true, |p| p.public_key != party.public_key)
                });
                if other_key {
                    return sled::transaction::abort(());
                }
                tx[0].insert(party.name.as_bytes(), bytes.as_slice())?;
                let detail = hex::encode(&party.public_key);
                append_audit(
                    &tx[1],
                    &tx[2],
                    AuditNote::new(actor, "party.register", &party.name, &detail),
                )?;
                Ok(())
            })
            .map_err(|e: sled::transaction::TransactionError<()>| match e {
                sled::transaction::TransactionError::Storage(e) => StoreError::from(e),
                sled::transaction::TransactionError::Abort(()) => StoreError::invalid(
                    "party.name",
                    format!("{:?} is registered with another key", party.name),
                ),
            })?;
        self.flush()
    }

    pub fn party(&self, name: &str) -> Result<Option<Party>> {
        match self.trees.parties.get(name.as_bytes())? {
            Some(bytes) => Ok(Some(
                prost::Message::decode(bytes.as_ref())
                    .map_err(|e| StoreError::invalid("party", format!("{name}: {e}")))?,
            )),
            None => Ok(None),
        }
    }

    // ----- versions and refs -----

    pub(crate) fn version_entry(&self, id: &ObjectId) -> Result<Option<VersionEntry>> {
        Ok(self
            .trees
            .versions
            .get(id.as_bytes())?
            .and_then(|v| VersionEntry::decode(&v)))
    }

    /// The ref `name` of `kind`, if set.
    pub fn get_ref(&self, slug: &str, kind: RefKind, name: &str) -> Result<Option<ObjectId>> {
        let asset = self.asset_key(slug)?;
        self.trees
            .refs
            .get(ref_key(&asset, kind, name))?
            .map(|v| ObjectId::from_slice(&v).map_err(StoreError::from))
            .transpose()
    }

    /// Every ref of `slug`, branches first.
    pub fn refs(&self, slug: &str) -> Result<Vec<RefEntry>> {
        let asset = self.asset_key(slug)?;
        let mut out = Vec::new();
        for kv in self.trees.refs.scan_prefix(asset) {
            let (k, v) = kv?;
            let Some(kind) = RefKind::from_byte(k[ASSET_ID_LEN]) else {
                continue;
            };
            out.push(RefEntry {
                kind,
                name: String::from_utf8_lossy(&k[ASSET_ID_LEN + 1..]).into_owned(),
                target: ObjectId::from_slice(&v)?.to_hex(),
            });
        }
        Ok(out)
    }

    /// Points the tag or named version `name` at `rev`. Tags never move: setting
    /// an existing tag is refused, even to the same version.
    pub fn set_ref(
        &self,
        slug: &str,
        kind: RefKind,
        name: &str,
        rev: &str,
        actor: &str,
    ) -> Result<ObjectId> {
        check_ref_name(name)?;
        if kind == RefKind::Branch {
            return Err(StoreError::invalid(
                "ref kind",
                "branches move only by commits; use a tag or a named version",
            ));
        }
        let target = self.resolve(slug, rev)?;
        let asset = self.asset_key(slug)?;
        let key = ref_key(&asset, kind, name);
        let t = &self.trees;
        let result = [t.refs.clone(), t.meta.clone(), t.audit.clone()].transaction(|tx| {
            if kind == RefKind::Tag
                && let Some(existing) = tx[0].get(&key)?
            {
                return sled::transaction::abort(existing.to_vec());
            }
            tx[0].insert(key.as_slice(), target.as_bytes().as_slice())?;
            let subject = format!("{slug}:{}/{name}", kind.prefix());
            append_audit(
                &tx[1],
                &tx[2],
                AuditNote::new(actor, "ref.set", &subject, &target.to_hex()),
            )?;
            Ok(())
        });
        match result {
            Ok(()) => {
                self.flush()?;
                Ok(target)
            }
            Err(sled::transaction::TransactionError::Abort(existing)) => {
                Err(StoreError::TagExists {
                    asset: slug.to_string(),
                    name: name.to_string(),
                    target: ObjectId::from_slice(&existing)?,
                })
            }
            Err(sled::transaction::TransactionError::Storage(e)) => Err(e.into()),
        }
    }

    /// Resolves a revision of `slug`: `main` (any branch), `tags/NAME`, `names/NAME`,
    /// a bare tag or name, or a version id (full hex or a unique prefix of ≥ 6 digits).
    pub fn resolve(&self, slug: &str, rev: &str) -> Result<ObjectId> {
        let asset = self.asset_key(slug)?;
        let unknown = || StoreError::UnknownRev {
            what: "revision",
            asset: slug.to_string(),
            name: rev.to_string(),
        };
        let explicit = [
            ("heads/", RefKind::Branch),
            ("tags/", RefKind::Tag),
            ("names/", RefKind::Name),
        ];
        for (prefix, kind) in explicit {
            if let Some(name) = rev.strip_prefix(prefix) {
                return self.get_ref(slug, kind, name)?.ok_or_else(unknown);
            }
        }
        for kind in [RefKind::Branch, RefKind::Tag, RefKind::Name] {
            if let Some(id) = self.get_ref(slug, kind, rev)? {
                return Ok(id);
            }
        }
        let is_hex = rev.len() >= 6 && rev.chars().all(|c| c.is_ascii_hexdigit());
        if !is_hex {
            return Err(unknown());
        }
        let rev = rev.to_ascii_lowercase();
        let even = &rev[..rev.len() & !1];
        let prefix = hex::decode(even).map_err(|_| unknown())?;
        let mut found = None;
        for kv in self.trees.versions.scan_prefix(prefix) {
            let (k, v) = kv?;
            let id = ObjectId::from_slice(&k)?;
            let belongs = VersionEntry::decode(&v).is_some_and(|e| e.asset == asset);
            if belongs && id.to_hex().starts_with(&rev) {
                if found.is_some() {
                    return Err(StoreError::invalid(
                        "revision",
                        format!("{rev} is ambiguous"),
                    ));
                }
                found = Some(id);
            }
        }
        found.ok_or_else(unknown)
    }
}
