//! Small 3-D geometry: least-squares planes (principal axes of a point set) and
//! the volume of a convex hull (incremental hull).

use std::collections::HashSet;

use super::camera::{V3, cross, dot, norm, scale, sub};

/// Eigenvalues (ascending) and unit eigenvectors (columns of the returned rows:
/// `vecs[k]` is the k-th vector) of a symmetric 3×3 matrix, by Jacobi rotations.
pub fn sym_eigen3(mut a: [[f64; 3]; 3]) -> ([f64; 3], [V3; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..60 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off < 1e-30 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let sign = if theta >= 0.0 { 1.0 } else { -1.0 };
            let t = sign / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A ← JᵀAJ, V ← VJ with the rotation in the (p, q) plane.
            for row in &mut a {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
            a[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut idx = [0, 1, 2];
    idx.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let vals = idx.map(|i| a[i][i]);
    let vecs = idx.map(|i| [v[0][i], v[1][i], v[2][i]]);
    (vals, vecs)
}

/// A plane `n · x = d` with unit normal `n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub normal: V3,
    pub d: f64,
}

impl Plane {
    pub fn signed_distance(&self, p: V3) -> f64 {
        dot(self.normal, p) - self.d
    }
    /// `p` moved onto the plane along the normal.
    pub fn project(&self, p: V3) -> V3 {
        sub(p, scale(self.normal, self.signed_distance(p)))
    }
}

/// The least-squares plane through `pts` (the normal is the direction of least
/// spread); `None` for fewer than three points.
pub fn fit_plane(pts: &[V3]) -> Option<Plane> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let c = pts.iter().fold([0.0; 3], |a, p| super::camera::add(a, *p));
    let c = scale(c, 1.0 / n);
    let mut m = [[0.0; 3]; 3];
    for p in pts {
        let q = sub(*p, c);
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += q[i] * q[j];
            }
        }
    }
    let (_, vecs) = sym_eigen3(m);
    let normal = vecs[0];
    Some(Plane {
        normal,
        d: dot(normal, c),
    })
}

/// A plane fitted, then refitted without the points farther than three median
/// residuals (edges of other surfaces caught in the sample).
pub fn fit_plane_robust(pts: &[V3]) -> Option<Plane> {
    let first = fit_plane(pts)?;
    let mut r: Vec<f64> = pts
        .iter()
        .map(|p| first.signed_distance(*p).abs())
        .collect();
    let mut sorted = r.clone();
    sorted.sort_by(f64::total_cmp);
    let cut = 3.0 * sorted[sorted.len() / 2] + 1e-6;
    let kept: Vec<V3> = pts
        .iter()
        .zip(r.drain(..))
        .filter(|(_, r)| *r <= cut)
        .map(|(p, _)| *p)
        .collect();
    fit_plane(&kept).or(Some(first))
}

fn tetra6(a: V3, b: V3, c: V3, d: V3) -> f64 {
    dot(sub(b, a), cross(sub(c, a), sub(d, a)))
}

/// The volume of the convex hull of `pts` (m³ for metres); 0 when they are flat.
pub fn hull_volume(pts: &[V3]) -> f64 {
    if pts.len() < 4 {
        return 0.0;
    }
    let span = pts
        .iter()
        .map(|p| norm(sub(*p, pts[0])))
        .fold(0.0, f64::max);
    let eps = 1e-9 * span.max(1e-9);
    // Initial tetrahedron from extreme points.
    let i0 = (0..pts.len())
        .min_by(|&a, &b| pts[a][0].total_cmp(&pts[b][0]))
        .unwrap();
    let far = |key: &dyn Fn(V3) -> f64| {
        (0..pts.len())
            .max_by(|&a, &b| key(pts[a]).total_cmp(&key(pts[b])))
            .unwrap()
    };
    let i1 = far(&|p| norm(sub(p, pts[i0])));
    let (a, b) = (pts[i0], pts[i1]);
    let i2 = far(&|p| norm(cross(sub(b, a), sub(p, a))));
    let c = pts[i2];
    let i3 = far(&|p| tetra6(a, b, c, p).abs());
    if tetra6(a, b, c, pts[i3]).abs() <= eps * span * span {
        return 0.0;
    }
    let inner = scale(
        super::camera::add(super::camera::add(a, b), super::camera::add(c, pts[i3])),
        0.25,
    );
    let orient = |f: [usize; 3]| {
        if tetra6(pts[f[0]], pts[f[1]], pts[f[2]], inner) > 0.0 {
            [f[0], f[2], f[1]]
        } else {
            f
        }
    };
    let mut faces: Vec<[usize; 3]> = [[i0, i1, i2], [i0, i1, i3], [i0, i2, i3], [i1, i2, i3]]
        .map(orient)
        .to_vec();
    for (p, &pt) in pts.iter().enumerate() {
        if [i0, i1, i2, i3].contains(&p) {
            continue;
        }
        let visible: Vec<bool> = faces
            .iter()
            .map(|f| tetra6(pts[f[0]], pts[f[1]], pts[f[2]], pt) > eps * span * span)
            .collect();
        if !visible.iter().any(|&v| v) {
            continue;
        }
        let vis_edges: HashSet<(usize, usize)> = faces
            .iter()
            .zip(&visible)
            .filter(|(_, v)| **v)
            .flat_map(|(f, _)| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
            .collect();
        let mut next: Vec<[usize; 3]> = faces
            .iter()
            .zip(&visible)
            .filter(|(_, v)| !**v)
            .map(|(f, _)| *f)
            .collect();
        for &(u, v) in &vis_edges {
            if !vis_edges.contains(&(v, u)) {
                next.push([u, v, p]);
            }
        }
        faces = next;
    }
    faces
        .iter()
        .map(|f| -tetra6(pts[f[0]], pts[f[1]], pts[f[2]], inner) / 6.0)
        .sum::<f64>()
        .abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cube_has_unit_volume_and_a_tilted_plane_is_recovered() {
        let mut pts = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                for k in 0..5 {
                    pts.push([i as f64 / 4.0, j as f64 / 4.0, k as f64 / 4.0]);
                }
            }
        }
        assert!(
            (hull_volume(&pts) - 1.0).abs() < 1e-9,
            "{}",
            hull_volume(&pts)
        );
        let flat: Vec<V3> = pts.iter().map(|p| [p[0], p[1], 0.0]).collect();
        assert_eq!(hull_volume(&flat), 0.0);
        let tilted: Vec<V3> = pts.iter().map(|p| [p[0], p[1], 0.5 * p[0] + 2.0]).collect();
        let pl = fit_plane(&tilted).unwrap();
        let n = scale(pl.normal, pl.normal[2].signum());
        let want = scale([-0.5, 0.0, 1.0], 1.0 / 1.25f64.sqrt());
        assert!(norm(sub(n, want)) < 1e-9, "{n:?}");
    }
}
