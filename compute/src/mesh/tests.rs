//! Tests of marching cubes and component filtering on analytic density fields.

use std::collections::HashMap;

use twinvault_schema::{Grid, Mesh};

use super::{keep_largest_components, marching_cubes};
use crate::metrics::surface_area;

/// A two-channel grid whose channel 1 holds, for each ball `(centre, radius)`,
/// the largest `radius − |p − centre|` at the voxel centre `p` (metres); channel
/// 0 holds noise-like junk that must be ignored.
fn balls_grid(n: usize, voxel: f64, origin: [f64; 3], balls: &[([f64; 3], f64)]) -> Grid {
    let mut grid = Grid::zeros([n, n, n], 2, origin, voxel);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = [x, y, z].map(|i| i as f64 + 0.5).map(|i| i * voxel);
                let p = [p[0] + origin[0], p[1] + origin[1], p[2] + origin[2]];
                let density = balls
                    .iter()
                    .map(|(c, r)| {
                        r - ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2))
                            .sqrt()
                    })
                    .fold(f64::NEG_INFINITY, f64::max);
                let v = grid.voxel_mut(x, y, z);
                v[0] = ((x * 7 + y * 13 + z * 5) % 3) as f32;
                v[1] = density as f32;
            }
        }
    }
    grid
}

/// Every directed edge once and its reverse once: closed and consistently wound.
fn assert_closed_and_oriented(mesh: &Mesh) {
    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &count) in &directed {
        assert_eq!(count, 1, "edge {a}->{b} used {count} times");
        assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}-{b} is a border");
    }
}

fn sub(a: [f32; 3], b: [f64; 3]) -> [f64; 3] {
    [
        f64::from(a[0]) - b[0],
        f64::from(a[1]) - b[1],
        f64::from(a[2]) - b[2],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn face_normal(mesh: &Mesh, t: [u32; 3]) -> [f64; 3] {
    let [a, b, c] = t.map(|i| mesh.positions[i as usize].map(f64::from));
    let (u, v) = (
        [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
        [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
    );
    [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ]
}

#[test]
fn sphere_is_closed_with_the_right_area_outward_normals_and_genus_zero() {
    let (voxel, origin, centre, radius) = (0.05, [10.0, -3.0, 2.0], [11.02, -1.97, 3.01], 0.83);
    let grid = balls_grid(48, voxel, origin, &[(centre, radius)]);
    let mesh = marching_cubes(&grid, 1, 0.0);
    assert!(mesh.triangles.len() > 1000);
    assert_eq!(mesh.normals.len(), mesh.positions.len());
    assert_closed_and_oriented(&mesh);
    // Euler characteristic V − E + F = 2 only if every shared edge has one vertex pair.
    let (v, f) = (mesh.positions.len() as i64, mesh.triangles.len() as i64);
    assert_eq!(v - 3 * f / 2 + f, 2);

    let expected = 4.0 * std::f64::consts::PI * radius * radius;
    let area = surface_area(&mesh);
    assert!(
        (area - expected).abs() < 0.03 * expected,
        "area {area} vs {expected}"
    );
    for p in &mesh.positions {
        let d = dot(sub(*p, centre), sub(*p, centre)).sqrt();
        assert!(
            (d - radius).abs() < 0.1 * voxel,
            "vertex {d} m from the centre"
        );
    }
    let outward = |n: [f64; 3], p: [f32; 3]| dot(n, sub(p, centre)) > 0.0;
    let good_vertices = mesh
        .normals
        .iter()
        .zip(&mesh.positions)
        .filter(|(n, p)| outward(n.map(f64::from), **p))
        .count();
    assert!(good_vertices as f64 >= 0.99 * mesh.positions.len() as f64);
    for t in &mesh.triangles {
        let n = face_normal(&mesh, *t);
        assert!(
            outward(n, mesh.positions[t[0] as usize]),
            "triangle {t:?} faces inward"
        );
        let vertex_normal = mesh.normals[t[0] as usize].map(f64::from);
        assert!(
            dot(n, vertex_normal) > 0.0,
            "winding disagrees with the vertex normals"
        );
    }
}

#[test]
fn empty_and_degenerate_grids_give_empty_meshes() {
    let zeros = Grid::zeros([8, 8, 8], 1, [0.0; 3], 1.0);
    assert_eq!(marching_cubes(&zeros, 0, 0.5), Mesh::default());
    let flat = Grid {
        data: vec![1.0; 64],
        ..Grid::zeros([8, 8, 1], 1, [0.0; 3], 1.0)
    };
    assert_eq!(marching_cubes(&flat, 0, 0.5), Mesh::default());
    let full = Grid {
        data: vec![1.0; 512],
        ..zeros
    };
    assert_eq!(marching_cubes(&full, 0, 0.5), Mesh::default());
}

#[test]
fn marching_cubes_is_deterministic() {
    let grid = balls_grid(
        24,
        0.1,
        [0.0; 3],
        &[([1.2, 1.1, 1.3], 0.7), ([0.6, 0.6, 0.6], 0.3)],
    );
    let a = marching_cubes(&grid, 1, 0.0);
    assert_eq!(a, marching_cubes(&grid, 1, 0.0));
    assert!(!a.triangles.is_empty());
}

#[test]
#[should_panic(expected = "channel 2 of a 2-channel grid")]
fn a_missing_channel_is_refused() {
    let _ = marching_cubes(&Grid::zeros([2, 2, 2], 2, [0.0; 3], 1.0), 2, 0.0);
}

#[test]
fn small_floaters_are_dropped_and_the_main_body_kept() {
    let big = ([1.0, 1.0, 1.0], 0.6);
    let small = ([2.0, 2.0, 2.0], 0.15);
    let grid = balls_grid(32, 0.08, [0.0; 3], &[big, small]);
    let both = marching_cubes(&grid, 1, 0.0);
    let alone = marching_cubes(&balls_grid(32, 0.08, [0.0; 3], &[big]), 1, 0.0);
    let kept = keep_largest_components(&both, 200);
    assert!(both.triangles.len() > alone.triangles.len());
    assert_eq!(kept.canonical_triangles(), alone.canonical_triangles());
    assert_eq!(kept.normals.len(), kept.positions.len());
    assert_closed_and_oriented(&kept);
    // A threshold above every component still keeps the largest.
    assert_eq!(
        keep_largest_components(&both, usize::MAX).triangles.len(),
        alone.triangles.len()
    );
    assert_eq!(keep_largest_components(&both, 1), both);
}
