//! Reconstruction metrics: Chamfer distance, F1 at a distance threshold (over a
//! k-d tree), PSNR, and area-uniform mesh surface samples to score meshes with.
//!
//! ```
//! use twinvault_compute::metrics::{point_metrics, sample_mesh_surface};
//! use twinvault_schema::Mesh;
//!
//! let gt = sample_mesh_surface(&Mesh::plane(4, 2.0, 0.0), 0.1, 1);
//! let lifted: Vec<[f64; 3]> = gt.iter().map(|p| [p[0], p[1], p[2] + 0.03]).collect();
//! let m = point_metrics(&lifted, &gt);
//! assert!((m.chamfer - 0.03).abs() < 1e-6);
//! assert_eq!(m.f1_5cm, 1.0);
//! ```

mod kdtree;
mod points;
mod psnr;
mod surface;

pub use kdtree::{KdTree, Nearest};
pub use points::{
    F1, PointMetrics, chamfer, chamfer_from_distances, f1_at, f1_from_distances,
    nearest_distances_both, point_metrics,
};
pub use psnr::{psnr, psnr_masked};
pub use surface::{sample_mesh_surface, surface_area};
