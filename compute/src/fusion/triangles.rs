//! Triangles near a region, bucketed for closest-point and cover queries: the
//! parent triangles a fusion keeps (where the patch must stop, what its border
//! snaps onto) and the surface the patch replaces (where the patch may be).

use std::collections::HashMap;

use twinvault_schema::Mesh;

use super::points::{face, flipped, sub};
use super::region::Region;
use crate::vec3::{cross, dot, length};

/// A triangle spanning more buckets than this goes to a list every query scans.
const MAX_BUCKETS_PER_TRIANGLE: i64 = 512;

struct Indexed {
    corners: [[f64; 3]; 3],
    /// Axis-aligned min/max, to skip far triangles cheaply.
    bounds: [[f64; 3]; 2],
    /// Unit normal, oriented like the mesh's vertex normals.
    normal: [f64; 3],
}

/// The closest indexed surface point to a query.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Closest {
    pub(crate) distance: f64,
    pub(crate) point: [f64; 3],
    pub(crate) normal: [f64; 3],
}

/// Triangles whose box comes within `reach` of the region's box, in buckets of
/// edge `reach`; queries look at most `reach` away.
pub(crate) struct TriangleIndex {
    triangles: Vec<Indexed>,
    reach: f64,
    buckets: HashMap<[i64; 3], Vec<u32>>,
    large: Vec<u32>,
}

impl TriangleIndex {
    pub(crate) fn near(mesh: &Mesh, region: &Region, reach: f64) -> Self {
        let mut surface = Self {
            triangles: Vec::new(),
            reach,
            buckets: HashMap::new(),
            large: Vec::new(),
        };
        let Some([lo, hi]) = region.bounds() else {
            return surface;
        };
        let with_normals = mesh.normals.len() == mesh.positions.len();
        for tri in &mesh.triangles {
            let corners = tri.map(|v| mesh.positions[v as usize].map(f64::from));
            let bounds = box_of(&corners);
            let near =
                (0..3).all(|k| bounds[1][k] >= lo[k] - reach && bounds[0][k] <= hi[k] + reach);
            let Some((normal, _)) = face(&corners).filter(|_| near) else {
                continue;
            };
            let normal = if with_normals && flipped(mesh, tri, normal) {
                normal.map(|n| -n)
            } else {
                normal
            };
            let id = surface.triangles.len() as u32;
            let [from, to] = bounds.map(|b| surface.bucket(b));
            let count: i64 = (0..3).map(|k| to[k] - from[k] + 1).product();
            if count > MAX_BUCKETS_PER_TRIANGLE {
                surface.large.push(id);
            } else {
                for x in from[0]..=to[0] {
                    for y in from[1]..=to[1] {
                        for z in from[2]..=to[2] {
                            surface.buckets.entry([x, y, z]).or_default().push(id);
                        }
                    }
                }
            }
            surface.triangles.push(Indexed {
                corners,
                bounds,
                normal,
            });
        }
        surface
    }

    fn bucket(&self, p: [f64; 3]) -> [i64; 3] {
        p.map(|v| (v / self.reach).floor() as i64)
    }

    /// Triangles whose box may lie within `reach` of `p`, each once, in id order.
    fn around(&self, p: [f64; 3]) -> Vec<u32> {
        let [from, to] =
            [p.map(|v| v - self.reach), p.map(|v| v + self.reach)].map(|b| self.bucket(b));
        let mut ids = self.large.clone();
        for x in from[0]..=to[0] {
            for y in from[1]..=to[1] {
                for z in from[2]..=to[2] {
                    ids.extend(self.buckets.get(&[x, y, z]).into_iter().flatten());
                }
            }
        }
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// The closest point within `limit` (at most the reach); ties go to the
    /// lowest triangle, so answers are reproducible.
    pub(crate) fn closest(&self, p: [f64; 3], limit: f64) -> Option<Closest> {
        let mut best: Option<Closest> = None;
        for id in self.around(p) {
            let t = &self.triangles[id as usize];
            let bound = best.map_or(limit.min(self.reach), |b| b.distance);
            if (0..3).any(|k| p[k] < t.bounds[0][k] - bound || p[k] > t.bounds[1][k] + bound) {
                continue;
            }
            let point = closest_on_triangle(p, &t.corners);
            let distance = length(sub(p, point));
            if distance <= bound && best.is_none_or(|b| distance < b.distance) {
                best = Some(Closest {
                    distance,
                    point,
                    normal: t.normal,
                });
            }
        }
        best
    }

    /// Whether `p` lies within `height` of a triangle's plane and projects inside it
    /// by more than `inside_by` (negative: that far outside still counts).
    pub(crate) fn covers(&self, p: [f64; 3], height: f64, inside_by: f64) -> bool {
        self.around(p).into_iter().any(|id| {
            let t = &self.triangles[id as usize];
            let [a, b, c] = t.corners;
            let Some((n, _)) = face(&t.corners) else {
                return false;
            };
            let h = dot(sub(p, a), n);
            let q: [f64; 3] = std::array::from_fn(|k| p[k] - h * n[k]);
            h.abs() <= height
                && [(a, b), (b, c), (c, a)].iter().all(|(s, e)| {
                    let edge = sub(*e, *s);
                    dot(cross(edge, sub(q, *s)), n) > inside_by * length(edge)
                })
        })
    }
}

fn box_of(corners: &[[f64; 3]; 3]) -> [[f64; 3]; 2] {
    [
        std::array::from_fn(|k| corners.iter().map(|c| c[k]).fold(f64::INFINITY, f64::min)),
        std::array::from_fn(|k| {
            corners
                .iter()
                .map(|c| c[k])
                .fold(f64::NEG_INFINITY, f64::max)
        }),
    ]
}

/// The point of triangle `[a, b, c]` closest to `p`: its projection when that falls
/// inside, else the closest point of the nearest edge.
pub(crate) fn closest_on_triangle(p: [f64; 3], [a, b, c]: &[[f64; 3]; 3]) -> [f64; 3] {
    if let Some((n, _)) = face(&[*a, *b, *c]) {
        let h = dot(sub(p, *a), n);
        let q: [f64; 3] = std::array::from_fn(|k| p[k] - h * n[k]);
        let inside = [(*a, *b), (*b, *c), (*c, *a)]
            .iter()
            .all(|(s, e)| dot(cross(sub(*e, *s), sub(q, *s)), n) >= 0.0);
        if inside {
            return q;
        }
    }
    [(*a, *b), (*b, *c), (*c, *a)]
        .iter()
        .map(|(s, e)| closest_on_segment(p, *s, *e))
        .min_by(|x, y| length(sub(p, *x)).total_cmp(&length(sub(p, *y))))
        .unwrap_or(*a)
}

fn closest_on_segment(p: [f64; 3], s: [f64; 3], e: [f64; 3]) -> [f64; 3] {
    let d = sub(e, s);
    let length2 = dot(d, d);
    let t = if length2 > 0.0 {
        (dot(sub(p, s), d) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    std::array::from_fn(|k| s[k] + t * d[k])
}
