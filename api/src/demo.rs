//! The main job on the embedded default, until the pipeline issues land: one
//! asset, three inspection epochs, three versions that each change a few bricks
//! of the field and a few tiles of the mesh, defects that grow, a tag, and the
//! history questions an auditor asks of them.

use std::path::Path;

use serde::Serialize;
use twinvault_diagnose::rate::{Case, rate};
use twinvault_schema::labels::defect_class;
use twinvault_schema::record::{
    AssetKind, Component, ComponentKind, Defect, DefectClass, DefectSet, Epoch, FieldConfig,
    JobSpec, Measurement, Metric, Parameter, TwinVersion,
};
use twinvault_schema::time::{date_to_unix, parse_date, parse_instant};
use twinvault_schema::{Grid, Mesh, ObjectId};
use twinvault_store::bricks::write_grid;
use twinvault_store::tiles::write_mesh;
use twinvault_store::{FsckReport, NewVersion, RefKind, Store, VersionDiff};

use crate::demo_data::{carve_spall, deck_field, dent_mesh};

pub const ASSET: &str = "demo-bridge";
const ACTOR: &str = "concessionaire";

/// One version the demo committed.
#[derive(Debug, Clone, Serialize)]
pub struct DemoVersion {
    pub id: String,
    pub epoch: String,
    pub message: String,
}

/// What the demo did and found.
#[derive(Debug, Clone, Serialize)]
pub struct DemoSummary {
    pub versions: Vec<DemoVersion>,
    pub log: Vec<String>,
    pub diff_first_last: VersionDiff,
    pub as_of_2027_05_01: String,
    pub crack_track: Vec<(String, f64, f64)>,
    pub fsck_clean: bool,
    pub fsck_objects: u64,
    pub audit_entries: u64,
}

struct Step {
    date: &'static str,
    message: &'static str,
    damage: fn(&mut Grid, &mut Mesh),
    defects: fn(&str) -> Vec<Defect>,
}

/// The condition state the provision table gives a reinforced-concrete deck
/// defect, so the demo's records agree with its own rating and forecasts.
fn table_state(class: DefectClass, width_mm: Option<f64>, depth_mm: Option<f64>) -> u32 {
    let case = Case {
        class: defect_class(class as i32),
        material: "reinforced_concrete".into(),
        element: Some(12),
        width_mm,
        depth_mm,
        ..Default::default()
    };
    // Classes the table does not grade (efflorescence) count as fair.
    rate(&case, &[])
        .ok()
        .and_then(|r| r.condition_state.trim_start_matches("CS").parse().ok())
        .unwrap_or(2)
}

fn crack(track: u64, date: &str, length_mm: f64, width_mm: f64) -> Defect {
    Defect {
        track_id: track,
        class: DefectClass::Crack as i32,
        component_id: "deck".into(),
        measurement: Some(Measurement {
            length_mm,
            max_width_mm: width_mm,
            mean_width_mm: width_mm * 0.6,
            condition_state: table_state(DefectClass::Crack, Some(width_mm), None),
            epoch_date: date.into(),
            ..Default::default()
        }),
        ..Default::default()
    }
}

fn area_defect(track: u64, class: DefectClass, date: &str, area_m2: f64, depth_mm: f64) -> Defect {
    Defect {
        track_id: track,
        class: class as i32,
        component_id: "deck".into(),
        measurement: Some(Measurement {
            area_m2,
            depth_mm,
            condition_state: table_state(class, None, Some(depth_mm)),
            epoch_date: date.into(),
            ..Default::default()
        }),
        ..Default::default()
    }
}

const STEPS: [Step; 3] = [
    Step {
        date: "2027-01-15",
        message: "as-built twin, first inspection",
        damage: |_, _| {},
        defects: |d| {
            vec![
                crack(1, d, 120.0, 0.45),
                area_defect(2, DefectClass::Efflorescence, d, 0.04, 0.0),
            ]
        },
    },
    Step {
        date: "2027-04-15",
        message: "spring inspection: spall near the west joint",
        damage: |grid, mesh| {
            carve_spall(grid, [20, 20, 42], 3);
            dent_mesh(mesh, [1.0, 1.0], 0.2, 0.02);
        },
        defects: |d| {
            vec![
                crack(1, d, 180.0, 0.62),
                area_defect(2, DefectClass::Efflorescence, d, 0.05, 0.0),
                area_defect(3, DefectClass::Spalling, d, 0.03, 12.0),
            ]
        },
    },
    Step {
        date: "2027-07-15",
        message: "summer inspection: efflorescence cleaned, spall deepened, second spall",
        damage: |grid, mesh| {
            carve_spall(grid, [20, 20, 42], 4);
            carve_spall(grid, [44, 40, 42], 3);
            dent_mesh(mesh, [2.2, 2.0], 0.2, 0.03);
        },
        defects: |d| {
            vec![
                crack(1, d, 260.0, 0.85),
                area_defect(3, DefectClass::Spalling, d, 0.09, 27.0),
            ]
        },
    },
];

