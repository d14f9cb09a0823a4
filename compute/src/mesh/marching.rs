//! Marching cubes of one grid channel into a welded, consistently oriented
//! triangle mesh with gradient normals.

use std::collections::HashMap;

use rayon::prelude::*;
use twinvault_schema::{Grid, Mesh};

use super::tables::{CORNER_OFFSETS, EDGE_CORNERS, EDGE_TABLE, TRI_TABLE};

/// Extracts the isosurface `channel == level` of `grid`.
///
/// Samples sit at voxel centres: sample `(x, y, z)` is at world
/// `origin + ((x, y, z) + 0.5) · voxel_size`, and cubes join eight neighbouring
/// samples. Values at or above `level` are inside (a density). Every grid edge the
/// surface crosses gets exactly one vertex, so the mesh is welded; triangles wind
/// counter-clockwise seen from outside and vertex normals are the normalised
/// negative density gradient (central differences, interpolated along the edge),
/// both pointing from high density to low. The grid's boundary is not closed off:
/// a surface that leaves the grid leaves holes there. Panics when `channel` is
/// not one of the grid's channels.
pub fn marching_cubes(grid: &Grid, channel: usize, level: f32) -> Mesh {
    assert!(
        channel < grid.channels,
        "channel {channel} of a {}-channel grid",
        grid.channels
    );
    let [nx, ny, nz] = grid.dims;
    if nx < 2 || ny < 2 || nz < 2 {
        return Mesh::default();
    }
    let field = Field { grid, channel };
    // Triangles as grid-edge keys, slab by slab in parallel, kept in slab order.
    let slabs: Vec<Vec<[u64; 3]>> = (0..nz - 1)
        .into_par_iter()
        .map(|z| slab_triangles(&field, z, level))
        .collect();
    let mut vertex_of_edge: HashMap<u64, u32> = HashMap::new();
    let mut edges: Vec<u64> = Vec::new();
    let triangles: Vec<[u32; 3]> = slabs
        .iter()
        .flatten()
        .map(|tri| {
            tri.map(|key| {
                *vertex_of_edge.entry(key).or_insert_with(|| {
                    edges.push(key);
                    (edges.len() - 1) as u32
                })
            })
        })
        .collect();
    let (positions, normals) = edges
        .par_iter()
        .map(|&key| field.edge_vertex(key, level))
        .unzip();
    Mesh {
        positions,
        normals,
        triangles,
    }
}

/// The triangles of the cubes whose lower corner is in plane `z`.
fn slab_triangles(field: &Field<'_>, z: usize, level: f32) -> Vec<[u64; 3]> {
    let [nx, ny, _] = field.grid.dims;
    let mut out = Vec::new();
    for y in 0..ny - 1 {
        for x in 0..nx - 1 {
            let mut case = 0usize;
            for (k, d) in CORNER_OFFSETS.iter().enumerate() {
                if field.value(x + d[0], y + d[1], z + d[2]) < level {
                    case |= 1 << k;
                }
            }
            if EDGE_TABLE[case] == 0 {
                continue;
            }
            for tri in TRI_TABLE[case].chunks_exact(3).take_while(|t| t[0] >= 0) {
                out.push([0, 1, 2].map(|k| field.edge_key([x, y, z], tri[k] as usize)));
            }
        }
    }
    out
}

/// One channel of a grid, read as a scalar field.
struct Field<'a> {
    grid: &'a Grid,
    channel: usize,
}

impl Field<'_> {
    fn value(&self, x: usize, y: usize, z: usize) -> f32 {
        self.grid.data[self.grid.offset(x, y, z) + self.channel]
    }

    /// A grid edge's key: `3 · (linear index of its lower sample) + axis`.
    fn edge_key(&self, cube: [usize; 3], cube_edge: usize) -> u64 {
        let [a, b] = EDGE_CORNERS[cube_edge].map(|c| CORNER_OFFSETS[c]);
        let axis = (0..3).find(|&k| a[k] != b[k]).unwrap_or(0);
        let lower = [0, 1, 2].map(|k| cube[k] + a[k].min(b[k]));
        let [nx, ny, _] = self.grid.dims;
        (((lower[2] * ny + lower[1]) * nx + lower[0]) * 3 + axis) as u64
    }

    /// World position and unit normal of the surface crossing on edge `key`.
    fn edge_vertex(&self, key: u64, level: f32) -> ([f32; 3], [f32; 3]) {
        let [nx, ny, _] = self.grid.dims;
        let (axis, sample) = ((key % 3) as usize, (key / 3) as usize);
        let lower = [sample % nx, (sample / nx) % ny, sample / (nx * ny)];
        let mut upper = lower;
        upper[axis] += 1;
        let (va, vb) = (
            self.value(lower[0], lower[1], lower[2]),
            self.value(upper[0], upper[1], upper[2]),
        );
        let t = if vb != va {
            ((level - va) / (vb - va)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let (ga, gb) = (self.gradient(lower), self.gradient(upper));
        let mut normal = [0, 1, 2].map(|k| -(ga[k] + t * (gb[k] - ga[k])));
        let norm = normal.iter().map(|n| n * n).sum::<f32>().sqrt();
        if norm > 0.0 {
            normal.iter_mut().for_each(|n| *n /= norm);
        } else {
            // A flat gradient: fall back to the edge direction from high to low.
            normal[axis] = if va > vb { 1.0 } else { -1.0 };
        }
        let s = self.grid.voxel_size;
        let position = [0, 1, 2].map(|k| {
            let index = lower[k] as f64 + if k == axis { f64::from(t) } else { 0.0 };
            (self.grid.origin[k] + (index + 0.5) * s) as f32
        });
        (position, normal)
    }

    /// Central-difference gradient at a sample (one-sided on the grid's faces), per voxel.
    fn gradient(&self, p: [usize; 3]) -> [f32; 3] {
        [0, 1, 2].map(|k| {
            let n = self.grid.dims[k];
            let (mut lo, mut hi) = (p, p);
            lo[k] = p[k].saturating_sub(1);
            hi[k] = (p[k] + 1).min(n - 1);
            let span = (hi[k] - lo[k]) as f32;
            (self.value(hi[0], hi[1], hi[2]) - self.value(lo[0], lo[1], lo[2])) / span
        })
    }
}
