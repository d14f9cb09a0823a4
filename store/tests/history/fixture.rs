//! The shared history: four versions on `main` with fields, meshes and defects
//! whose differences the tests know.

use twinvault_schema::record::{
    AssetKind, Defect, DefectClass, DefectSet, FieldConfig, Measurement, Metric, TwinVersion,
};
use twinvault_schema::{Grid, Mesh, ObjectId};
use twinvault_store::{NewVersion, Store, bricks, tiles};

pub const SLUG: &str = "river-bridge";
pub const T1: i64 = 1_800_000_000;
pub const STEP: i64 = 10_000;

/// A store holding four versions on `main`, oldest first.
pub struct Fixture {
    _dir: tempfile::TempDir,
    pub store: Store,
    pub v: Vec<ObjectId>,
    /// The record and defect set of the newest version, to commit it again.
    pub last: TwinVersion,
    pub last_defects: DefectSet,
}

fn base_grid() -> Grid {
    let mut g = Grid::zeros([32, 32, 32], 2, [0.0, 0.0, 0.0], 0.1);
    for (i, v) in g.data.iter_mut().enumerate() {
        *v = (i % 97) as f32 * 0.25;
    }
    g
}

fn defect(track: u64, length_mm: f64, condition: u32, image: &str) -> Defect {
    Defect {
        track_id: track,
        class: DefectClass::Crack as i32,
        component_id: "deck".into(),
        measurement: Some(Measurement {
            length_mm,
            max_width_mm: 0.3,
            condition_state: condition,
            ..Default::default()
        }),
        mask: None,
        source_image: image.into(),
    }
}

fn set(date: &str, defects: Vec<Defect>) -> DefectSet {
    let defects = defects
        .into_iter()
        .map(|mut d| {
            // Diff ignores where and when a defect was photographed.
            if let Some(m) = d.measurement.as_mut() {
                m.epoch_date = date.into();
            }
            d
        })
        .collect();
    DefectSet {
        epoch_date: date.into(),
        defects,
    }
}

fn version(parent: Option<ObjectId>, n: i64, field: ObjectId, mesh: ObjectId) -> TwinVersion {
    TwinVersion {
        parents: parent.iter().map(ObjectId::to_ref).collect(),
        field: Some(field.to_ref()),
        mesh: Some(mesh.to_ref()),
        valid_time: T1 + n * STEP,
        author: "pipeline".into(),
        message: format!("version {}", n + 1),
        metrics: vec![Metric {
            name: "psnr".into(),
            value: 30.0 + n as f64,
            unit: "dB".into(),
        }],
        ..Default::default()
    }
}

fn commit(store: &Store, version: TwinVersion, defects: DefectSet) -> ObjectId {
    let c = store
        .commit(NewVersion {
            asset: SLUG,
            version,
            branch: Some("main"),
            defects: Some(defects),
            actor: "pipeline",
        })
        .unwrap();
    assert!(c.created);
    c.id
}

pub fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path()).unwrap();
    store
        .create_asset(SLUG, AssetKind::Bridge, "River bridge", "authority")
        .unwrap();
    let objects = store.objects();
    let cfg = FieldConfig::default;
    let mask = objects.put(b"a mask png").unwrap();

    let mut grid = base_grid();
    let (f1, _) = bricks::write_grid(objects, &grid, 8, cfg()).unwrap();
    let mut mesh = Mesh::plane(8, 8.0, 0.0);
    let (m1, _) = tiles::write_mesh(objects, &mesh, 2.0).unwrap();
    let d1 = set(
        "2027-04-01",
        vec![defect(1, 120.0, 2, "a.jpg"), defect(2, 40.0, 1, "a.jpg")],
    );
    let v1 = commit(&store, version(None, 0, f1, m1), d1);

    // Bricks 0 and 1; mesh tile (0, 0, 0); track 1 grows, track 3 appears, track 2
    // is photographed again (other image, mask and date) but measures the same.
    grid.voxel_mut(0, 0, 0)[0] += 1.0;
    grid.voxel_mut(9, 0, 0)[1] -= 1.0;
    let (f2, _) = bricks::write_grid(objects, &grid, 8, cfg()).unwrap();
    mesh.positions[10][2] = 0.1;
    let (m2, _) = tiles::write_mesh(objects, &mesh, 2.0).unwrap();
    let mut again = defect(2, 40.0, 1, "b.jpg");
    again.mask = Some(mask.to_ref());
    let d2 = set(
        "2028-04-01",
        vec![
            defect(1, 150.0, 2, "b.jpg"),
            again,
            defect(3, 5.0, 1, "b.jpg"),
        ],
    );
    let v2 = commit(&store, version(Some(v1), 1, f2, m2), d2);

    // Bricks 57 (8, 16, 24) and 63 (31, 31, 31); same mesh; track 1 is repaired.
    grid.voxel_mut(8, 16, 24)[0] = -3.0;
    grid.voxel_mut(31, 31, 31)[1] = 7.0;
    let (f3, _) = bricks::write_grid(objects, &grid, 8, cfg()).unwrap();
    let d3 = set(
        "2029-04-01",
        vec![defect(2, 40.0, 1, "c.jpg"), defect(3, 5.0, 1, "c.jpg")],
    );
    let v3 = commit(&store, version(Some(v2), 2, f3, m2), d3);

    // Same field and mesh; track 2 worsens.
    let d4 = set(
        "2030-04-01",
        vec![defect(2, 40.0, 3, "d.jpg"), defect(3, 5.0, 1, "d.jpg")],
    );
    let last = version(Some(v3), 3, f3, m2);
    let v4 = commit(&store, last.clone(), d4.clone());
    Fixture {
        _dir: dir,
        store,
        v: vec![v1, v2, v3, v4],
        last,
        last_defects: d4,
    }
}
