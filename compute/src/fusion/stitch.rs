//! Joining a Poisson patch to the parent mesh: the patch is clipped to the region's
//! tiles and to the surface it replaces, and the parent's triangles outside the
//! region are kept byte for byte.

use rayon::prelude::*;
use twinvault_schema::Mesh;

use super::region::{Region, tile_of};
use super::triangles::TriangleIndex;
use crate::mesh::keep_largest_components;

/// The patch's triangles whose tile (by the store's rule) is in the region, whose
/// centroid lies over the surface it replaces (`footprint`, within `trim`; so no
/// sheet closes open borders) and is not covered (within `cover`) by a kept
/// parent triangle; then components of fewer than `min_component` triangles
/// dropped (the largest is always kept).
pub(crate) fn clip_patch(
    patch: &Mesh,
    region: &Region,
    footprint: &TriangleIndex,
    trim: f64,
    kept: &TriangleIndex,
    cover: f64,
    min_component: usize,
) -> Mesh {
    let keep: Vec<bool> = patch
        .triangles
        .par_iter()
        .map(|tri| {
            let corners = tri.map(|v| patch.positions[v as usize]);
            let centroid: [f64; 3] =
                std::array::from_fn(|k| corners.iter().map(|c| f64::from(c[k])).sum::<f64>() / 3.0);
            region.contains_tile(&tile_of(corners, region.tile_size))
                // A millimetre of slack so centroids over shared edges count.
                && footprint.covers(centroid, trim, -1e-3)
                && !kept.covers(centroid, cover, 0.0)
        })
        .collect();
    let clipped = select(patch, &keep);
    if clipped.triangles.is_empty() {
        return clipped;
    }
    keep_largest_components(&clipped, min_component)
}

/// The triangles of `mesh` flagged in `keep`, in order, with the vertices they use
/// in their original order (normals kept when every vertex has one).
pub(crate) fn select(mesh: &Mesh, keep: &[bool]) -> Mesh {
    let mut remap = vec![u32::MAX; mesh.positions.len()];
    for (tri, _) in mesh.triangles.iter().zip(keep).filter(|(_, k)| **k) {
        tri.iter().for_each(|&v| remap[v as usize] = 0);
    }
    let with_normals = mesh.normals.len() == mesh.positions.len();
    let mut out = Mesh::default();
    for (v, slot) in remap.iter_mut().enumerate() {
        if *slot == 0 {
            *slot = out.positions.len() as u32;
            out.positions.push(mesh.positions[v]);
            if with_normals {
                out.normals.push(mesh.normals[v]);
            }
        }
    }
    out.triangles = mesh
        .triangles
        .iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(t, _)| t.map(|v| remap[v as usize]))
        .collect();
    out
}

/// `kept` followed by `patch`; the patch's normals are dropped when `kept` has
/// none, so every tile keeps the parent's layout.
pub(crate) fn append(mut kept: Mesh, patch: &Mesh, with_normals: bool) -> Mesh {
    let base = kept.positions.len() as u32;
    kept.positions.extend_from_slice(&patch.positions);
    if with_normals {
        kept.normals.extend_from_slice(&patch.normals);
    }
    kept.triangles
        .extend(patch.triangles.iter().map(|t| t.map(|v| v + base)));
    kept
}
