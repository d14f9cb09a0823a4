//! The seam between a fused patch and the parent surface it rejoins: snapping the
//! patch's border onto the kept triangles, how far it stays from them, how much
//! the normal turns there, and whether any removed surface was left uncovered.

use std::collections::HashMap;

use rayon::prelude::*;
use twinvault_schema::Mesh;

use super::OrientedPoint;
use super::region::{Region, tile_of};
use super::triangles::TriangleIndex;
use crate::metrics::KdTree;

/// How well the patch meets the surface it replaces part of.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Seam {
    pub(crate) vertices: usize,
    pub(crate) gap_max: f64,
    pub(crate) gap_mean: f64,
    pub(crate) normal_jump_max_deg: f64,
    /// Largest move that snapping the border made, metres.
    pub(crate) snap_max: f64,
    /// Removed parent surface left uncovered, m².
    pub(crate) uncovered: f64,
}

impl Seam {
    /// The figures of several seams together.
    pub(crate) fn combine(seams: &[Seam]) -> Seam {
        let vertices: usize = seams.iter().map(|s| s.vertices).sum();
        let weighted: f64 = seams.iter().map(|s| s.gap_mean * s.vertices as f64).sum();
        Seam {
            vertices,
            gap_max: seams.iter().map(|s| s.gap_max).fold(0.0, f64::max),
            gap_mean: if vertices > 0 {
                weighted / vertices as f64
            } else {
                0.0
            },
            normal_jump_max_deg: seams
                .iter()
                .map(|s| s.normal_jump_max_deg)
                .fold(0.0, f64::max),
            snap_max: seams.iter().map(|s| s.snap_max).fold(0.0, f64::max),
            uncovered: seams.iter().map(|s| s.uncovered).sum(),
        }
    }
}

/// Measures the seam at the patch's border vertices that have kept surface within
/// `reach`: each one's distance to it and the angle between the two normals. The
/// patch's other border vertices are open edges, where the parent has no surface.
pub(crate) fn measure_seam(patch: &Mesh, kept: &TriangleIndex, reach: f64) -> Seam {
    let found: Vec<(f64, f64)> = border_vertices(patch)
        .par_iter()
        .filter_map(|&v| {
            let closest = kept.closest(patch.positions[v].map(f64::from), reach)?;
            let jump = patch.normals.get(v).map_or(0.0, |n| {
                let cos: f64 = (0..3).map(|k| f64::from(n[k]) * closest.normal[k]).sum();
                cos.clamp(-1.0, 1.0).acos().to_degrees()
            });
            Some((closest.distance, jump))
        })
        .collect();
    if found.is_empty() {
        return Seam::default();
    }
    Seam {
        vertices: found.len(),
        gap_max: found.iter().map(|f| f.0).fold(0.0, f64::max),
        gap_mean: found.iter().map(|f| f.0).sum::<f64>() / found.len() as f64,
        normal_jump_max_deg: found.iter().map(|f| f.1).fold(0.0, f64::max),
        ..Seam::default()
    }
}

/// Moves the patch's border vertices within `snap` of the kept surface onto it,
/// closing the crack between the two; a move that takes one of the vertex's
/// triangles out of the region's tiles is undone. Returns the largest move kept.
pub(crate) fn snap_border(
    patch: &mut Mesh,
    kept: &TriangleIndex,
    region: &Region,
    snap: f64,
) -> f64 {
    let moves: Vec<(usize, [f32; 3], f64)> = border_vertices(patch)
        .par_iter()
        .filter_map(|&v| {
            let closest = kept.closest(patch.positions[v].map(f64::from), snap)?;
            Some((v, closest.point.map(|c| c as f32), closest.distance))
        })
        .collect();
    let original = patch.positions.clone();
    let mut moved = vec![false; original.len()];
    let mut touching: HashMap<usize, Vec<usize>> = HashMap::new();
    for &(v, target, _) in &moves {
        patch.positions[v] = target;
        moved[v] = true;
    }
    for (t, tri) in patch.triangles.iter().enumerate() {
        for &v in tri.iter().filter(|&&v| moved[v as usize]) {
            touching.entry(v as usize).or_default().push(t);
        }
    }
    let mut suspects: Vec<usize> = touching.values().flatten().copied().collect();
    suspects.sort_unstable();
    suspects.dedup();
    // Each round undoes at least one move, so this ends.
    while !suspects.is_empty() {
        let mut undone = Vec::new();
        for &t in &suspects {
            let tri = patch.triangles[t];
            if !region.contains_tile(&tile_of(
                tri.map(|v| patch.positions[v as usize]),
                region.tile_size,
            )) {
                for v in tri.map(|v| v as usize) {
                    if moved[v] {
                        patch.positions[v] = original[v];
                        moved[v] = false;
                        undone.push(v);
                    }
                }
            }
        }
        suspects = undone
            .iter()
            .flat_map(|v| touching.get(v).into_iter().flatten().copied())
            .collect();
        suspects.sort_unstable();
        suspects.dedup();
    }
    moves
        .iter()
        .filter(|m| moved[m.0])
        .map(|m| m.2)
        .fold(0.0, f64::max)
}

/// Area of `samples` (of the parent surface the fusion removed, outside the changed
/// boxes) with no patch vertex within `patch_reach` and no kept surface within
/// `kept_reach`: holes the fusion opened.
pub(crate) fn uncovered_area(
    samples: &[OrientedPoint],
    patch: &KdTree,
    kept: &TriangleIndex,
    patch_reach: f64,
    kept_reach: f64,
) -> f64 {
    samples
        .par_iter()
        .filter(|s| {
            let p = s.position.map(f64::from);
            patch.nearest(p).is_none_or(|n| n.distance > patch_reach)
                && kept.closest(p, kept_reach).is_none()
        })
        .map(|s| f64::from(s.area))
        .collect::<Vec<f64>>()
        .iter()
        .fold(0.0, |sum, a| sum + a)
}

/// Vertices on an edge that only one triangle uses, in index order.
fn border_vertices(mesh: &Mesh) -> Vec<usize> {
    let mut uses: HashMap<(u32, u32), u32> = HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *uses.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut on_border = vec![false; mesh.positions.len()];
    for (&(a, b), _) in uses.iter().filter(|(_, n)| **n == 1) {
        on_border[a as usize] = true;
        on_border[b as usize] = true;
    }
    (0..on_border.len()).filter(|&v| on_border[v]).collect()
}
