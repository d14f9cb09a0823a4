//! [`fuse`]: the region, the two point sets, the Poisson patch, the new mesh and
//! the seam figures.

use twinvault_schema::Mesh;
use twinvault_store::tiles::cut_tiles;

use super::points::mesh_samples;
use super::poisson::{SolveStats, screened_poisson};
use super::region::{Region, tile_of};
use super::stitch::{append, clip_patch, measure_seam, select};
use super::{FusionConfig, OrientedPoint};
use crate::metrics::KdTree;
use crate::{ComputeError, Result};

/// A fused surface and what it took.
#[derive(Clone, Debug, PartialEq)]
pub struct Fused {
    /// The parent's triangles outside the region, in their order and with their
    /// vertices' exact coordinates, then the patch: written with the same tile
    /// size, every tile outside the region is the parent's byte for byte.
    pub mesh: Mesh,
    /// Region tiles whose content differs from the parent's, in key order.
    pub changed_tiles: Vec<[i32; 3]>,
    /// Every tile of the region (the most that may differ), in key order.
    pub region_tiles: Vec<[i32; 3]>,
    /// Border vertices of the patch next to an outside tile.
    pub seam_vertices: usize,
    /// Largest and mean distance of those to the parent's kept triangles, metres.
    pub seam_gap_max_m: f64,
    pub seam_gap_mean_m: f64,
    /// Largest angle between the patch's normal there and the parent's, degrees.
    pub seam_normal_jump_deg: f64,
    /// Samples taken from `updated` (inside the changed boxes) and from `parent`.
    pub points_updated: usize,
    pub points_kept: usize,
    pub solve: SolveStats,
}

/// Fuses `updated` (the surface of the locally re-fitted field) into `parent` (the
/// previous version's surface) where `changed` (world min/max boxes) says the
/// update touched.
///
/// The region is the changed boxes grown by `region_margin_m` and snapped out to
/// whole tiles of `tile_size_m`, a triangle's tile being the one holding its
/// centroid as the store cuts tiles. Samples (triangle pieces, area-weighted, see
/// [`mesh_samples`]) come from `updated` inside the changed boxes and from `parent`
/// elsewhere within `padding_voxels` of the region, so the solution is pinned to
/// the old surface across the region's border. The Poisson patch is kept in the
/// region's tiles, near the samples; the parent keeps every triangle outside them.
/// No change gives the parent back. Refuses bad indices, partial normals and the
/// configurations [`screened_poisson`] refuses.
pub fn fuse(
    parent: &Mesh,
    updated: &Mesh,
    changed: &[[[f64; 3]; 2]],
    cfg: &FusionConfig,
) -> Result<Fused> {
    let region = Region::new(changed, cfg.region_margin_m, cfg.tile_size_m)?;
    check_mesh("parent", parent)?;
    check_mesh("updated", updated)?;
    let Some([lo, hi]) = region.bounds() else {
        return Ok(unchanged(parent));
    };
    if !(cfg.sample_spacing_voxels > 0.0 && cfg.trim_voxels > 0.0) {
        return Err(ComputeError::invalid(
            "FusionConfig",
            "sample_spacing_voxels and trim_voxels must be positive",
        ));
    }
    let h = cfg.poisson.voxel_size;
    let ring = cfg.poisson.padding_voxels.max(1) as f64 * h;
    let spacing = cfg.sample_spacing_voxels * h;
    let reach = [lo.map(|v| v - ring), hi.map(|v| v + ring)];
    let from_updated = mesh_samples(updated, spacing, reach, |p| region.in_changed(p));
    let from_parent = mesh_samples(parent, spacing, reach, |p| {
        !region.in_changed(p) && region.meets(p, ring, true)
    });
    let points: Vec<OrientedPoint> = from_updated.iter().chain(&from_parent).copied().collect();

    let inside: Vec<bool> = parent
        .triangles
        .iter()
        .map(|t| {
            region.contains_tile(&tile_of(
                t.map(|v| parent.positions[v as usize]),
                region.tile_size,
            ))
        })
        .collect();
    let outside: Vec<bool> = inside.iter().map(|i| !i).collect();
    let kept = select(parent, &outside);
    let with_normals = !parent.normals.is_empty();

    let (mut patch, solve) = match points_bounds(&points) {
        Some(bounds) => {
            let surface = screened_poisson(&points, bounds, &cfg.poisson)?;
            let positions: Vec<[f64; 3]> =
                points.iter().map(|p| p.position.map(f64::from)).collect();
            let tree = KdTree::new(&positions);
            let trim = cfg.trim_voxels * h;
            let patch = clip_patch(
                &surface.mesh,
                &region,
                &tree,
                trim,
                cfg.min_component_triangles,
            );
            (patch, surface.stats)
        }
        None => (Mesh::default(), SolveStats::default()),
    };
    let seam = measure_seam(&patch, &kept, &region, 1.5 * h, ring.max(4.0 * h));
    if !with_normals {
        patch.normals.clear();
    }

    let before = cut_tiles(&select(parent, &inside), region.tile_size);
    let after = cut_tiles(&patch, region.tile_size);
    let changed_tiles = region
        .tiles
        .iter()
        .filter(|k| before.get(*k) != after.get(*k))
        .copied()
        .collect();
    Ok(Fused {
        mesh: append(kept, &patch, with_normals),
        changed_tiles,
        region_tiles: region.tiles.iter().copied().collect(),
        seam_vertices: seam.vertices,
        seam_gap_max_m: seam.gap_max,
        seam_gap_mean_m: seam.gap_mean,
        seam_normal_jump_deg: seam.normal_jump_max_deg,
        points_updated: from_updated.len(),
        points_kept: from_parent.len(),
        solve,
    })
}

fn unchanged(parent: &Mesh) -> Fused {
    Fused {
        mesh: parent.clone(),
        changed_tiles: Vec::new(),
        region_tiles: Vec::new(),
        seam_vertices: 0,
        seam_gap_max_m: 0.0,
        seam_gap_mean_m: 0.0,
        seam_normal_jump_deg: 0.0,
        points_updated: 0,
        points_kept: 0,
        solve: SolveStats::default(),
    }
}

/// Indices in range, normals for none or all vertices.
fn check_mesh(what: &str, mesh: &Mesh) -> Result<()> {
    if let Some(bad) = mesh
        .triangles
        .iter()
        .flatten()
        .find(|&&i| i as usize >= mesh.positions.len())
    {
        return Err(ComputeError::invalid(
            format!("{what}.triangles"),
            format!("index {bad} with {} vertices", mesh.positions.len()),
        ));
    }
    if !mesh.normals.is_empty() && mesh.normals.len() != mesh.positions.len() {
        return Err(ComputeError::invalid(
            format!("{what}.normals"),
            format!(
                "{} normals for {} vertices",
                mesh.normals.len(),
                mesh.positions.len()
            ),
        ));
    }
    Ok(())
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
