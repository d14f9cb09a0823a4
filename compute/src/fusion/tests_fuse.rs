//! Tests of fusing a dented plane into a flat one: the dent, shared tiles outside
//! the region, seam figures, determinism; and the fixtures the seam tests share.

use std::time::Instant;

use twinvault_schema::Mesh;
use twinvault_store::tiles::cut_tiles;

use super::triangles::closest_on_triangle;
use super::*;

pub(super) const DENT_CENTRE: [f64; 2] = [3.0, 3.0];
pub(super) const DENT_RADIUS: f64 = 0.3;
pub(super) const DENT_DEPTH: f64 = 0.1;

/// A plane of 5 cm quads over 8 × 8 m with a smooth dent, `DENT_DEPTH` deep and
/// `2 · DENT_RADIUS` wide, in tile (1, 1).
pub(super) fn dented_plane() -> Mesh {
    let mut mesh = Mesh::plane(160, 8.0, 0.0);
    for p in &mut mesh.positions {
        let r = (f64::from(p[0]) - DENT_CENTRE[0]).hypot(f64::from(p[1]) - DENT_CENTRE[1]);
        if r < DENT_RADIUS {
            let depth = 0.5 * DENT_DEPTH * (1.0 + (std::f64::consts::PI * r / DENT_RADIUS).cos());
            p[2] = -depth as f32;
        }
    }
    mesh
}

pub(super) fn dent_box() -> [[f64; 3]; 2] {
    let r = DENT_RADIUS + 0.05;
    [
        [DENT_CENTRE[0] - r, DENT_CENTRE[1] - r, -DENT_DEPTH - 0.05],
        [DENT_CENTRE[0] + r, DENT_CENTRE[1] + r, 0.05],
    ]
}

/// Lowest height of `mesh` on the vertical line through `(x, y)`.
pub(super) fn height_at(mesh: &Mesh, x: f64, y: f64) -> Option<f64> {
    mesh.triangles
        .iter()
        .filter_map(|t| {
            let [a, b, c] = t.map(|v| mesh.positions[v as usize].map(f64::from));
            let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
            if det.abs() < 1e-12 {
                return None;
            }
            let s = ((x - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (y - a[1])) / det;
            let u = ((b[0] - a[0]) * (y - a[1]) - (x - a[0]) * (b[1] - a[1])) / det;
            (s >= 0.0 && u >= 0.0 && s + u <= 1.0)
                .then(|| a[2] + s * (b[2] - a[2]) + u * (c[2] - a[2]))
        })
        .reduce(f64::min)
}

/// Tiles of `after` that differ from `before`'s, outside `region`.
pub(super) fn differing_outside(before: &Mesh, after: &Mesh, region: &[[i32; 3]]) -> Vec<[i32; 3]> {
    let (a, b) = (cut_tiles(before, 2.0), cut_tiles(after, 2.0));
    let mut keys: Vec<[i32; 3]> = a.keys().chain(b.keys()).copied().collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| !region.contains(k) && a.get(k) != b.get(k))
        .collect()
}

