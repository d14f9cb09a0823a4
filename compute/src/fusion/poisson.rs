//! Screened Poisson surface reconstruction on a regular grid: oriented points'
//! normals are splatted into a staggered vector field, the indicator χ solves
//! `(−Δ + α·S) χ = −∇·V` (the normal equations of
//! `Σ_edges (∂χ − V)² + α Σ_points area · χ(p)²`), and the surface is χ's level
//! set at the points' mean value.

use std::collections::BTreeMap;

use twinvault_schema::{Grid, Mesh};

use super::solver::{Operator, conjugate_gradients};
use super::{OrientedPoint, PoissonConfig};
use crate::mesh::marching_cubes;
use crate::{ComputeError, Result};

/// A reconstructed surface and how the solve went.
#[derive(Clone, Debug, PartialEq)]
pub struct PoissonSurface {
    /// The level set, welded, normals pointing out of the surface the points bound.
    pub mesh: Mesh,
    pub stats: SolveStats,
}

/// How a solve went.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveStats {
    /// Nodes per axis of the solve grid.
    pub dims: [usize; 3],
    /// Points that took part (finite, inside the bounds, positive area).
    pub points_used: usize,
    /// Conjugate-gradient iterations run.
    pub iterations: usize,
    /// ‖b − Aχ‖ / ‖b‖ at the end.
    pub relative_residual: f64,
    /// The level extracted: the area-weighted mean of χ at the points.
    pub iso_level: f32,
}

/// Reconstructs the surface through `points` over `bounds` (world min/max, metres)
/// grown by `cfg.padding_voxels`. Points outside `bounds`, non-finite ones and those
/// without a positive area or a non-zero normal are ignored. χ is high inside (the
/// side the normals point away from), so [`marching_cubes`] orients the result
/// like the normals. Deterministic: the same input gives the same bits whatever
/// the thread count.
pub fn screened_poisson(
    points: &[OrientedPoint],
    bounds: [[f64; 3]; 2],
    cfg: &PoissonConfig,
) -> Result<PoissonSurface> {
    cfg.validate()?;
    let [lo, hi] = bounds;
    if !(0..3).all(|k| lo[k].is_finite() && hi[k].is_finite() && lo[k] <= hi[k]) {
        return Err(ComputeError::invalid(
            "bounds",
            format!("{bounds:?} is not a finite min/max box"),
        ));
    }
    let h = cfg.voxel_size;
    // At least three nodes per axis so every staggered lattice has two.
    let pad = cfg.padding_voxels.max(1) as f64;
    let origin: [f64; 3] = std::array::from_fn(|k| lo[k] - pad * h);
    let dims: [usize; 3] =
        std::array::from_fn(|k| ((hi[k] - lo[k]) / h).ceil() as usize + 2 * pad as usize + 1);
    let nodes = dims.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d));
    if nodes.is_none_or(|n| n > cfg.max_nodes) {
        return Err(ComputeError::invalid(
            "PoissonConfig.max_nodes",
            format!("a {dims:?} grid exceeds {} nodes", cfg.max_nodes),
        ));
    }
    let lattice = Lattice { origin, h, dims };
    let used: Vec<Sample> = points
        .iter()
        .filter_map(|p| Sample::of(p, lo, hi))
        .collect();
    if used.is_empty() {
        return Ok(PoissonSurface {
            mesh: Mesh::default(),
            stats: SolveStats {
                dims,
                ..SolveStats::default()
            },
        });
    }

    let rhs = lattice.divergence(&used);
    let screening = lattice.screening(&used, cfg.screening);
    let operator = Operator::new(dims, screening);
    let solved = conjugate_gradients(&operator, &rhs, cfg.cg_iterations, cfg.cg_tolerance);

    let (weighted, total) = used.iter().fold((0.0f64, 0.0f64), |(s, w), p| {
        let value: f64 = lattice
            .corners(p.position, [0.0; 3])
            .iter()
            .map(|&(node, t)| t * f64::from(solved.x[node]))
            .sum();
        (s + p.weight * value, w + p.weight)
    });
    let iso_level = (weighted / total) as f32;
    let grid = Grid {
        dims,
        channels: 1,
        // marching_cubes samples at voxel centres; our nodes are those centres.
        origin: origin.map(|o| o - 0.5 * h),
        voxel_size: h,
        data: solved.x,
    };
    let mut mesh = marching_cubes(&grid, 0, iso_level);
    mesh.normals = face_weighted_normals(&mesh);
    Ok(PoissonSurface {
        mesh,
        stats: SolveStats {
            dims,
            points_used: used.len(),
            iterations: solved.iterations,
            relative_residual: solved.relative_residual,
            iso_level,
        },
    })
}

