//! [`fuse`]: the region, which parent triangles stay, one solve per group of
//! changed boxes, the new mesh and its changed tiles.

use twinvault_schema::Mesh;
use twinvault_store::tiles::cut_tiles;

use super::FusionConfig;
use super::cluster::fuse_cluster;
use super::grow::grow_regions;
use super::poisson::SolveStats;
use super::region::{Region, tile_of};
use super::seam::Seam;
use super::stitch::{append, select};
use crate::{ComputeError, Result};

/// A fused surface and what it took.
#[derive(Clone, Debug, PartialEq)]
pub struct Fused {
    /// The parent's kept triangles (all outside the region, and region triangles
    /// reaching out of it away from the change) in their order and with their
    /// vertices' exact coordinates, then the patch: written with the same tile
    /// size, every tile outside the region is the parent's byte for byte.
    pub mesh: Mesh,
    /// Region tiles whose content differs from the parent's, in key order.
    pub changed_tiles: Vec<[i32; 3]>,
    /// Every tile of the region (the most that may differ), in key order.
    pub region_tiles: Vec<[i32; 3]>,
    /// Border vertices of the patch within 1.5 voxels of kept parent surface
    /// (border vertices farther away are open edges of the surface).
    pub seam_vertices: usize,
    /// Largest and mean distance of those to the kept triangles after snapping,
    /// metres: what the stored mesh has (non-zero where a snap had to be undone).
    pub seam_gap_max_m: f64,
    pub seam_gap_mean_m: f64,
    /// Largest angle between the patch's normal there and the parent's, degrees.
    pub seam_normal_jump_deg: f64,
    /// Largest move made snapping the patch's border onto the kept triangles: how
    /// far the Poisson surface itself ended from them, metres.
    pub seam_snap_max_m: f64,
    /// Removed parent surface (outside the changed boxes) that neither the patch
    /// nor a kept triangle covers, m²: holes, expected 0.
    pub uncovered_m2: f64,
    /// Samples taken from `updated` (inside the changed boxes) and from `parent`
    /// (around them, within `padding_voxels` of the region).
    pub points_updated: usize,
    pub points_kept: usize,
    /// One solve per group of changed boxes (those more than a tile apart are
    /// solved apart), in the order of their first box.
    pub solves: Vec<SolveStats>,
}

/// Fuses `updated` (the surface of the locally re-fitted field) into `parent` (the
/// previous version's surface) where `changed` (world min/max boxes) says the
/// update touched.
///
/// The region is the changed boxes grown by `region_margin_m` and snapped out to
/// whole tiles of `tile_size_m`, a triangle's tile being the one holding its
/// centroid as the store cuts tiles. Samples (triangle pieces, area-weighted, see
/// [`mesh_samples`](super::mesh_samples)) come from `updated` inside the changed
/// boxes and from `parent` elsewhere within `padding_voxels` of the region, so the
/// solution is pinned to the old surface across the region's border. Boxes whose
/// tiles lie more than a tile apart are solved on separate grids.
///
/// The parent keeps every triangle outside the region's tiles, and those of its
/// tiles that reach more than half a voxel out of it away from the changed boxes
/// (removing them would open holes the patch cannot fill). The Poisson patch is
/// kept in the region's tiles, near the samples, where no kept triangle already
/// covers it; its border is then snapped onto the kept triangles. No change gives
/// the parent back. Refuses bad indices, partial normals and the configurations
/// [`screened_poisson`](super::screened_poisson) refuses.
pub fn fuse(
    parent: &Mesh,
    updated: &Mesh,
    changed: &[[[f64; 3]; 2]],
    cfg: &FusionConfig,
) -> Result<Fused> {
    let region = Region::new(changed, cfg.region_margin_m, cfg.tile_size_m)?;
    check_mesh("parent", parent)?;
    check_mesh("updated", updated)?;
    if region.tiles.is_empty() {
        return Ok(unchanged(parent));
    }
    if !(cfg.sample_spacing_voxels > 0.0 && cfg.trim_voxels > 0.0) {
        return Err(ComputeError::invalid(
            "FusionConfig",
            "sample_spacing_voxels and trim_voxels must be positive",
        ));
    }
    let h = cfg.poisson.voxel_size;
    let groups = Region::clusters(changed, cfg.region_margin_m, cfg.tile_size_m)?;
    let (groups, region) = grow_regions(groups, parent, 0.5 * h)?;
    let tile_size = region.tile_size;
    let inside: Vec<bool> = parent
        .triangles
        .iter()
        .map(|t| region.contains_tile(&tile_of(t.map(|v| parent.positions[v as usize]), tile_size)))
        .collect();
    // A region triangle reaching out of the region away from the change is kept:
    // the patch stops at the region's tiles, so removing it would open a hole.
    let keep: Vec<bool> = parent
        .triangles
        .iter()
        .zip(&inside)
        .map(|(t, &inside)| {
            let corners = t.map(|v| parent.positions[v as usize].map(f64::from));
            !inside
                || (corners.iter().any(|&c| !region.meets(c, 0.5 * h, true))
                    && !region.touches_changed(&corners))
        })
        .collect();
    let kept = select(parent, &keep);
    let removed = select(parent, &keep.iter().map(|k| !k).collect::<Vec<_>>());
    let with_normals = !parent.normals.is_empty();

    let mut patch = Mesh::default();
    let mut seams = Vec::new();
    let (mut points_updated, mut points_kept, mut solves) = (0, 0, Vec::new());
    for cluster in &groups {
        let piece = fuse_cluster(updated, &kept, &removed, cluster, cfg)?;
        patch = append(patch, &piece.patch, true);
        seams.push(piece.seam);
        points_updated += piece.points_updated;
        points_kept += piece.points_kept;
        solves.extend(piece.solve);
    }
    let seam = Seam::combine(&seams);
    if !with_normals {
        patch.normals.clear();
    }

    // Region tiles hold the kept region triangles, then the patch, as in the result.
    let in_and_kept: Vec<bool> = inside.iter().zip(&keep).map(|(i, k)| *i && *k).collect();
    let before = cut_tiles(&select(parent, &inside), tile_size);
    let after = cut_tiles(
        &append(select(parent, &in_and_kept), &patch, with_normals),
        tile_size,
    );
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
        seam_snap_max_m: seam.snap_max,
        uncovered_m2: seam.uncovered,
        points_updated,
        points_kept,
        solves,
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
        seam_snap_max_m: 0.0,
        uncovered_m2: 0.0,
        points_updated: 0,
        points_kept: 0,
        solves: Vec::new(),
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
