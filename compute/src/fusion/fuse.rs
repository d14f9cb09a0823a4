//! [`fuse`]: the region, the two point sets, the Poisson patch, the new mesh and
//! the seam figures.

use twinvault_schema::Mesh;
use twinvault_store::tiles::cut_tiles;

use super::kept::KeptSurface;
use super::points::mesh_samples;
use super::poisson::{SolveStats, screened_poisson};
use super::region::{Region, tile_of};
use super::seam::{Seam, measure_seam, snap_border, uncovered_area};
use super::stitch::{append, clip_patch, select};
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
    /// Border vertices of the patch with kept parent surface nearby.
    pub seam_vertices: usize,
    /// Largest and mean distance of those to the kept triangles (after snapping), metres.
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
    /// Samples taken from `updated` (inside the changed boxes) and from `parent`.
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
/// [`mesh_samples`]) come from `updated` inside the changed boxes and from `parent`
/// elsewhere within `padding_voxels` of the region, so the solution is pinned to
/// the old surface across the region's border. Boxes whose tiles lie more than a
/// tile apart are solved on separate grids. The Poisson patch is kept in the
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
    for cluster in Region::clusters(changed, cfg.region_margin_m, tile_size)? {
        let piece = fuse_cluster(updated, &kept, &removed, &cluster, cfg)?;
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

/// One cluster's clipped patch and figures.
struct Piece {
    patch: Mesh,
    seam: Seam,
    points_updated: usize,
    points_kept: usize,
    solve: Option<SolveStats>,
}

fn fuse_cluster(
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
    let kept_surface = KeptSurface::near(kept, region, search);
    let (mut patch, solve) = match points_bounds(&points) {
        Some(bounds) => {
            let surface = screened_poisson(&points, bounds, &cfg.poisson)?;
            let positions: Vec<[f64; 3]> =
                points.iter().map(|p| p.position.map(f64::from)).collect();
            let tree = KdTree::new(&positions);
            let trim = cfg.trim_voxels * h;
            let min_component = cfg.min_component_triangles;
            let patch = clip_patch(
                &surface.mesh,
                region,
                &tree,
                trim,
                &kept_surface,
                h,
                min_component,
            );
            (patch, Some(surface.stats))
        }
        None => (Mesh::default(), None),
    };
    // Border vertices this close to kept surface are seam; farther ones are open edges.
    let band = 1.5 * h;
    let before = measure_seam(&patch, &kept_surface, band);
    let snap_max = snap_border(&mut patch, &kept_surface, region, band);
    let after = measure_seam(&patch, &kept_surface, band);
    let vertices: Vec<[f64; 3]> = patch.positions.iter().map(|p| p.map(f64::from)).collect();
    let patch_tree = KdTree::new(&vertices);
    let uncovered = uncovered_area(&from_removed, &patch_tree, &kept_surface, band, 0.5 * h);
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
