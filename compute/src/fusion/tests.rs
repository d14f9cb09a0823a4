//! Tests of screened Poisson on a sphere (accuracy, closedness, orientation), of the
//! tile rule against the store's, and of refused input.

use std::collections::HashMap;
use std::time::Instant;

use twinvault_schema::Mesh;
use twinvault_store::tiles::cut_tiles;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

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
    let normal_error_deg = mesh
        .positions
        .iter()
        .zip(&mesh.normals)
        .map(|(p, n)| {
            let r = p.iter().map(|c| c * c).sum::<f32>().sqrt();
            let cos = (0..3).map(|k| p[k] * n[k]).sum::<f32>() / r;
            f64::from(cos.clamp(-1.0, 1.0)).acos().to_degrees()
        })
        .fold(0.0, f64::max);
    let max = radial.iter().copied().fold(0.0, f64::max);
    let inward = mesh
        .positions
        .iter()
        .zip(&mesh.normals)
        .filter(|(p, n)| (0..3).map(|k| p[k] * n[k]).sum::<f32>() <= 0.0)
        .count();
    eprintln!(
        "sphere r=1, 5 cm voxels: {} vertices, mean |r−1| {mean:.4} m, max {max:.4} m, \
         {} open edges, {inward} inward normals, normals off radial by ≤ {normal_error_deg:.2}°, {} CG iterations (residual {:.1e}), {:.2} s",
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
    assert!(
        normal_error_deg < 10.0,
        "normals off by {normal_error_deg}°"
    );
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

#[test]
fn tile_rule_matches_the_store_where_rounding_decides() {
    // Loose triangles whose centroid lies within a few f32 ulps of the face x = 2.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut mesh = Mesh::default();
    for i in 0..4000u32 {
        for _ in 0..3 {
            let x = 2.0f32 + rng.gen_range(-6i32..=6) as f32 * f32::EPSILON;
            mesh.positions
                .push([x, rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)]);
        }
        mesh.triangles.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    let mut ours: HashMap<[i32; 3], usize> = HashMap::new();
    let mut naive_disagrees = 0;
    for t in &mesh.triangles {
        let corners = t.map(|v| mesh.positions[v as usize]);
        let key = tile_of(corners, 2.0);
        *ours.entry(key).or_default() += 1;
        // The same rule summed in f64 instead: the test must be able to tell.
        let x = corners.iter().map(|c| f64::from(c[0])).sum::<f64>() / 3.0;
        naive_disagrees += usize::from((x / 2.0).floor() as i32 != key[0]);
    }
    assert!(
        naive_disagrees > 0,
        "no triangle where the summing order matters"
    );
    let tiles = cut_tiles(&mesh, 2.0);
    assert_eq!(tiles.len(), ours.len());
    for (key, tile) in &tiles {
        assert_eq!(
            ours.get(key),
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
