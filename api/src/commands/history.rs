//! `twinvault log|show|diff|tag|defects`: reading history.

use serde::Serialize;
use twinvault_schema::labels::defect_class;
use twinvault_schema::record::TwinVersion;
use twinvault_schema::time::{format_unix, parse_instant};
use twinvault_schema::{ObjectId, ref_hex};
use twinvault_store::{RefKind, Store};

use crate::cli::{DefectsArgs, DiffArgs, LogArgs, ShowArgs, TagArgs};
use crate::output::Output;

/// A version as the CLI prints it.
#[derive(Serialize)]
pub(crate) struct VersionView {
    pub id: String,
    pub parents: Vec<String>,
    pub valid_time: String,
    pub author: String,
    pub message: String,
    pub epoch: Option<String>,
    pub field: Option<String>,
    pub mesh: Option<String>,
    pub defects: Option<String>,
    pub job: Option<String>,
    pub metrics: Vec<(String, f64, String)>,
    pub signed_by: Option<String>,
}

pub(crate) fn version_view(
    store: &Store,
    id: &ObjectId,
    v: &TwinVersion,
) -> anyhow::Result<VersionView> {
    Ok(VersionView {
        id: id.to_hex(),
        parents: v.parents.iter().map(|p| hex::encode(&p.hash)).collect(),
        valid_time: format_unix(v.valid_time),
        author: v.author.clone(),
        message: v.message.clone(),
        epoch: ref_hex(v.epoch.as_ref()),
        field: ref_hex(v.field.as_ref()),
        mesh: ref_hex(v.mesh.as_ref()),
        defects: ref_hex(v.defects.as_ref()),
        job: v
            .job
            .as_ref()
            .map(|j| format!("{} ({})", j.kind, j.code_version)),
        metrics: v
            .metrics
            .iter()
            .map(|m| (m.name.clone(), m.value, m.unit.clone()))
            .collect(),
        signed_by: store.verify_signature(id)?.map(|s| s.party),
    })
}

fn version_text(v: &VersionView) -> String {
    let short = |s: &Option<String>| {
        s.as_deref()
            .map_or("-".to_string(), |h| h[..12].to_string())
    };
    let mut text = format!(
        "version  {}\nvalid    {}\nauthor   {}\nparents  {}\nfield    {}\nmesh     {}\ndefects  {}\n",
        v.id,
        v.valid_time,
        v.author,
        if v.parents.is_empty() {
            "-".into()
        } else {
            v.parents
                .iter()
                .map(|p| &p[..12])
                .collect::<Vec<_>>()
                .join(" ")
        },
        short(&v.field),
        short(&v.mesh),
        short(&v.defects),
    );
    if let Some(job) = &v.job {
        text.push_str(&format!("job      {job}\n"));
    }
    for (name, value, unit) in &v.metrics {
        text.push_str(&format!("metric   {name} = {value} {unit}\n"));
    }
    text.push_str(&format!(
        "signed   {}\n\n    {}\n",
        v.signed_by.as_deref().unwrap_or("-"),
        v.message
    ));
    text
}

pub(crate) fn log(store: &Store, args: &LogArgs, out: Output) -> anyhow::Result<()> {
    let views = store
        .log(&args.asset, &args.rev, args.limit)?
        .iter()
        .map(|(id, v)| version_view(store, id, v))
        .collect::<anyhow::Result<Vec<_>>>()?;
    out.emit(&views, |views| {
        views
            .iter()
            .map(|v| {
                format!(
                    "{}  {}  {}  {}",
                    &v.id[..12],
                    v.valid_time,
                    v.author,
                    v.message
                )
            })
            .collect::<Vec<_>>()
            .join("\n")
    })
}

pub(crate) fn show(store: &Store, args: &ShowArgs, out: Output) -> anyhow::Result<()> {
    let (id, version) = match &args.as_of {
        Some(when) => {
            let t = parse_instant(when)?;
            store.as_of(&args.asset, t)?.ok_or_else(|| {
                anyhow::anyhow!("asset {:?} has no version on main as of {when}", args.asset)
            })?
        }
        None => {
            let id = store.resolve(&args.asset, args.rev.as_deref().unwrap_or("main"))?;
            (id, store.version(&id)?)
        }
    };
    out.emit(&version_view(store, &id, &version)?, version_text)
}

