//! Screened Poisson surface reconstruction on a regular grid: oriented points'
//! normals are splatted into a staggered vector field `V`, the indicator χ solves
//! `(−Δ + α·S) χ = ∇·V`, the normal equations of
//! `Σ_edges (∂χ + V)² + α Σ_points area · χ(p)²` (χ falls along the normals, so it
//! is high inside), and the surface is χ's level set at the points' mean value.

use twinvault_schema::{Grid, Mesh};

use super::lattice::{Lattice, Sample};
use super::solver::{Operator, conjugate_gradients};
use super::{OrientedPoint, PoissonConfig};
use crate::mesh::marching_cubes;
use crate::{ComputeError, Result};

/// A reconstructed surface and how the solve went.
#[derive(Clone, Debug, PartialEq)]
pub struct PoissonSurface {
    /// The level set, welded, wound and normalled (area-weighted face normals) to
    /// face the way the points' normals do.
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
/// like the normals. The grid's faces have natural (zero-flux) boundaries: an
/// open surface bends there, so keep `padding_voxels` beyond what you keep.
/// Deterministic: the same input gives the same bits whatever the thread count.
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
