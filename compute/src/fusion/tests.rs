//! Tests of screened Poisson on a sphere and of fusing a dented plane into a flat
//! one: accuracy, closedness, shared tiles, seam figures, determinism.

use std::collections::HashMap;
use std::time::Instant;

use twinvault_schema::Mesh;
use twinvault_store::tiles::cut_tiles;

use super::region::tile_of;
use super::*;

/// `n` area-weighted samples of the unit sphere on a Fibonacci spiral.
fn sphere_points(n: usize) -> Vec<OrientedPoint> {
    (0..n)
        .map(|i| {
            let z = 1.0 - (2 * i + 1) as f64 / n as f64;
            let phi = i as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
            let r = (1.0 - z * z).sqrt();
            let normal = [r * phi.cos(), r * phi.sin(), z].map(|c| c as f32);
            OrientedPoint {
                position: normal,
                normal,
                area: (4.0 * std::f64::consts::PI / n as f64) as f32,
            }
        })
        .collect()
}

/// Undirected edges used other than twice.
fn open_edges(mesh: &Mesh) -> usize {
    let mut uses: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *uses.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    uses.values().filter(|&&n| n != 2).count()
}

#[test]
fn sphere_is_recovered_closed_and_outward() {
    let points = sphere_points(20_000);
    let cfg = PoissonConfig::default();
    let started = Instant::now();
    let surface = screened_poisson(&points, [[-1.0; 3], [1.0; 3]], &cfg).unwrap();
    let elapsed = started.elapsed();
    let mesh = &surface.mesh;
    assert!(
        mesh.triangles.len() > 5000,
        "{} triangles",
        mesh.triangles.len()
    );
    let radial: Vec<f64> = mesh
        .positions
        .iter()
        .map(|p| (p.iter().map(|c| f64::from(*c).powi(2)).sum::<f64>().sqrt() - 1.0).abs())
        .collect();
    let mean = radial.iter().sum::<f64>() / radial.len() as f64;
    let max = radial.iter().copied().fold(0.0, f64::max);
    let inward = mesh
        .positions
        .iter()
        .zip(&mesh.normals)
        .filter(|(p, n)| (0..3).map(|k| p[k] * n[k]).sum::<f32>() <= 0.0)
        .count();
    eprintln!(
        "sphere r=1, 5 cm voxels: {} vertices, mean |r−1| {mean:.4} m, max {max:.4} m, \
         {} open edges, {inward} inward normals, {} CG iterations (residual {:.1e}), {:.2} s",
        mesh.positions.len(),
        open_edges(mesh),
        surface.stats.iterations,
        surface.stats.relative_residual,
        elapsed.as_secs_f64()
    );
    assert!(mean < 0.02, "mean radial error {mean}");
    assert!(max < 0.05, "max radial error {max}");
    assert_eq!(open_edges(mesh), 0);
    assert_eq!(inward, 0);
}

#[test]
fn flipped_normals_turn_the_sphere_inside_out() {
    let points: Vec<OrientedPoint> = sphere_points(5000)
        .into_iter()
        .map(|p| OrientedPoint {
            normal: p.normal.map(|n| -n),
            ..p
        })
        .collect();
    let cfg = PoissonConfig {
        voxel_size: 0.1,
        ..PoissonConfig::default()
    };
    let mesh = screened_poisson(&points, [[-1.0; 3], [1.0; 3]], &cfg)
        .unwrap()
        .mesh;
    let near: Vec<_> = mesh
        .positions
        .iter()
        .zip(&mesh.normals)
        .filter(|(p, _)| (p.iter().map(|c| c * c).sum::<f32>().sqrt() - 1.0).abs() < 0.1)
        .collect();
    assert!(!near.is_empty());
    assert!(
        near.iter()
            .all(|(p, n)| (0..3).map(|k| p[k] * n[k]).sum::<f32>() < 0.0)
    );
}

const DENT_CENTRE: [f64; 2] = [3.0, 3.0];
const DENT_RADIUS: f64 = 0.3;
const DENT_DEPTH: f64 = 0.1;

/// A plane of 5 cm quads over 8 × 8 m with a smooth dent, `DENT_DEPTH` deep and
/// `2 · DENT_RADIUS` wide, in tile (1, 1).
fn dented_plane() -> Mesh {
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

fn dent_box() -> [[f64; 3]; 2] {
    let r = DENT_RADIUS + 0.05;
    [
        [DENT_CENTRE[0] - r, DENT_CENTRE[1] - r, -DENT_DEPTH - 0.05],
        [DENT_CENTRE[0] + r, DENT_CENTRE[1] + r, 0.05],
    ]
}

/// Lowest height of `mesh` on the vertical line through `(x, y)`.
fn height_at(mesh: &Mesh, x: f64, y: f64) -> Option<f64> {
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
         seam: {} vertices, gap max {:.4} m mean {:.4} m, normal jump {:.2}°; changed tiles {:?}",
        fused.points_updated,
        fused.points_kept,
        fused.solve.dims,
        fused.solve.iterations,
        fused.solve.relative_residual,
        elapsed.as_secs_f64(),
        fused.seam_vertices,
        fused.seam_gap_max_m,
        fused.seam_gap_mean_m,
        fused.seam_normal_jump_deg,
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

#[test]
fn tile_rule_matches_the_store() {
    // Loose triangles near tile faces, where rounding decides.
    let mut mesh = Mesh::default();
    for i in 0..500u32 {
        let t = i as f32 * 0.013;
        let base = [
            2.0 - 0.003 * (i % 7) as f32,
            t.sin() * 4.0,
            -0.0001 * i as f32,
        ];
        for d in [[0.0, 0.0, 0.0], [0.01, 0.0, 0.002], [0.0, 0.01, -0.001]] {
            mesh.positions
                .push([base[0] + d[0], base[1] + d[1], base[2] + d[2]]);
        }
        mesh.triangles.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    let mut counts: HashMap<[i32; 3], usize> = HashMap::new();
    for t in &mesh.triangles {
        *counts
            .entry(tile_of(t.map(|v| mesh.positions[v as usize]), 2.0))
            .or_default() += 1;
    }
    let tiles = cut_tiles(&mesh, 2.0);
    assert_eq!(tiles.len(), counts.len());
    for (key, tile) in &tiles {
        assert_eq!(
            counts.get(key),
            Some(&(tile.indices.len() / 3)),
            "tile {key:?}"
        );
    }
}

#[test]
fn bad_input_is_refused() {
    let parent = Mesh::plane(2, 2.0, 0.0);
    let cfg = FusionConfig::default();
    let nan_box = [[f64::NAN, 0.0, 0.0], [1.0, 1.0, 1.0]];
    assert!(fuse(&parent, &parent, &[nan_box], &cfg).is_err());
    let mut broken = parent.clone();
    broken.triangles.push([0, 1, 99]);
    let err = fuse(&broken, &parent, &[[[0.0; 3], [1.0; 3]]], &cfg)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("parent.triangles") && err.contains("99"),
        "{err}"
    );
    let zero = PoissonConfig {
        voxel_size: 0.0,
        ..PoissonConfig::default()
    };
    assert!(screened_poisson(&[], [[0.0; 3], [1.0; 3]], &zero).is_err());
}
