//! Isosurface extraction: marching cubes of a density grid into a triangle mesh,
//! removal of small floating components, and of triangles no view sees.
//!
//! ```
//! use twinvault_compute::mesh::marching_cubes;
//! use twinvault_schema::Grid;
//!
//! // A density ramp along z crosses 2.5 between samples 2 and 3.
//! let mut grid = Grid::zeros([4, 4, 6], 1, [0.0; 3], 0.5);
//! for z in 0..6 {
//!     for y in 0..4 {
//!         for x in 0..4 {
//!             grid.voxel_mut(x, y, z)[0] = 5.0 - z as f32;
//!         }
//!     }
//! }
//! let mesh = marching_cubes(&grid, 0, 2.5);
//! assert_eq!(mesh.triangles.len(), 2 * 3 * 3);
//! // Samples sit at voxel centres: index 2.5 is world (2.5 + 0.5) · 0.5 m.
//! assert!(mesh.positions.iter().all(|p| (p[2] - 1.5).abs() < 1e-6));
//! // Density falls with z, so normals point up.
//! assert!(mesh.normals.iter().all(|n| n[2] > 0.99));
//! ```

mod components;
mod cull;
mod marching;
mod tables;
#[cfg(test)]
mod tests;

pub(crate) use components::{find, union};
pub use components::{keep_largest_components, keep_triangles};
pub use cull::keep_seen_triangles;
pub use marching::marching_cubes;
