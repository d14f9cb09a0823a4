//! Oriented point samples of a triangle mesh, evenly spaced and area-weighted, as
//! the input of [`screened_poisson`](super::screened_poisson).

use rayon::prelude::*;
use twinvault_schema::Mesh;

use super::OrientedPoint;

/// No triangle is cut into more than this many parts per edge (this squared samples).
const MAX_SPLITS: usize = 512;

/// Samples `mesh`: each triangle whose bounding box meets `reach` (world min/max)
/// is cut into `k²` congruent sub-triangles, `k = ⌈longest edge / spacing⌉`, and
/// gives one point at each sub-triangle's centroid with the face normal and the
/// sub-triangle's area; `keep` then picks points by position. Face normals follow
/// the winding, flipped where the mesh's vertex normals say the winding is
/// reversed. Degenerate triangles and out-of-range indices give nothing. Points come
/// in triangle order, so the same input gives the same points.
pub fn mesh_samples(
    mesh: &Mesh,
    spacing: f64,
    reach: [[f64; 3]; 2],
    keep: impl Fn([f64; 3]) -> bool + Sync,
) -> Vec<OrientedPoint> {
    if spacing.is_nan() || spacing <= 0.0 {
        return Vec::new();
    }
    let with_normals = mesh.normals.len() == mesh.positions.len();
    let per_triangle: Vec<Vec<OrientedPoint>> = mesh
        .triangles
        .par_iter()
        .map(|tri| {
            let Some(corners) = corners(mesh, tri) else {
                return Vec::new();
            };
            let meets = (0..3).all(|k| {
                let lo = corners.iter().map(|c| c[k]).fold(f64::INFINITY, f64::min);
                let hi = corners
                    .iter()
                    .map(|c| c[k])
                    .fold(f64::NEG_INFINITY, f64::max);
                hi >= reach[0][k] && lo <= reach[1][k]
            });
            if !meets {
                return Vec::new();
            }
            let Some((normal, area)) = face(&corners) else {
                return Vec::new();
            };
            let normal = if with_normals && flipped(mesh, tri, normal) {
                normal.map(|n| -n)
            } else {
                normal
            };
            let k = splits(&corners, spacing);
            let part = (area / (k * k) as f64) as f32;
            sub_centroids(&corners, k)
                .filter(|p| keep(*p))
                .map(|p| OrientedPoint {
                    position: p.map(|v| v as f32),
                    normal: normal.map(|v| v as f32),
                    area: part,
                })
                .collect::<Vec<_>>()
        })
        .collect();
    per_triangle.into_iter().flatten().collect()
}

/// Parts per edge: enough that no sub-triangle edge exceeds `spacing`.
fn splits(corners: &[[f64; 3]; 3], spacing: f64) -> usize {
    let longest = (0..3)
        .map(|e| distance(corners[e], corners[(e + 1) % 3]))
        .fold(0.0, f64::max);
    ((longest / spacing).ceil() as usize).clamp(1, MAX_SPLITS)
}

/// Centroids of the `k²` sub-triangles, in a fixed order.
fn sub_centroids(corners: &[[f64; 3]; 3], k: usize) -> impl Iterator<Item = [f64; 3]> + '_ {
    let inv = 1.0 / k as f64;
    let at = move |s: f64, t: f64| -> [f64; 3] {
        std::array::from_fn(|a| {
            corners[0][a]
                + s * (corners[1][a] - corners[0][a])
                + t * (corners[2][a] - corners[0][a])
        })
    };
    (0..k).flat_map(move |i| {
        (0..k - i).flat_map(move |j| {
            let (s, t) = (i as f64 * inv, j as f64 * inv);
            // The upward sub-triangle at (i, j), and the downward one beside it.
            let up = Some(at(s + inv / 3.0, t + inv / 3.0));
            let down = (i + j + 1 < k).then(|| at(s + 2.0 * inv / 3.0, t + 2.0 * inv / 3.0));
            up.into_iter().chain(down)
        })
    })
}

fn corners(mesh: &Mesh, tri: &[u32; 3]) -> Option<[[f64; 3]; 3]> {
    let mut out = [[0.0; 3]; 3];
    for (slot, &v) in out.iter_mut().zip(tri) {
        *slot = mesh.positions.get(v as usize)?.map(f64::from);
    }
    out.iter().flatten().all(|c| c.is_finite()).then_some(out)
}

/// Unit normal by the winding (counter-clockwise seen from its side) and area.
pub(crate) fn face(corners: &[[f64; 3]; 3]) -> Option<([f64; 3], f64)> {
    let u = sub(corners[1], corners[0]);
    let v = sub(corners[2], corners[0]);
    let cross = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let norm = cross.iter().map(|c| c * c).sum::<f64>().sqrt();
    (norm > 0.0 && norm.is_finite()).then(|| (cross.map(|c| c / norm), 0.5 * norm))
}

/// Whether the vertex normals point against the winding's normal.
pub(crate) fn flipped(mesh: &Mesh, tri: &[u32; 3], normal: [f64; 3]) -> bool {
    let along: f64 = tri
        .iter()
        .filter_map(|&v| mesh.normals.get(v as usize))
        .map(|n| (0..3).map(|k| f64::from(n[k]) * normal[k]).sum::<f64>())
        .sum();
    along < 0.0
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    sub(a, b).iter().map(|d| d * d).sum::<f64>().sqrt()
}