/// Each vertex's normal as the area-weighted mean of its triangles' normals: χ is
/// step-like across the surface, so its central-difference gradient (the normal
/// marching cubes gives, kept where the faces cancel out) is off by up to ~12°.
fn face_weighted_normals(mesh: &Mesh) -> Vec<[f32; 3]> {
    let mut sums = vec![[0.0f64; 3]; mesh.positions.len()];
    for tri in &mesh.triangles {
        let [a, b, c] = tri.map(|v| mesh.positions[v as usize].map(f64::from));
        let (u, v) = (
            [0, 1, 2].map(|k| b[k] - a[k]),
            [0, 1, 2].map(|k| c[k] - a[k]),
        );
        // The cross product's length is twice the area: the weight comes for free.
        let cross = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        for &vertex in tri {
            (0..3).for_each(|k| sums[vertex as usize][k] += cross[k]);
        }
    }
    sums.iter()
        .zip(&mesh.normals)
        .map(|(sum, gradient)| {
            let norm = sum.iter().map(|s| s * s).sum::<f64>().sqrt();
            if norm > 0.0 {
                sum.map(|s| (s / norm) as f32)
            } else {
                *gradient
            }
        })
        .collect()
}

/// A usable point: world position, unit normal, area in voxel units is applied later.
struct Sample {
    position: [f64; 3],
    normal: [f64; 3],
    /// Surface area the point stands for, m².
    weight: f64,
}

impl Sample {
    fn of(p: &OrientedPoint, lo: [f64; 3], hi: [f64; 3]) -> Option<Self> {
        let position = p.position.map(f64::from);
        let normal = p.normal.map(f64::from);
        let norm = normal.iter().map(|n| n * n).sum::<f64>().sqrt();
        let weight = f64::from(p.area);
        let inside = (0..3).all(|k| position[k] >= lo[k] && position[k] <= hi[k]);
        (inside && norm.is_finite() && norm > 0.0 && weight.is_finite() && weight > 0.0).then(
            || Self {
                position,
                normal: normal.map(|n| n / norm),
                weight,
            },
        )
    }
}

/// The solve grid: node `(i, j, k)` at `origin + (i, j, k) · h`.
struct Lattice {
    origin: [f64; 3],
    h: f64,
    dims: [usize; 3],
}

impl Lattice {
    fn index(&self, i: [usize; 3]) -> usize {
        (i[2] * self.dims[1] + i[1]) * self.dims[0] + i[0]
    }

    /// The eight nodes around `p` with trilinear weights, on the lattice shifted by
    /// `shift` nodes (½ along an axis for a staggered field) whose last node on a
    /// shifted axis is dropped.
    fn corners(&self, p: [f64; 3], shift: [f64; 3]) -> [(usize, f64); 8] {
        let mut base = [0usize; 3];
        let mut frac = [0.0f64; 3];
        for k in 0..3 {
            let last = self.dims[k] - 1 - usize::from(shift[k] > 0.0);
            let u = (p[k] - self.origin[k]) / self.h - shift[k];
            let cell = u.floor().clamp(0.0, (last - 1) as f64);
            base[k] = cell as usize;
            frac[k] = (u - cell).clamp(0.0, 1.0);
        }
        std::array::from_fn(|c| {
            let bit = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
            let weight: f64 = (0..3)
                .map(|k| if bit[k] == 1 { frac[k] } else { 1.0 - frac[k] })
                .product();
            (
                self.index(std::array::from_fn(|k| base[k] + bit[k])),
                weight,
            )
        })
    }

