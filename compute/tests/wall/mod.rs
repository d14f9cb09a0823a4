//! The analytic wall of the update tests, shared with the api crate's export
//! test: the twin on `main` is a flat textured wall; a new epoch shows its
//! middle pushed back, seen from three cameras with priors a little off.

// Each test crate that includes this file uses only part of it.
#![allow(dead_code)]

use std::sync::atomic::AtomicBool;

use twinvault_compute::field::{
    Background, CHANNELS, DENSITY, PinholeCamera, TrainConfig, TrainedField, VoxelField,
    settings_for,
};
use twinvault_compute::inputs::encode_png;
use twinvault_compute::jobs::reconstruct::MESH_TILE_M;
use twinvault_compute::jobs::{UpdateJob, UpdateOptions, write_field};
use twinvault_compute::reconstruct::{render_view, surface};
use twinvault_schema::camera::pose_record;
use twinvault_schema::record::{
    AssetKind, Epoch, Image, Intrinsics, JobSpec, ObjectRef, TwinVersion,
};
use twinvault_store::tiles::write_mesh;
use twinvault_store::{NewVersion, Store};

pub const DATE: &str = "2028-01-15";
/// The wall's field is stored in bricks of 16³ voxels (1.6 m), bigger than a
/// reconstruction writes now: an update must keep its parent's bricks.
pub const WALL_BRICK: usize = 16;
/// The epoch the photographed twin was made from.
const EARLIER_DATE: &str = "2027-07-15";
const SIZE: (usize, usize) = (160, 120);

/// A 4 × 4 m wall facing −z at z = 1.5 m with a multi-scale texture; inside
/// the dent's square its face sits `dent` metres further back, darker.
fn wall(dent: f32) -> TrainedField {
    textured_wall(dent, 0.0)
}

/// Another structure: the same flat wall under a pattern that no pose of the
/// twin's own pattern reproduces (its texture sampled `37.3` m away).
pub fn another_wall() -> TrainedField {
    textured_wall(0.0, 37.3)
}

fn textured_wall(dent: f32, texture_offset: f32) -> TrainedField {
    let mut field = VoxelField::empty([40, 40, 24], [0.0; 3], 0.1, 1e-4);
    let logit = |c: f32| (c / (1.0 - c)).ln();
    for z in 0..24 {
        for y in 0..40 {
            for x in 0..40 {
                let p = field.centre(x, y, z);
                // Inside one stored brick (WALL_BRICK voxels: 1.6–3.2 m), margin included.
                let in_dent = (2.0..2.8).contains(&p[0]) && (2.0..2.8).contains(&p[1]);
                let face = if in_dent { 1.5 + dent } else { 1.5 };
                let solid = p[2] >= face && p[2] <= face + 0.4;
                let (tx, ty) = (p[0] + texture_offset, p[1] + texture_offset);
                let t = 0.25 * value_noise(tx, ty, 0.3) + 0.12 * value_noise(tx, ty, 0.12);
                let grey = if in_dent && dent > 0.0 {
                    0.3 + 0.5 * t
                } else {
                    0.5 + t
                };
                let o = field.voxel_index(x, y, z) * CHANNELS;
                // σ ≈ 50 per metre inside: opaque within a voxel.
                field.grid.data[o + DENSITY] = if solid { 57.0 } else { -8.0 };
                for c in 1..CHANNELS {
                    field.grid.data[o + c] = logit(grey.clamp(0.05, 0.95));
                }
            }
        }
    }
    let settings = settings_for(&field, &TrainConfig::default());
    TrainedField {
        field,
        background: Background::new(8, 4),
        settings,
        final_mse: 0.0,
        plane_points: 0,
        line_points: 0,
        occupied_fraction: 1.0,
    }
}

/// Smooth noise in [−1, 1] on a lattice of `cell` metres: a texture without
/// periods, so no shifted pose matches as well as the true one.
fn value_noise(x: f32, y: f32, cell: f32) -> f32 {
    let hash = |i: i64, j: i64| {
        let h = (i.wrapping_mul(73_856_093) ^ j.wrapping_mul(19_349_663)) as u64;
        let h = h.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
        (h % 2001) as f32 / 1000.0 - 1.0
    };
    let (u, v) = (x / cell, y / cell);
    let (i, j) = (u.floor() as i64, v.floor() as i64);
    let (fu, fv) = (u - u.floor(), v - v.floor());
    let top = hash(i, j) * (1.0 - fu) + hash(i + 1, j) * fu;
    let bottom = hash(i, j + 1) * (1.0 - fu) + hash(i + 1, j + 1) * fu;
    top * (1.0 - fv) + bottom * fv
}

fn camera(x: f64, y: f64) -> PinholeCamera {
    PinholeCamera {
        fx: 150.0,
        fy: 150.0,
        cx: SIZE.0 as f64 / 2.0,
        cy: SIZE.1 as f64 / 2.0,
        width: SIZE.0,
        height: SIZE.1,
        c2w: [
            [1.0, 0.0, 0.0, x],
            [0.0, 1.0, 0.0, y],
            [0.0, 0.0, 1.0, -1.5],
            [0.0, 0.0, 0.0, 1.0],
        ],
    }
}

/// Where the new epoch's images were taken, in frame order.
pub fn true_cameras() -> Vec<PinholeCamera> {
    [2.1, 2.4, 2.7].map(|x| camera(x, 2.4)).to_vec()
}

