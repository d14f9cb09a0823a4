//! One group of changed boxes fused on its own grid: samples, the Poisson patch,
//! clipping, snapping and the seam figures.

use twinvault_schema::Mesh;

use super::points::mesh_samples;
use super::poisson::{SolveStats, screened_poisson};
use super::region::Region;
use super::seam::{Seam, measure_seam, snap_border, uncovered_area};
use super::stitch::{append, clip_patch, select};
use super::triangles::TriangleIndex;
use super::{FusionConfig, OrientedPoint};
use crate::Result;
use crate::metrics::KdTree;

/// One cluster's clipped patch and figures.
pub(crate) struct Piece {
    pub(crate) patch: Mesh,
    pub(crate) seam: Seam,
    pub(crate) points_updated: usize,
    pub(crate) points_kept: usize,
    pub(crate) solve: Option<SolveStats>,
}

/// Fuses the boxes of `region` (one group): `kept` and `removed` are the parent's
/// triangles the result keeps and those the patch replaces.
pub(crate) fn fuse_cluster(
    updated: &Mesh,
    kept: &Mesh,
    removed: &Mesh,
    region: &Region,
    cfg: &FusionConfig,
) -> Result<Piece> {
    let h = cfg.poisson.voxel_size;
    let ring = cfg.poisson.padding_voxels.max(1) as f64 * h;
    let spacing = cfg.sample_spacing_voxels * h;
    let Some([lo, hi]) = region.bounds() else {
        return Ok(Piece {
            patch: Mesh::default(),
            seam: Seam::default(),
            points_updated: 0,
            points_kept: 0,
            solve: None,
        });
    };
    let reach = [lo.map(|v| v - ring), hi.map(|v| v + ring)];
    let around = |p: [f64; 3]| !region.in_changed(p) && region.meets(p, ring, true);
    let from_updated = mesh_samples(updated, spacing, reach, |p| region.in_changed(p));
    // The old surface around the change: what is kept and what the patch replaces.
    let mut from_parent = mesh_samples(kept, spacing, reach, around);
    let from_removed = mesh_samples(removed, spacing, reach, around);
    from_parent.extend_from_slice(&from_removed);
    let points: Vec<OrientedPoint> = from_updated.iter().chain(&from_parent).copied().collect();
    let search = ring.max(4.0 * h);
    let kept_index = TriangleIndex::near(kept, region, search);
    // Where the patch may be: the parent surface it replaces and the update.
    let touched: Vec<bool> = updated
        .triangles
        .iter()
        .map(|t| region.touches_changed(&t.map(|v| updated.positions[v as usize].map(f64::from))))
        .collect();
    let mut replaced = removed.clone();
    replaced.normals.clear();
    let replaced = append(replaced, &select(updated, &touched), false);
    let footprint = TriangleIndex::near(&replaced, region, search);
    let (mut patch, solve) = match points_bounds(&points) {
        Some(bounds) => {
            let surface = screened_poisson(&points, bounds, &cfg.poisson)?;
            let trim = cfg.trim_voxels * h;
            let min_component = cfg.min_component_triangles;
            let patch = clip_patch(
                &surface.mesh,
                region,
                &footprint,
                trim,
                &kept_index,
                h,
                min_component,
            );
            (patch, Some(surface.stats))
        }
        None => (Mesh::default(), None),
    };
    // Border vertices this close to kept surface are seam; farther ones are open edges.
    let band = 1.5 * h;
    let before = measure_seam(&patch, &kept_index, band);
    let snap_max = snap_border(&mut patch, &kept_index, region, band);
    let after = measure_seam(&patch, &kept_index, band);
    let vertices: Vec<[f64; 3]> = patch.positions.iter().map(|p| p.map(f64::from)).collect();
    let patch_tree = KdTree::new(&vertices);
    let uncovered = uncovered_area(&from_removed, &patch_tree, &kept_index, band, 0.5 * h);
    Ok(Piece {
        seam: Seam {
            vertices: before.vertices,
            snap_max,
            uncovered,
            ..after
        },
        patch,
        points_updated: from_updated.len(),
        points_kept: from_parent.len(),
        solve,
    })
}

/// World min/max of the points; `None` without any.
fn points_bounds(points: &[OrientedPoint]) -> Option<[[f64; 3]; 2]> {
    let first = points.first()?.position.map(f64::from);
    Some(points.iter().fold([first, first], |[lo, hi], p| {
        let q = p.position.map(f64::from);
        [
            std::array::from_fn(|k| lo[k].min(q[k])),
            std::array::from_fn(|k| hi[k].max(q[k])),
        ]
    }))
}