pub(crate) fn diff(store: &Store, args: &DiffArgs, out: Output) -> anyhow::Result<()> {
    let d = store.diff(&args.asset, &args.from, &args.to)?;
    out.emit(&d, |d| {
        let bricks = match &d.changed_bricks {
            Some(b) => format!("{} of {} bricks changed {:?}", b.len(), d.total_bricks, b),
            None if d.field_changed => "field replaced (geometry differs)".into(),
            None => "no field".into(),
        };
        format!(
            "{} -> {}\nfield    {bricks}\nmesh     {} tiles changed\ndefects  +{} -{} ~{}  (added {:?}, removed {:?}, changed {:?})",
            &d.from[..12],
            &d.to[..12],
            d.changed_tiles.len(),
            d.defects_added.len(),
            d.defects_removed.len(),
            d.defects_changed.len(),
            d.defects_added,
            d.defects_removed,
            d.defects_changed
        )
    })
}

pub(crate) fn tag(store: &Store, args: &TagArgs, actor: &str, out: Output) -> anyhow::Result<()> {
    let Some(name) = &args.name else {
        let refs = store.refs(&args.asset)?;
        return out.emit(&refs, |refs| {
            refs.iter()
                .map(|r| format!("{}/{}  {}", r.kind.prefix(), r.name, r.target))
                .collect::<Vec<_>>()
                .join("\n")
        });
    };
    let kind = if args.named {
        RefKind::Name
    } else {
        RefKind::Tag
    };
    let target = store.set_ref(&args.asset, kind, name, &args.rev, actor)?;
    out.emit(
        &serde_json::json!({ "kind": kind, "name": name, "target": target.to_hex() }),
        |_| format!("{}/{name} -> {}", kind.prefix(), target.short()),
    )
}

pub(crate) fn defects(store: &Store, args: &DefectsArgs, out: Output) -> anyhow::Result<()> {
    match args.track {
        Some(track) => {
            let (record, measurements) = store.track_history(&args.asset, track)?;
            let rows: Vec<serde_json::Value> = measurements
                .iter()
                .map(|m| {
                    serde_json::json!({
                        "epoch": m.epoch_date, "length_mm": m.length_mm, "max_width_mm": m.max_width_mm,
                        "area_m2": m.area_m2, "condition_state": m.condition_state,
                    })
                })
                .collect();
            let value = serde_json::json!({
                "track": track, "class": defect_class(record.class), "component": record.component_id,
                "first_seen": record.first_seen, "last_seen": record.last_seen, "measurements": rows,
            });
            out.emit(&value, |_| {
                let mut text = format!(
                    "track {track}: {} on {} ({} .. {})\n",
                    defect_class(record.class),
                    record.component_id,
                    record.first_seen,
                    record.last_seen
                );
                for m in &measurements {
                    text.push_str(&format!(
                        "  {}  length {:8.1} mm  width {:5.2} mm  CS{}\n",
                        m.epoch_date, m.length_mm, m.max_width_mm, m.condition_state
                    ));
                }
                text
            })
        }
        None => {
            let tracks = store.tracks(&args.asset)?;
            let rows: Vec<serde_json::Value> = tracks
                .iter()
                .map(|t| {
                    serde_json::json!({ "track": t.id, "class": defect_class(t.class), "component": t.component_id,
                        "first_seen": t.first_seen, "last_seen": t.last_seen })
                })
                .collect();
            out.emit(&rows, |_| {
                tracks
                    .iter()
                    .map(|t| {
                        format!(
                            "{:>8}  {:<14} {:<12} {} .. {}",
                            t.id,
                            defect_class(t.class),
                            t.component_id,
                            t.first_seen,
                            t.last_seen
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("\n")
            })
        }
    }
}