/// A store whose `main` holds the flat wall, and an epoch of the dented wall
/// seen from three cameras whose priors are `offset` metres off sideways.
pub fn store_with_new_epoch(offset: f64, dent: f32) -> (tempfile::TempDir, Store) {
    store_with_epoch_of(offset, &wall(dent))
}

/// The flat wall on `main`, and an epoch of `shown` from the true cameras,
/// each image with its reference pose and a prior `offset` metres off.
pub fn store_with_epoch_of(offset: f64, shown: &TrainedField) -> (tempfile::TempDir, Store) {
    store_with(&wall(0.0), false, offset, [shown; 3])
}

/// The dented wall's epoch, but its last frame shows another structure.
pub fn store_with_a_stray_frame(offset: f64) -> (tempfile::TempDir, Store) {
    let (dented, stray) = (wall(0.2), another_wall());
    store_with(&wall(0.0), false, offset, [&dented, &dented, &stray])
}

/// On `main` the flat wall's geometry with no colour at all, as a field that is
/// still fog renders nothing to match, made from an earlier epoch that
/// photographed the textured wall from stations a few centimetres off the
/// new epoch's; and the new epoch of the dented wall, priors `offset` off.
pub fn store_with_photographed_twin(offset: f64) -> (tempfile::TempDir, Store) {
    let mut grey = wall(0.0);
    for voxel in grey.field.grid.data.chunks_exact_mut(CHANNELS) {
        voxel[1..].fill(0.0);
    }
    store_with(&grey, true, offset, [&wall(0.2); 3])
}

/// Writes one camera's view of `shown` as an Image record with its reference
/// pose and a prior `offset` metres off sideways.
fn photograph(
    store: &Store,
    shown: &TrainedField,
    k: usize,
    at: PinholeCamera,
    offset: f64,
) -> ObjectRef {
    let png = encode_png(&render_view(shown, &at).image).unwrap();
    let blob = store.objects().put(&png).unwrap();
    let mut prior = at;
    prior.c2w[0][3] += offset;
    let record = Image {
        blob: Some(blob.to_ref()),
        file_name: format!("frame_{k:03}.png"),
        intrinsics: Some(Intrinsics {
            width: SIZE.0 as u32,
            height: SIZE.1 as u32,
            fx: 150.0,
            fy: 150.0,
            cx: SIZE.0 as f64 / 2.0,
            cy: SIZE.1 as f64 / 2.0,
            ..Default::default()
        }),
        pose_prior: Some(pose_record(&prior.c2w)),
        // As ingest stores a survey pose given beside the priors: the job
        // must start from the prior, not from this.
        reference_pose: Some(pose_record(&at.c2w)),
        ..Default::default()
    };
    store.objects().put_record(&record).unwrap().to_ref()
}

fn store_with(
    parent: &TrainedField,
    photographed: bool,
    offset: f64,
    shown: [&TrainedField; 3],
) -> (tempfile::TempDir, Store) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path()).unwrap();
    let asset = store
        .create_asset("br", AssetKind::Bridge, "Wall", "test")
        .unwrap();
    let made_from = photographed.then(|| {
        let images = true_cameras()
            .into_iter()
            .enumerate()
            .map(|(k, c)| {
                let mut station = c;
                (station.c2w[0][3], station.c2w[1][3]) = (c.c2w[0][3] + 0.06, c.c2w[1][3] - 0.04);
                photograph(&store, &wall(0.0), k, station, 0.0)
            })
            .collect();
        let epoch = Epoch {
            date: EARLIER_DATE.into(),
            images,
            ..Default::default()
        };
        store.add_epoch("br", &epoch, "test").unwrap().to_ref()
    });
    let field = write_field(store.objects(), parent, WALL_BRICK).unwrap();
    let mesh = write_mesh(store.objects(), &surface(&parent.field, 0.5), MESH_TILE_M).unwrap();
    let version = TwinVersion {
        asset_id: asset.id.clone(),
        epoch: made_from,
        field: Some(field.to_ref()),
        mesh: Some(mesh.0.to_ref()),
        job: Some(JobSpec {
            kind: "reconstruct".into(),
            ..Default::default()
        }),
        author: "test".into(),
        message: "the flat wall".into(),
        ..Default::default()
    };
    store
        .commit(NewVersion {
            asset: "br",
            version,
            branch: Some("main"),
            defects: None,
            actor: "test",
        })
        .unwrap();
    let images = true_cameras()
        .into_iter()
        .enumerate()
        .map(|(k, c)| photograph(&store, shown[k], k, c, offset))
        .collect();
    let epoch = Epoch {
        date: DATE.into(),
        images,
        ..Default::default()
    };
    store.add_epoch("br", &epoch, "test").unwrap();
    (dir, store)
}

/// The update of the new epoch, with a budget small enough for a test.
pub fn update_job(cancel: Option<&AtomicBool>) -> UpdateJob<'_> {
    let mut options = UpdateOptions::default();
    options.update.refine.stage.iterations = 60;
    options.update.refine.stage.rays_per_batch = 1024;
    options.update.band_m = 0.3;
    options.update.refine.stage.lr_density = 0.1;
    // The dent spans 40 px: the threshold's window must be wider than it.
    options.evidence.change.window_radius = 60;
    UpdateJob {
        asset: "br",
        epoch: DATE,
        views: None,
        options,
        actor: "test",
        cancel,
    }
}
