//! Pinhole cameras in the internal OpenCV convention and the rays through their
//! pixels (pixel `(i, j)`'s ray goes through its centre `(i + 0.5, j + 0.5)`).

use twinvault_schema::camera::Matrix4;

use crate::vec3::{cross, dot, length};

/// A pinhole camera: intrinsics in pixels and a camera-to-world pose whose
/// rotation columns are the camera's right, down and forward axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: usize,
    pub height: usize,
    pub c2w: Matrix4,
}

/// A ray `origin + t · dir` with a unit direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: [f32; 3],
    pub dir: [f32; 3],
}

impl PinholeCamera {
    pub fn centre(&self) -> [f64; 3] {
        [self.c2w[0][3], self.c2w[1][3], self.c2w[2][3]]
    }

    /// The ray through the centre of pixel `(i, j)` (column, row).
    pub fn ray(&self, i: usize, j: usize) -> Ray {
        self.ray_at(i as f64 + 0.5, j as f64 + 0.5)
    }

    /// The ray through image point `(u, v)` in pixel units.
    pub fn ray_at(&self, u: f64, v: f64) -> Ray {
        let d = [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0];
        let m = &self.c2w;
        let mut w = [0.0f64; 3];
        for (r, out) in w.iter_mut().enumerate() {
            *out = m[r][0] * d[0] + m[r][1] * d[1] + m[r][2] * d[2];
        }
        let n = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        let c = self.centre();
        Ray {
            origin: [c[0] as f32, c[1] as f32, c[2] as f32],
            dir: [(w[0] / n) as f32, (w[1] / n) as f32, (w[2] / n) as f32],
        }
    }

    /// z-depth per metre along `ray` (its cosine with the forward axis):
    /// a distance along a pixel's ray times this is the depth a depth map holds.
    pub fn depth_cosine(&self, ray: &Ray) -> f64 {
        let f = self.forward();
        (0..3).map(|k| f64::from(ray.dir[k]) * f[k]).sum()
    }

    /// The camera's forward axis in the world.
    pub fn forward(&self) -> [f64; 3] {
        [self.c2w[0][2], self.c2w[1][2], self.c2w[2][2]]
    }

    /// Projects a world point to `(u, v, z)`: pixel coordinates and depth along
    /// the forward axis; `None` behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64, f64)> {
        let c = self.centre();
        let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        let m = &self.c2w;
        // The rotation's transpose takes world offsets into camera axes.
        let cam = [0, 1, 2].map(|k| m[0][k] * d[0] + m[1][k] * d[1] + m[2][k] * d[2]);
        (cam[2] > 1e-9).then(|| {
            (
                self.fx * cam[0] / cam[2] + self.cx,
                self.fy * cam[1] / cam[2] + self.cy,
                cam[2],
            )
        })
    }

    /// The pixel a world point falls in (row-major index) and its z-depth;
    /// `None` behind the camera or outside the image.
    pub fn pixel_of(&self, p: [f64; 3]) -> Option<(usize, f64)> {
        let (u, v, z) = self.project(p)?;
        ((0.0..self.width as f64).contains(&u) && (0.0..self.height as f64).contains(&v))
            .then(|| (v as usize * self.width + u as usize, z))
    }
}

