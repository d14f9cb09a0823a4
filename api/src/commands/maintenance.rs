//! `twinvault fsck|gc|export|key|sign`: keeping the store sound and provable.

use std::time::Duration;

use anyhow::{Context, bail};
use ed25519_dalek::SigningKey;
use twinvault_schema::ObjectId;
use twinvault_schema::record::Party;
use twinvault_store::{GcPolicy, Store};

use crate::cli::{ExportCommand, GcArgs, KeyCommand, SignArgs};
use crate::output::Output;

pub(crate) fn fsck(store: &Store, out: Output) -> anyhow::Result<()> {
    let report = store.fsck()?;
    out.emit(&report, |r| {
        let mut text = format!(
            "checked {} objects ({} reachable), {} versions, {} refs, {} audit entries, {} signatures\n",
            r.objects_checked, r.objects_reachable, r.versions_checked, r.refs_checked, r.audit_entries, r.signatures_verified
        );
        for l in &r.leftovers {
            text.push_str(&format!("leftover (harmless, gc removes it): {l}\n"));
        }
        for p in &r.problems {
            text.push_str(&format!("PROBLEM: {p}\n"));
        }
        if r.is_clean() {
            text.push_str("clean\n");
        }
        text
    })?;
    if !report.is_clean() {
        bail!("fsck found {} problems", report.problems.len());
    }
    Ok(())
}

pub(crate) fn gc(store: &Store, args: &GcArgs, actor: &str, out: Output) -> anyhow::Result<()> {
    let policy = GcPolicy {
        grace: Duration::from_secs(args.grace_secs),
        keep_unreferenced_versions: Duration::from_secs(args.keep_days.saturating_mul(86_400)),
        dry_run: args.dry_run,
    };
    let report = store.gc(policy, actor)?;
    out.emit(&report, |r| {
        let verb = if r.dry_run { "would free" } else { "freed" };
        let mut text = format!(
            "{verb} {} of {} objects ({} bytes); {} reachable; {} versions dropped\n",
            r.freed.len(),
            r.objects_total,
            r.freed_bytes,
            r.objects_reachable,
            r.versions_dropped.len()
        );
        if r.dry_run {
            for id in &r.freed {
                text.push_str(&format!("  {id}\n"));
            }
        }
        text
    })
}

pub(crate) fn export(store: &Store, cmd: &ExportCommand, out: Output) -> anyhow::Result<()> {
    match cmd {
        ExportCommand::Mesh {
            asset,
            version,
            out: path,
        } => {
            let id = store.resolve(asset, version)?;
            let v = store.version(&id)?;
            let tree = ObjectId::from_ref(v.mesh.as_ref())?
                .ok_or_else(|| anyhow::anyhow!("version {} of {asset} has no mesh", id.short()))?;
            let mesh = twinvault_store::tiles::read_mesh(store.objects(), &tree)?;
            twinvault_ingest::geometry::glb::write_glb(&mesh, path)?;
            out.emit(
                &serde_json::json!({ "version": id.to_hex(), "out": path, "vertices": mesh.positions.len(), "triangles": mesh.triangles.len() }),
                |_| format!("{} triangles of {} -> {}", mesh.triangles.len(), id.short(), path.display()),
            )
        }
        ExportCommand::Poses(args) => super::registered::poses(store, args, out),
        ExportCommand::Coords(args) => super::registered::coords(store, args, out),
        ExportCommand::Masks(args) => super::registered::masks(store, args, out),
        ExportCommand::Parquet { out: dir } => {
            let tables = store.export_parquet(dir)?;
            out.emit(&tables, |tables| {
                tables
                    .iter()
                    .map(|t| format!("{:<13} {:>8} rows  {}", t.table, t.rows, t.path.display()))
                    .collect::<Vec<_>>()
                    .join("\n")
            })
        }
    }
}

pub(crate) fn key(store: &Store, cmd: &KeyCommand, actor: &str, out: Output) -> anyhow::Result<()> {
    match cmd {
        KeyCommand::Generate {
            party,
            role,
            out: path,
        } => {
            if !["authority", "concessionaire", "auditor"].contains(&role.as_str()) {
                bail!("--role {role:?}: expected authority, concessionaire or auditor");
            }
            if path.exists() {
                bail!("{}: exists; refusing to overwrite a key", path.display());
            }
            let key = SigningKey::generate(&mut rand::rngs::OsRng);
            let public = key.verifying_key().to_bytes();
            std::fs::write(path, hex::encode(key.to_bytes()))
                .with_context(|| format!("writing {}", path.display()))?;
            store.register_party(
                &Party {
                    name: party.clone(),
                    role: role.clone(),
                    public_key: public.to_vec(),
                },
                actor,
            )?;
            out.emit(
                &serde_json::json!({ "party": party, "public_key": hex::encode(public) }),
                |_| {
                    format!(
                        "registered {party} ({role}); secret key in {}",
                        path.display()
                    )
                },
            )
        }
    }
}

pub(crate) fn sign(store: &Store, args: &SignArgs, out: Output) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.key)
        .with_context(|| format!("reading {}", args.key.display()))?;
    let bytes: [u8; 32] = hex::decode(text.trim())
        .ok()
        .and_then(|b| b.try_into().ok())
        .ok_or_else(|| {
            anyhow::anyhow!(
                "{}: not a 32-byte hex ed25519 secret key",
                args.key.display()
            )
        })?;
    let key = SigningKey::from_bytes(&bytes);
    let id = store.resolve(&args.asset, &args.rev)?;
    store.sign_version(&id, &args.party, &key)?;
    out.emit(
        &serde_json::json!({ "version": id.to_hex(), "party": args.party }),
        |_| format!("{} signed by {}", id.short(), args.party),
    )
}
