//! Topology-preserving fusion of a locally updated surface into its parent (seed
//! §3.3): oriented points from the updated surface inside the changed boxes and
//! from the parent around them are fused by screened Poisson reconstruction into
//! one surface, which replaces the parent only in the mesh tiles the change
//! touched, so every other tile stays byte-identical and is shared with the parent
//! version.
//!
//! [`screened_poisson`] is the solver on its own (any oriented, area-weighted
//! points, e.g. from [`mesh_samples`]); [`fuse`] picks the region (whole tiles, by
//! the store's tile rule, grown over coarse triangles the change touches), solves
//! each group of nearby changes on its own grid, clips the patch to the region and
//! to the surface it replaces, snaps its border onto the kept parent triangles and
//! reports the seam (gap, snap distance, normal jump, uncovered area).
//!
//! ```
//! use twinvault_compute::fusion::{
//!     FusionConfig, OrientedPoint, PoissonConfig, fuse, screened_poisson,
//! };
//! use twinvault_schema::Mesh;
//!
//! // A ball of radius 0.5 m from 2 000 area-weighted points on its surface.
//! let n = 2000;
//! let points: Vec<OrientedPoint> = (0..n)
//!     .map(|i| {
//!         // A Fibonacci spiral spreads the points evenly.
//!         let z = 1.0 - (2 * i + 1) as f32 / n as f32;
//!         let phi = i as f32 * 2.399_963;
//!         let r = (1.0 - z * z).sqrt();
//!         let normal = [r * phi.cos(), r * phi.sin(), z];
//!         OrientedPoint {
//!             position: normal.map(|c| 0.5 * c),
//!             normal,
//!             area: std::f32::consts::PI / n as f32,
//!         }
//!     })
//!     .collect();
//! let cfg = PoissonConfig { voxel_size: 0.1, ..PoissonConfig::default() };
//! let ball = screened_poisson(&points, [[-0.5; 3], [0.5; 3]], &cfg).unwrap();
//! assert!(ball.mesh.positions.iter().all(|p| {
//!     let r = p.iter().map(|c| c * c).sum::<f32>().sqrt();
//!     (r - 0.5).abs() < 0.1
//! }));
//!
//! // With nothing changed, fusion hands the parent back untouched.
//! let parent = Mesh::plane(4, 4.0, 0.0);
//! let fused = fuse(&parent, &Mesh::default(), &[], &FusionConfig::default()).unwrap();
//! assert_eq!(fused.mesh, parent);
//! assert!(fused.changed_tiles.is_empty());
//! ```

mod cluster;
mod fuse;
mod grow;
mod lattice;
mod points;
mod poisson;
mod region;
mod seam;
mod solver;
mod stitch;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_fuse;
#[cfg(test)]
mod tests_seam;
mod triangles;

pub use fuse::{Fused, fuse};
pub use points::mesh_samples;
pub use poisson::{PoissonSurface, SolveStats, screened_poisson};

use crate::jobs::reconstruct::MESH_TILE_M;
use crate::{ComputeError, Result};

/// A surface sample: where it is, which way is out, and how much surface it stands for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientedPoint {
    /// World position, metres.
    pub position: [f32; 3],
    /// Outward normal (any non-zero length; it is normalised).
    pub normal: [f32; 3],
    /// Surface area the sample represents, m²; it weighs the sample against the
    /// others, so unevenly spaced samples do not pull the surface their way.
    pub area: f32,
}

/// Settings of [`screened_poisson`].
#[derive(Clone, Debug, PartialEq)]
pub struct PoissonConfig {
    /// Node spacing of the solve grid, metres.
    pub voxel_size: f64,
    /// Screening weight α: how hard χ is pinned to the iso-level at the points,
    /// against fitting the normals (in voxel units, so independent of `voxel_size`).
    pub screening: f32,
    /// Conjugate-gradient iteration cap.
    pub cg_iterations: usize,
    /// Stop when the residual falls below this share of the right-hand side.
    pub cg_tolerance: f32,
    /// Empty voxels added around the bounds on every side.
    pub padding_voxels: usize,
    /// Larger grids are refused (memory: about 30 bytes a node).
    pub max_nodes: usize,
}

impl Default for PoissonConfig {
    fn default() -> Self {
        Self {
            voxel_size: 0.05,
            screening: 4.0,
            cg_iterations: 400,
            cg_tolerance: 1e-5,
            padding_voxels: 4,
            max_nodes: 1 << 25,
        }
    }
}

impl PoissonConfig {
    fn validate(&self) -> Result<()> {
        if !(self.voxel_size > 0.0 && self.voxel_size.is_finite()) {
            return Err(ComputeError::invalid(
                "PoissonConfig.voxel_size",
                format!("{} is not a positive length", self.voxel_size),
            ));
        }
        if !(self.screening >= 0.0 && self.screening.is_finite()) {
            return Err(ComputeError::invalid(
                "PoissonConfig.screening",
                format!("{} is not a non-negative weight", self.screening),
            ));
        }
        if self.cg_tolerance.is_nan() || self.cg_tolerance < 0.0 {
            return Err(ComputeError::invalid(
                "PoissonConfig.cg_tolerance",
                format!("{} is not a non-negative ratio", self.cg_tolerance),
            ));
        }
        Ok(())
    }
}

/// Settings of [`fuse`].
#[derive(Clone, Debug, PartialEq)]
pub struct FusionConfig {
    pub poisson: PoissonConfig,
    /// The changed boxes grow by this much before snapping to tiles, metres: the
    /// ring of old surface that ties the patch to the parent. Keep it above a few
    /// voxels, or a surface lying on a tile face may fall into an outside tile.
    pub region_margin_m: f64,
    /// Edge of the mesh tiles, metres: the `tile_size` the store writes with.
    pub tile_size_m: f64,
    /// Spacing of the samples taken from the meshes, in voxels.
    pub sample_spacing_voxels: f64,
    /// Patch triangles must lie over the surface they replace (the removed parent
    /// triangles and the update inside the changed boxes) within this height, in
    /// voxels: Poisson closes open surfaces with sheets where no point was.
    pub trim_voxels: f64,
    /// Patch pieces of fewer triangles are dropped (the largest is always kept).
    pub min_component_triangles: usize,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self {
            poisson: PoissonConfig::default(),
            region_margin_m: 0.5,
            tile_size_m: MESH_TILE_M,
            sample_spacing_voxels: 0.5,
            trim_voxels: 2.0,
            min_component_triangles: 64,
        }
    }
}