/// A camera between `a` and `b` (`u` = 0 is `a`, 1 is `b`): its centre on
/// the segment between theirs, its forward and down axes blended and made
/// orthonormal again, `a`'s intrinsics. The unseen viewpoints that RegNeRF
/// regularises lie here, where novel views of a route are asked for.
pub fn camera_between(a: &PinholeCamera, b: &PinholeCamera, u: f64) -> PinholeCamera {
    let axis = |c: &PinholeCamera, k: usize| [c.c2w[0][k], c.c2w[1][k], c.c2w[2][k]];
    let lerp = |p: [f64; 3], q: [f64; 3]| [0, 1, 2].map(|i| p[i] + u * (q[i] - p[i]));
    let unit = |v: [f64; 3]| {
        let n = length(v).max(1e-12);
        v.map(|x| x / n)
    };
    let forward = unit(lerp(axis(a, 2), axis(b, 2)));
    let down = lerp(axis(a, 1), axis(b, 1));
    let along = dot(down, forward);
    let down = unit([0, 1, 2].map(|i| down[i] - along * forward[i]));
    // Right = down × forward keeps the frame right-handed (OpenCV axes).
    let right = cross(down, forward);
    let centre = lerp(a.centre(), b.centre());
    let mut c2w = a.c2w;
    for r in 0..3 {
        c2w[r] = [right[r], down[r], forward[r], centre[r]];
    }
    PinholeCamera { c2w, ..*a }
}

/// A test camera at `centre` looking along +y (image right +x, down −z),
/// principal point at the image centre.
#[cfg(test)]
pub(crate) fn facing_y(centre: [f64; 3], focal: f64, width: usize, height: usize) -> PinholeCamera {
    let mut c2w = [[0.0; 4]; 4];
    for k in 0..3 {
        c2w[k] = [
            [1.0, 0.0, 0.0][k],
            [0.0, 0.0, -1.0][k],
            [0.0, 1.0, 0.0][k],
            centre[k],
        ];
    }
    c2w[3][3] = 1.0;
    PinholeCamera {
        fx: focal,
        fy: focal,
        cx: width as f64 / 2.0,
        cy: height as f64 / 2.0,
        width,
        height,
        c2w,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn identity_camera() -> PinholeCamera {
        let mut c2w = [[0.0; 4]; 4];
        for (k, row) in c2w.iter_mut().enumerate() {
            row[k] = 1.0;
        }
        c2w[0][3] = 1.0;
        PinholeCamera {
            fx: 100.0,
            fy: 100.0,
            cx: 50.0,
            cy: 40.0,
            width: 100,
            height: 80,
            c2w,
        }
    }

    #[test]
    fn a_camera_between_two_starts_and_ends_at_them_and_stays_a_rotation() {
        let a = facing_y([0.0, 0.0, 1.0], 100.0, 40, 30);
        let mut b = identity_camera();
        b.c2w[0][3] = 4.0;
        for (u, want) in [(0.0, a.c2w), (1.0, b.c2w)] {
            let c = camera_between(&a, &b, u);
            for (row, want_row) in c.c2w.iter().zip(want).take(3) {
                for (x, y) in row.iter().zip(want_row) {
                    assert!((x - y).abs() < 1e-9, "u {u}: {:?}", c.c2w);
                }
            }
        }
        let mid = camera_between(&a, &b, 0.5);
        assert_eq!(mid.centre(), [2.0, 0.0, 0.5]);
        let col = |k: usize| [0, 1, 2].map(|r| mid.c2w[r][k]);
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            assert!(dot(col(i), col(j)).abs() < 1e-9);
        }
        for k in 0..3 {
            assert!((dot(col(k), col(k)) - 1.0).abs() < 1e-9);
        }
        // Right-handed: right × down = forward.
        let (r, d, f) = (col(0), col(1), col(2));
        assert!(dot(cross(r, d), f) > 0.999);
    }

    #[test]
    fn the_ray_of_a_pixel_projects_back_onto_that_pixel() {
        let cam = identity_camera();
        let r = cam.ray(12, 70);
        let p = [
            f64::from(r.origin[0] + 3.0 * r.dir[0]),
            f64::from(r.origin[1] + 3.0 * r.dir[1]),
            f64::from(r.origin[2] + 3.0 * r.dir[2]),
        ];
        let (u, v, _) = cam.project(p).unwrap();
        assert!(
            (u - 12.5).abs() < 1e-4 && (v - 70.5).abs() < 1e-4,
            "{u} {v}"
        );
        assert!(cam.project([1.0, 0.0, -1.0]).is_none());
    }
}
