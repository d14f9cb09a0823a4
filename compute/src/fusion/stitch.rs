//! Joining a Poisson patch to the parent mesh: the patch is clipped to the region's
//! tiles and trimmed to where points were, the parent's triangles outside the region
//! are kept byte for byte, and the seam between the two is measured.

use std::collections::HashMap;

use rayon::prelude::*;
use twinvault_schema::Mesh;

use super::points::{face, flipped, sub};
use super::region::{Region, tile_of};
use crate::mesh::keep_largest_components;
use crate::metrics::KdTree;

/// The patch's triangles whose tile (by the store's rule) is in the region and whose
/// centroid lies within `trim` of a sample point, then components of fewer than
/// `min_component` triangles dropped (the largest is always kept).
pub(crate) fn clip_patch(
    patch: &Mesh,
    region: &Region,
    samples: &KdTree,
    trim: f64,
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
                && samples
                    .nearest(centroid)
                    .is_some_and(|n| n.distance <= trim)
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

/// How well the patch meets the surface it replaces part of.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Seam {
    pub(crate) vertices: usize,
    pub(crate) gap_max: f64,
    pub(crate) gap_mean: f64,
    pub(crate) normal_jump_max_deg: f64,
}

/// Measures the seam at the patch's border vertices within `band` of a tile outside
/// the region: each one's distance to the nearest triangle of `outside` (the kept
/// parent) and the angle between its normal and that triangle's. A border vertex
/// with no kept triangle within `search` counts as a gap of `search`.
pub(crate) fn measure_seam(
    patch: &Mesh,
    outside: &Mesh,
    region: &Region,
    band: f64,
    search: f64,
) -> Seam {
    let border = border_vertices(patch);
    let seam: Vec<usize> = border
        .into_iter()
        .filter(|&v| region.meets(patch.positions[v].map(f64::from), band, false))
        .collect();
    if seam.is_empty() {
        return Seam::default();
    }
    let candidates = Candidates::near(outside, region, search);
    let found: Vec<(f64, f64)> = seam
        .par_iter()
        .map(|&v| {
            let p = patch.positions[v].map(f64::from);
            match candidates.nearest(p, search) {
                Some((gap, normal)) => {
                    let jump = patch.normals.get(v).map_or(0.0, |n| {
                        let cos: f64 = (0..3).map(|k| f64::from(n[k]) * normal[k]).sum();
                        cos.clamp(-1.0, 1.0).acos().to_degrees()
                    });
                    (gap, jump)
                }
                None => (search, 0.0),
            }
        })
        .collect();
    Seam {
        vertices: found.len(),
        gap_max: found.iter().map(|f| f.0).fold(0.0, f64::max),
        gap_mean: found.iter().map(|f| f.0).sum::<f64>() / found.len() as f64,
        normal_jump_max_deg: found.iter().map(|f| f.1).fold(0.0, f64::max),
    }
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

/// Kept parent triangles that could be near the seam.
struct Candidates {
    triangles: Vec<Candidate>,
}

struct Candidate {
    corners: [[f64; 3]; 3],
    /// Axis-aligned min/max, to skip far triangles cheaply.
    bounds: [[f64; 3]; 2],
    /// Unit normal, oriented like the mesh's vertex normals.
    normal: [f64; 3],
}

impl Candidates {
    fn near(mesh: &Mesh, region: &Region, search: f64) -> Self {
        let Some([lo, hi]) = region.bounds() else {
            return Self {
                triangles: Vec::new(),
            };
        };
        let with_normals = mesh.normals.len() == mesh.positions.len();
        let triangles = mesh
            .triangles
            .iter()
            .filter_map(|tri| {
                let corners = tri.map(|v| mesh.positions[v as usize].map(f64::from));
                let bounds: [[f64; 3]; 2] = [
                    std::array::from_fn(|k| {
                        corners.iter().map(|c| c[k]).fold(f64::INFINITY, f64::min)
                    }),
                    std::array::from_fn(|k| {
                        corners
                            .iter()
                            .map(|c| c[k])
                            .fold(f64::NEG_INFINITY, f64::max)
                    }),
                ];
                let near = (0..3)
                    .all(|k| bounds[1][k] >= lo[k] - search && bounds[0][k] <= hi[k] + search);
                let (normal, _) = face(&corners).filter(|_| near)?;
                let normal = if with_normals && flipped(mesh, tri, normal) {
                    normal.map(|n| -n)
                } else {
                    normal
                };
                Some(Candidate {
                    corners,
                    bounds,
                    normal,
                })
            })
            .collect();
        Self { triangles }
    }

    /// Distance to the nearest candidate within `search` and its normal.
    fn nearest(&self, p: [f64; 3], search: f64) -> Option<(f64, [f64; 3])> {
        let mut best: Option<(f64, [f64; 3])> = None;
        for Candidate {
            corners,
            bounds: [lo, hi],
            normal,
        } in &self.triangles
        {
            let limit = best.map_or(search, |b| b.0);
            if (0..3).any(|k| p[k] < lo[k] - limit || p[k] > hi[k] + limit) {
                continue;
            }
            let d = point_triangle_distance(p, corners);
            if d <= limit {
                best = Some((d, *normal));
            }
        }
        best
    }
}

/// Euclidean distance from `p` to the triangle (its plane inside, else its edges).
fn point_triangle_distance(p: [f64; 3], [a, b, c]: &[[f64; 3]; 3]) -> f64 {
    if let Some((n, _)) = face(&[*a, *b, *c]) {
        let height = dot(sub(p, *a), n);
        let q: [f64; 3] = std::array::from_fn(|k| p[k] - height * n[k]);
        let inside = [(*a, *b), (*b, *c), (*c, *a)]
            .iter()
            .all(|(s, e)| dot(cross(sub(*e, *s), sub(q, *s)), n) >= 0.0);
        if inside {
            return height.abs();
        }
    }
    [(*a, *b), (*b, *c), (*c, *a)]
        .iter()
        .map(|(s, e)| point_segment_distance(p, *s, *e))
        .fold(f64::INFINITY, f64::min)
}

fn point_segment_distance(p: [f64; 3], s: [f64; 3], e: [f64; 3]) -> f64 {
    let d = sub(e, s);
    let length2 = dot(d, d);
    let t = if length2 > 0.0 {
        (dot(sub(p, s), d) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q: [f64; 3] = std::array::from_fn(|k| s[k] + t * d[k]);
    let r = sub(p, q);
    dot(r, r).sqrt()
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
