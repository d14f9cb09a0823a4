//! The solve grid of [`screened_poisson`](super::screened_poisson): trilinear and
//! quadratic B-spline weights of a point, the splatted normals' divergence and the
//! screening blocks.

use std::collections::BTreeMap;

use super::OrientedPoint;

/// A usable point: world position, unit normal and the area it stands for.
pub(crate) struct Sample {
    pub(crate) position: [f64; 3],
    pub(crate) normal: [f64; 3],
    /// Surface area the point stands for, m².
    pub(crate) weight: f64,
}

impl Sample {
    /// `None` for a point outside `lo..=hi`, non-finite, without area or normal.
    pub(crate) fn of(p: &OrientedPoint, lo: [f64; 3], hi: [f64; 3]) -> Option<Self> {
        let position = p.position.map(f64::from);
        let normal = p.normal.map(f64::from);
        let norm = normal.iter().map(|n| n * n).sum::<f64>().sqrt();
        let weight = f64::from(p.area);
        let inside = (0..3).all(|k| position[k] >= lo[k] && position[k] <= hi[k]);
        (inside && norm.is_finite() && norm > 0.0 && weight.is_finite() && weight > 0.0).then(
            || Self {
                position,
                normal: normal.map(|n| n / norm),
                weight,
            },
        )
    }
}

/// The solve grid: node `(i, j, k)` at `origin + (i, j, k) · h`.
pub(crate) struct Lattice {
    pub(crate) origin: [f64; 3],
    pub(crate) h: f64,
    pub(crate) dims: [usize; 3],
}

impl Lattice {
    fn index(&self, i: [usize; 3]) -> usize {
        (i[2] * self.dims[1] + i[1]) * self.dims[0] + i[0]
    }

    /// The eight nodes around `p` with trilinear weights, on the lattice shifted by
    /// `shift` nodes (½ along an axis for a staggered field) whose last node on a
    /// shifted axis is dropped.
    pub(crate) fn corners(&self, p: [f64; 3], shift: [f64; 3]) -> [(usize, f64); 8] {
        let mut base = [0usize; 3];
        let mut frac = [0.0f64; 3];
        for k in 0..3 {
            let last = self.dims[k] - 1 - usize::from(shift[k] > 0.0);
            let u = (p[k] - self.origin[k]) / self.h - shift[k];
            let cell = u.floor().clamp(0.0, (last - 1) as f64);
            base[k] = cell as usize;
            frac[k] = (u - cell).clamp(0.0, 1.0);
        }
        std::array::from_fn(|c| {
            let bit = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
            let weight: f64 = (0..3)
                .map(|k| if bit[k] == 1 { frac[k] } else { 1.0 - frac[k] })
                .product();
            (
                self.index(std::array::from_fn(|k| base[k] + bit[k])),
                weight,
            )
        })
    }

    /// The 27 nodes around `p` with quadratic B-spline weights, on the lattice
    /// shifted as in [`Self::corners`], indices clamped to it. A kernel three nodes
    /// wide makes χ smooth enough across the surface for marching cubes to place
    /// vertices (linear interpolation) and facets accurately.
    fn spline(&self, p: [f64; 3], shift: [f64; 3]) -> [(usize, f64); 27] {
        let mut centre = [0i64; 3];
        let mut weights = [[0.0f64; 3]; 3];
        for k in 0..3 {
            let u = (p[k] - self.origin[k]) / self.h - shift[k];
            let nearest = u.round();
            let t = u - nearest;
            centre[k] = nearest as i64;
            weights[k] = [
                0.5 * (0.5 - t).powi(2),
                0.75 - t * t,
                0.5 * (0.5 + t).powi(2),
            ];
        }
        std::array::from_fn(|c| {
            let offset = [c % 3, (c / 3) % 3, c / 9];
            let node: [usize; 3] = std::array::from_fn(|k| {
                let last = self.dims[k] - 1 - usize::from(shift[k] > 0.0);
                (centre[k] + offset[k] as i64 - 1).clamp(0, last as i64) as usize
            });
            let weight = (0..3).map(|k| weights[k][offset[k]]).product();
            (self.index(node), weight)
        })
    }

    /// The right-hand side `∇·V` at the nodes, where `V` holds each point's normal times its area in
    /// voxel units, splatted onto the edge midpoints of its axis (a staggered grid,
    /// so the difference operator and its adjoint match exactly).
    pub(crate) fn divergence(&self, points: &[Sample]) -> Vec<f32> {
        let n = self.dims.iter().product();
        let mut rhs = vec![0.0f64; n];
        let stride = [1, self.dims[0], self.dims[0] * self.dims[1]];
        for axis in 0..3 {
            let mut shift = [0.0; 3];
            shift[axis] = 0.5;
            // Edge (node, node + e_axis) is stored at the lower node.
            let mut edges = vec![0.0f64; n];
            for p in points {
                let flux = p.weight / (self.h * self.h);
                for (node, t) in self.spline(p.position, shift) {
                    edges[node] += flux * p.normal[axis] * t;
                }
            }
            // χ falls along the normal (target ∂χ = −V): the adjoint of the edge
            // difference puts +V on an edge's lower node and −V on its upper one.
            for (node, &v) in edges.iter().enumerate() {
                if v != 0.0 {
                    rhs[node] += v;
                    rhs[node + stride[axis]] -= v;
                }
            }
        }
        rhs.into_iter().map(|v| v as f32).collect()
    }

    /// `α · Σ area · T Tᵀ` per grid cell, `T` the point's trilinear weights, in
    /// voxel units (so α weighs ∫χ² dA against ∫|∇χ − V|² dV independently of h).
    pub(crate) fn screening(&self, points: &[Sample], alpha: f32) -> Vec<(usize, [f32; 64])> {
        if alpha <= 0.0 {
            return Vec::new();
        }
        let mut cells: BTreeMap<usize, [f64; 64]> = BTreeMap::new();
        for p in points {
            let corners = self.corners(p.position, [0.0; 3]);
            let weight = f64::from(alpha) * p.weight / (self.h * self.h);
            let block = cells.entry(corners[0].0).or_insert([0.0; 64]);
            for (a, &(_, ta)) in corners.iter().enumerate() {
                for (b, &(_, tb)) in corners.iter().enumerate() {
                    block[a * 8 + b] += weight * ta * tb;
                }
            }
        }
        cells
            .into_iter()
            .map(|(base, block)| (base, block.map(|v| v as f32)))
            .collect()
    }
}