    /// The 27 nodes around `p` with quadratic B-spline weights, on the lattice
    /// shifted as in [`Self::corners`], indices clamped to it. A kernel three nodes
    /// wide makes χ smooth enough across the surface for marching cubes to place
    /// vertices (linear interpolation) and facets accurately.
    fn spline(&self, p: [f64; 3], shift: [f64; 3]) -> [(usize, f64); 27] {
        let mut centre = [0i64; 3];
        let mut weights = [[0.0f64; 3]; 3];
        for k in 0..3 {
            let u = (p[k] - self.origin[k]) / self.h - shift[k];
            let nearest = u.round();
            let t = u - nearest;
            centre[k] = nearest as i64;
            weights[k] = [
                0.5 * (0.5 - t).powi(2),
                0.75 - t * t,
                0.5 * (0.5 + t).powi(2),
            ];
        }
        std::array::from_fn(|c| {
            let offset = [c % 3, (c / 3) % 3, c / 9];
            let node: [usize; 3] = std::array::from_fn(|k| {
                let last = self.dims[k] - 1 - usize::from(shift[k] > 0.0);
                (centre[k] + offset[k] as i64 - 1).clamp(0, last as i64) as usize
            });
            let weight = (0..3).map(|k| weights[k][offset[k]]).product();
            (self.index(node), weight)
        })
    }

    /// The right-hand side `−∇·(−V)` at the nodes, where `V` holds each point's normal times its area in
    /// voxel units, splatted onto the edge midpoints of its axis (a staggered grid,
    /// so the difference operator and its adjoint match exactly).
    fn divergence(&self, points: &[Sample]) -> Vec<f32> {
        let n = self.dims.iter().product();
        let mut rhs = vec![0.0f64; n];
        let stride = [1, self.dims[0], self.dims[0] * self.dims[1]];
        for axis in 0..3 {
            let mut shift = [0.0; 3];
            shift[axis] = 0.5;
            // Edge (node, node + e_axis) is stored at the lower node.
            let mut edges = vec![0.0f64; n];
            for p in points {
                let flux = p.weight / (self.h * self.h);
                for (node, t) in self.spline(p.position, shift) {
                    edges[node] += flux * p.normal[axis] * t;
                }
            }
            // χ falls along the normal (target ∂χ = −V): the adjoint of the edge
            // difference puts +V on an edge's lower node and −V on its upper one.
            for (node, &v) in edges.iter().enumerate() {
                if v != 0.0 {
                    rhs[node] += v;
                    rhs[node + stride[axis]] -= v;
                }
            }
        }
        rhs.into_iter().map(|v| v as f32).collect()
    }

    /// `α · Σ area · T Tᵀ` per grid cell, `T` the point's trilinear weights, in
    /// voxel units (so α weighs ∫χ² dA against ∫|∇χ − V|² dV independently of h).
    fn screening(&self, points: &[Sample], alpha: f32) -> Vec<(usize, [f32; 64])> {
        if alpha <= 0.0 {
            return Vec::new();
        }
        let mut cells: BTreeMap<usize, [f64; 64]> = BTreeMap::new();
        for p in points {
            let corners = self.corners(p.position, [0.0; 3]);
            let weight = f64::from(alpha) * p.weight / (self.h * self.h);
            let block = cells.entry(corners[0].0).or_insert([0.0; 64]);
            for (a, &(_, ta)) in corners.iter().enumerate() {
                for (b, &(_, tb)) in corners.iter().enumerate() {
                    block[a * 8 + b] += weight * ta * tb;
                }
            }
        }
        cells
            .into_iter()
            .map(|(base, block)| (base, block.map(|v| v as f32)))
            .collect()
    }
}
