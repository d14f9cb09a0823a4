//! The camera and the per-pixel world coordinates a mask is lifted with.
//! Poses are camera-to-world with OpenCV axes (+X right, +Y down, +Z forward),
//! as `twinvault_schema::camera` fixes; pixel `(i, j)`'s ray passes through
//! `(i + 0.5, j + 0.5)`.

use twinvault_schema::camera::Matrix4;
use twinvault_schema::record::Intrinsics;

use crate::{Error, Result};

/// A pinhole camera without distortion.
#[derive(Clone, Debug, PartialEq)]
pub struct PinholeCamera {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Camera-to-world, OpenCV axes, rows first.
    pub c2w: Matrix4,
}

pub type V3 = [f64; 3];

pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

impl PinholeCamera {
    /// The camera of stored or ingested intrinsics `k` at pose `c2w`.
    pub fn from_intrinsics(k: &Intrinsics, c2w: Matrix4) -> Self {
        Self {
            width: k.width,
            height: k.height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            c2w,
        }
    }

    /// The optical centre in world coordinates.
    pub fn centre(&self) -> V3 {
        [self.c2w[0][3], self.c2w[1][3], self.c2w[2][3]]
    }

    /// The world direction (not unit: its camera-frame z is 1) through image point `(u, v)`.
    pub fn ray(&self, u: f64, v: f64) -> V3 {
        let c = [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0];
        let r = &self.c2w;
        std::array::from_fn(|k| r[k][0] * c[0] + r[k][1] * c[1] + r[k][2] * c[2])
    }

    /// The world point at z-depth `z` on pixel `(i, j)`'s ray.
    pub fn back_project(&self, i: usize, j: usize, z: f64) -> V3 {
        add(
            self.centre(),
            scale(self.ray(i as f64 + 0.5, j as f64 + 0.5), z),
        )
    }
}

/// Per-pixel world coordinates (an `H × W × 3` map) and which pixels hold one.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldMap {
    pub width: usize,
    pub height: usize,
    /// Rows first; meaningless where `valid` is false.
    pub points: Vec<V3>,
    pub valid: Vec<bool>,
}

impl WorldMap {
    /// Back-projects a z-depth image (metres along the viewing axis, 0 or not
    /// finite = no surface) through `cam`.
    pub fn from_depth(depth: &[f32], cam: &PinholeCamera) -> Result<Self> {
        let (w, h) = (cam.width as usize, cam.height as usize);
        if depth.len() != w * h {
            return Err(Error::invalid(
                "depth",
                "shape",
                format!("{} values for a {w}×{h} camera", depth.len()),
            ));
        }
        let valid: Vec<bool> = depth.iter().map(|d| d.is_finite() && *d > 0.0).collect();
        let points = (0..w * h)
            .map(|p| {
                if valid[p] {
                    cam.back_project(p % w, p / w, f64::from(depth[p]))
                } else {
                    [0.0; 3]
                }
            })
            .collect();
        Ok(WorldMap {
            width: w,
            height: h,
            points,
            valid,
        })
    }

    pub fn at(&self, x: usize, y: usize) -> Option<V3> {
        let p = y * self.width + x;
        self.valid[p].then(|| self.points[p])
    }

    /// The world step to the neighbouring pixel along x (`axis` 0) or y (1):
    /// the forward or backward difference, whichever is shorter, so a depth
    /// edge on one side does not inflate it.
    pub fn step(&self, x: usize, y: usize, axis: usize) -> Option<V3> {
        let here = self.at(x, y)?;
        let mut best: Option<V3> = None;
        for d in [-1isize, 1] {
            let (nx, ny) = if axis == 0 {
                (x as isize + d, y as isize)
            } else {
                (x as isize, y as isize + d)
            };
            if nx < 0 || ny < 0 || nx >= self.width as isize || ny >= self.height as isize {
                continue;
            }
            if let Some(q) = self.at(nx as usize, ny as usize) {
                let s = scale(sub(q, here), d as f64);
                if best.is_none_or(|b| norm(s) < norm(b)) {
                    best = Some(s);
                }
            }
        }
        best
    }

    /// The surface area (m²) one pixel covers, and its linear size (m).
    pub fn footprint(&self, x: usize, y: usize) -> Option<(f64, f64)> {
        let (du, dv) = (self.step(x, y, 0)?, self.step(x, y, 1)?);
        let area = norm(cross(du, dv));
        Some((area, area.sqrt()))
    }
}
