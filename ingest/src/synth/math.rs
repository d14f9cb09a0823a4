//! Small 3-vector and rotation helpers for the synthetic scenes: `f64`, metres,
//! world frame right-handed with +Z up. Kept local (instead of pulling in
//! nalgebra) because the ray caster needs only a handful of operations and they
//! inline better as plain `Copy` structs.

use std::ops::{Add, Mul, Neg, Sub};

/// A point or direction in world (or camera) coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct V3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// Shorthand constructor.
pub const fn v3(x: f64, y: f64, z: f64) -> V3 {
    V3 { x, y, z }
}

impl V3 {
    /// The unit vector of axis `k` (0 = X, 1 = Y, 2 = Z).
    pub fn unit(k: usize) -> V3 {
        V3::default().with(k, 1.0)
    }

    pub fn dot(self, o: V3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    pub fn cross(self, o: V3) -> V3 {
        v3(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }

    pub fn len(self) -> f64 {
        self.dot(self).sqrt()
    }

    /// The vector scaled to unit length (unchanged when it is zero).
    pub fn norm(self) -> V3 {
        let l = self.len();
        if l > 0.0 { self * (1.0 / l) } else { self }
    }

    /// Component `k` (0 = X, 1 = Y, 2 = Z).
    pub fn get(self, k: usize) -> f64 {
        match k {
            0 => self.x,
            1 => self.y,
            _ => self.z,
        }
    }

    /// A copy with component `k` replaced by `value`.
    pub fn with(mut self, k: usize, value: f64) -> V3 {
        match k {
            0 => self.x = value,
            1 => self.y = value,
            _ => self.z = value,
        }
        self
    }

    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
}

impl Add for V3 {
    type Output = V3;
    fn add(self, o: V3) -> V3 {
        v3(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl Sub for V3 {
    type Output = V3;
    fn sub(self, o: V3) -> V3 {
        v3(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl Mul<f64> for V3 {
    type Output = V3;
    fn mul(self, s: f64) -> V3 {
        v3(self.x * s, self.y * s, self.z * s)
    }
}

impl Neg for V3 {
    type Output = V3;
    fn neg(self) -> V3 {
        v3(-self.x, -self.y, -self.z)
    }
}

/// A 3×3 matrix, rows first.
pub type M3 = [[f64; 3]; 3];

/// The rotation by `angle` radians about `axis` (Rodrigues' formula).
pub fn axis_angle(axis: V3, angle: f64) -> M3 {
    let a = axis.norm();
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    [
        [
            c + a.x * a.x * t,
            a.x * a.y * t - a.z * s,
            a.x * a.z * t + a.y * s,
        ],
        [
            a.y * a.x * t + a.z * s,
            c + a.y * a.y * t,
            a.y * a.z * t - a.x * s,
        ],
        [
            a.z * a.x * t - a.y * s,
            a.z * a.y * t + a.x * s,
            c + a.z * a.z * t,
        ],
    ]
}

pub fn mat_mul(a: &M3, b: &M3) -> M3 {
    std::array::from_fn(|r| std::array::from_fn(|c| (0..3).map(|k| a[r][k] * b[k][c]).sum()))
}

pub fn mat_vec(m: &M3, v: V3) -> V3 {
    v3(
        m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
        m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
        m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z,
    )
}

#[cfg(test)]
pub fn transpose(m: &M3) -> M3 {
    std::array::from_fn(|r| std::array::from_fn(|c| m[c][r]))
}

/// The angle (radians) of rotation `m`, from its trace.
#[cfg(test)]
pub fn rotation_angle(m: &M3) -> f64 {
    let tr = m[0][0] + m[1][1] + m[2][2];
    ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rodrigues_rotates_and_reports_its_angle() {
        let r = axis_angle(v3(0.0, 0.0, 1.0), std::f64::consts::FRAC_PI_2);
        let x = mat_vec(&r, v3(1.0, 0.0, 0.0));
        assert!((x - v3(0.0, 1.0, 0.0)).len() < 1e-12);
        assert!((rotation_angle(&r) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let back = mat_mul(&transpose(&r), &r);
        assert!(rotation_angle(&back) < 1e-7);
    }
}