/// Distance from `p` to the nearest triangle of `mesh`.
pub(super) fn distance_to(mesh: &Mesh, p: [f64; 3]) -> f64 {
    mesh.triangles
        .iter()
        .map(|t| {
            let q = closest_on_triangle(p, &t.map(|v| mesh.positions[v as usize].map(f64::from)));
            (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn dent_is_fused_into_its_tiles_only_with_a_tight_seam() {
    let parent = Mesh::plane(8, 8.0, 0.0);
    let updated = dented_plane();
    let cfg = FusionConfig::default();
    let started = Instant::now();
    let fused = fuse(&parent, &updated, &[dent_box()], &cfg).unwrap();
    let elapsed = started.elapsed();

    let before = cut_tiles(&parent, cfg.tile_size_m);
    let after = cut_tiles(&fused.mesh, cfg.tile_size_m);
    let region = &fused.region_tiles;
    assert_eq!(region, &vec![[1, 1, -1], [1, 1, 0]]);
    let mut keys: Vec<&[i32; 3]> = before.keys().chain(after.keys()).collect();
    keys.sort();
    keys.dedup();
    for key in keys.into_iter().filter(|k| !region.contains(k)) {
        assert_eq!(
            before.get(key),
            after.get(key),
            "tile {key:?} outside the region differs"
        );
    }
    assert!(!fused.changed_tiles.is_empty());
    assert!(fused.changed_tiles.iter().all(|k| region.contains(k)));
    assert_eq!(fused.mesh.normals.len(), fused.mesh.positions.len());

    let depth = height_at(&fused.mesh, DENT_CENTRE[0], DENT_CENTRE[1]).unwrap();
    let depth_error = (depth + DENT_DEPTH).abs();
    // Away from the dent the patch must stay on the old plane.
    let flat_error = fused
        .mesh
        .positions
        .iter()
        .filter(|p| {
            (f64::from(p[0]) - DENT_CENTRE[0]).hypot(f64::from(p[1]) - DENT_CENTRE[1])
                > DENT_RADIUS + 0.15
        })
        .map(|p| f64::from(p[2]).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "dent fusion: {} updated + {} kept samples, grid {:?}, {} CG iterations (residual {:.1e}), \
         {:.2} s; dent depth {depth:.4} m (error {depth_error:.4}), flat error {flat_error:.4} m; \
         seam: {} vertices, gap max {:.4} m mean {:.4} m, normal jump {:.2}°, snap max {:.4} m, \
         uncovered {:.4} m²; changed tiles {:?}",
        fused.points_updated,
        fused.points_kept,
        fused.solves[0].dims,
        fused.solves[0].iterations,
        fused.solves[0].relative_residual,
        elapsed.as_secs_f64(),
        fused.seam_vertices,
        fused.seam_gap_max_m,
        fused.seam_gap_mean_m,
        fused.seam_normal_jump_deg,
        fused.seam_snap_max_m,
        fused.uncovered_m2,
        fused.changed_tiles,
    );
    assert!(depth_error < 0.02, "dent depth {depth}");
    assert!(flat_error < 0.01, "patch leaves the plane by {flat_error}");
    assert!(
        fused.seam_vertices > 20,
        "{} seam vertices",
        fused.seam_vertices
    );
    assert!(
        fused.seam_gap_max_m < 0.01,
        "seam gap {}",
        fused.seam_gap_max_m
    );
    assert!(
        fused.seam_normal_jump_deg < 5.0,
        "normal jump {}",
        fused.seam_normal_jump_deg
    );
    assert!(
        fused.uncovered_m2 < 1e-3,
        "{} m² left uncovered",
        fused.uncovered_m2
    );
}

#[test]
fn fusion_is_deterministic_whatever_the_thread_count() {
    let parent = Mesh::plane(8, 8.0, 0.0);
    let updated = dented_plane();
    let cfg = FusionConfig::default();
    let once = fuse(&parent, &updated, &[dent_box()], &cfg).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let single = pool.install(|| fuse(&parent, &updated, &[dent_box()], &cfg).unwrap());
    assert_eq!(once, single);
}

#[test]
fn nothing_changed_gives_the_parent_back() {
    let parent = dented_plane();
    let fused = fuse(
        &parent,
        &Mesh::plane(2, 1.0, 5.0),
        &[],
        &FusionConfig::default(),
    )
    .unwrap();
    assert_eq!(fused.mesh, parent);
    assert!(fused.changed_tiles.is_empty() && fused.region_tiles.is_empty());
}

#[test]
fn a_parent_without_normals_keeps_its_outside_tiles_too() {
    let mut parent = Mesh::plane(8, 8.0, 0.0);
    parent.normals.clear();
    let fused = fuse(
        &parent,
        &dented_plane(),
        &[dent_box()],
        &FusionConfig::default(),
    )
    .unwrap();
    assert!(fused.mesh.normals.is_empty());
    let (before, after) = (cut_tiles(&parent, 2.0), cut_tiles(&fused.mesh, 2.0));
    for (key, tile) in &before {
        if !fused.region_tiles.contains(key) {
            assert_eq!(after.get(key), Some(tile));
        }
    }
}