fn components() -> Vec<Component> {
    vec![
        Component {
            id: "deck".into(),
            element_code: "12".into(),
            kind: ComponentKind::Planar as i32,
            material: "reinforced concrete".into(),
            replacement_cost: "1850000".into(),
            currency: "EUR".into(),
            name: "Deck".into(),
            // The demo's deck slab, 3.2 m × 2.15 m.
            quantity_m2: 6.88,
        },
        Component {
            id: "girder-1".into(),
            element_code: "107".into(),
            kind: ComponentKind::Linear as i32,
            material: "steel".into(),
            replacement_cost: "640000".into(),
            currency: "EUR".into(),
            name: "Girder 1".into(),
            quantity_m2: 9.6,
        },
    ]
}

/// Builds the demo history in `store` (which must not hold the demo asset yet).
pub fn build(store: &Store) -> anyhow::Result<DemoSummary> {
    let mut asset = store.create_asset(ASSET, AssetKind::Bridge, "Demo river bridge", ACTOR)?;
    asset.components = components();
    store.update_asset(&asset, ACTOR)?;

    let mut grid = deck_field(64, 1);
    let mut mesh = Mesh::plane(32, 3.2, 2.15);
    let mut parent: Option<ObjectId> = None;
    let mut versions = Vec::new();
    for step in &STEPS {
        let epoch = Epoch {
            date: step.date.into(),
            source: "demo".into(),
            ..Default::default()
        };
        let epoch_id = store.add_epoch(ASSET, &epoch, ACTOR)?;
        (step.damage)(&mut grid, &mut mesh);
        let (field, _) = write_grid(
            store.objects(),
            &grid,
            16,
            FieldConfig {
                channel_layout: "density,r,g,b".into(),
                ..Default::default()
            },
        )?;
        let (mesh_tree, tree) = write_mesh(store.objects(), &mesh, 0.8)?;
        let committed = store.commit(NewVersion {
            asset: ASSET,
            version: TwinVersion {
                parents: parent.iter().map(ObjectId::to_ref).collect(),
                epoch: Some(epoch_id.to_ref()),
                field: Some(field.to_ref()),
                mesh: Some(mesh_tree.to_ref()),
                job: Some(JobSpec {
                    kind: "demo".into(),
                    inputs: vec![epoch_id.to_ref()],
                    parameters: vec![Parameter {
                        name: "brick_size".into(),
                        value: "16".into(),
                    }],
                    code_version: twinvault_compute::CODE_VERSION.into(),
                    seed: 1,
                }),
                metrics: vec![Metric {
                    name: "mesh_tiles".into(),
                    value: tree.tiles.len() as f64,
                    unit: "".into(),
                }],
                author: ACTOR.into(),
                valid_time: date_to_unix(parse_date(step.date)?),
                message: step.message.into(),
                ..Default::default()
            },
            branch: Some("main"),
            defects: Some(DefectSet {
                epoch_date: step.date.into(),
                defects: (step.defects)(step.date),
            }),
            actor: ACTOR,
        })?;
        parent = Some(committed.id);
        versions.push(DemoVersion {
            id: committed.id.to_hex(),
            epoch: step.date.into(),
            message: step.message.into(),
        });
    }
    store.set_ref(
        ASSET,
        RefKind::Tag,
        "as-built",
        &versions[0].id,
        "authority",
    )?;
    store.set_ref(ASSET, RefKind::Name, "accepted", "main", "authority")?;

    let log = store
        .log(ASSET, "main", 10)?
        .iter()
        .map(|(id, _)| id.to_hex())
        .collect();
    let diff_first_last = store.diff(ASSET, "as-built", "main")?;
    let as_of = store
        .as_of(ASSET, parse_instant("2027-05-01")?)?
        .map(|(id, _)| id.to_hex())
        .unwrap_or_default();
    let (_, crack) = store.track_history(ASSET, 1)?;
    let fsck: FsckReport = store.fsck()?;
    Ok(DemoSummary {
        versions,
        log,
        diff_first_last,
        as_of_2027_05_01: as_of,
        crack_track: crack
            .iter()
            .map(|m| (m.epoch_date.clone(), m.length_mm, m.max_width_mm))
            .collect(),
        fsck_clean: fsck.is_clean(),
        fsck_objects: fsck.objects_checked,
        audit_entries: fsck.audit_entries,
    })
}

/// Removes a previous demo run at `dir`: only a folder whose `store/` is a
/// twinvault store holding just the demo's assets, so nothing of anyone else's goes.
pub fn clear_previous(dir: &Path) -> anyhow::Result<()> {
    if !dir.exists() {
        return Ok(());
    }
    let is_demo = Store::open(dir.join("store"))
        .ok()
        .and_then(|s| s.assets().ok())
        .is_some_and(|assets| {
            let ours = [ASSET, crate::demo_pipeline::PIPELINE_ASSET];
            !assets.is_empty() && assets.iter().all(|a| ours.contains(&a.slug.as_str()))
        });
    let empty = std::fs::read_dir(dir)?.next().is_none();
    if is_demo || empty {
        std::fs::remove_dir_all(dir)?;
        Ok(())
    } else {
        anyhow::bail!(
            "{}: exists and is not a previous demo store; choose another --out",
            dir.display()
        )
    }
}
