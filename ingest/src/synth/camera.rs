//! Cameras: pinhole intrinsics, poses in the internal OpenCV convention (+X
//! right, +Y down, +Z forward, camera-to-world), the planned shots of a scene,
//! the per-epoch re-flight jitter and the GPS/IMU-like prior perturbation.
//!
//! Pixel `(i, j)` is the square `[i, i+1) × [j, j+1)`; its ray goes through its
//! centre `(i + 0.5, j + 0.5)`, the nerfstudio convention, so `cx = w/2` is the
//! image centre.

use twinvault_schema::camera::Matrix4;

use super::math::{M3, V3, axis_angle, mat_mul, mat_vec, v3};
use super::rng::{Rng, tag};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub w: u32,
    pub h: u32,
}

impl Intrinsics {
    /// Square pixels and a centred principal point for a horizontal field of view.
    pub fn from_hfov(w: u32, h: u32, hfov_deg: f64) -> Self {
        let fx = f64::from(w) / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
        Self {
            fx,
            fy: fx,
            cx: f64::from(w) / 2.0,
            cy: f64::from(h) / 2.0,
            w,
            h,
        }
    }
}

/// A camera-to-world pose: `rot` has the camera's right, down and forward axes
/// as its columns; `centre` is the optical centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub rot: M3,
    pub centre: V3,
}

impl Camera {
    /// Looks from `pos` at `target`, keeping `up` (world) up in the image.
    pub fn look_at(pos: V3, target: V3, up: V3) -> Self {
        let fwd = (target - pos).norm();
        let right = fwd.cross(up).norm();
        let down = fwd.cross(right);
        Self {
            rot: [
                [right.x, down.x, fwd.x],
                [right.y, down.y, fwd.y],
                [right.z, down.z, fwd.z],
            ],
            centre: pos,
        }
    }

    pub fn forward(&self) -> V3 {
        v3(self.rot[0][2], self.rot[1][2], self.rot[2][2])
    }

    /// The unit world direction through image point `(px, py)` (pixel units).
    pub fn ray(&self, k: &Intrinsics, px: f64, py: f64) -> V3 {
        mat_vec(&self.rot, v3((px - k.cx) / k.fx, (py - k.cy) / k.fy, 1.0)).norm()
    }

    /// The 4×4 camera-to-world matrix, OpenCV axes, rows first.
    pub fn c2w(&self) -> Matrix4 {
        let r = &self.rot;
        let c = self.centre;
        [
            [r[0][0], r[0][1], r[0][2], c.x],
            [r[1][0], r[1][1], r[1][2], c.y],
            [r[2][0], r[2][1], r[2][2], c.z],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// The pose moved by `dt` and turned by `drot` (a world-frame rotation about
    /// the camera's own centre).
    pub fn perturbed(&self, dt: V3, drot: &M3) -> Self {
        Self {
            rot: mat_mul(drot, &self.rot),
            centre: self.centre + dt,
        }
    }
}

/// Why a frame exists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShotKind {
    Route,
    /// A close-up aimed at the defect site with this instance id.
    Closeup(u16),
}

/// A planned viewpoint, the same in every epoch before jitter.
#[derive(Clone, Debug)]
pub struct Shot {
    pub kind: ShotKind,
    pub pos: V3,
    pub target: V3,
    pub up: V3,
}

/// A defect site that close-ups are aimed at: where it is, which way its
/// surface faces, and a surface tangent to offset close-ups along.
#[derive(Clone, Copy, Debug)]
pub struct Site {
    pub id: u16,
    pub point: V3,
    pub normal: V3,
    pub tangent: V3,
    pub distance: f64,
    /// How far the defect reaches from `point` at the last epoch, metres.
    pub radius: f64,
}

/// The camera of a close-up that frames `site` whole (its reach plus a margin
/// across the image's short side) at `footprint` metres per pixel on the
/// surface: an inspection camera whose pixel count follows the defect's size
/// (at most 8192 × 6144 pixels: past that the frame covers less than the site).
pub fn closeup_intrinsics(site: &Site, footprint: f64) -> Intrinsics {
    // 15 % and 3 cm of margin: the pose jitter and the oblique offset move the frame.
    let span = 2.0 * (site.radius * 1.15 + 0.03);
    let even = |px: f64| (px / 2.0).ceil() as u32 * 2;
    let h = even(span / footprint).clamp(8, 6144);
    let w = even(f64::from(h) * 4.0 / 3.0).clamp(8, 8192);
    let f = site.distance / footprint;
    Intrinsics {
        fx: f,
        fy: f,
        cx: f64::from(w) / 2.0,
        cy: f64::from(h) / 2.0,
        w,
        h,
    }
}

/// `n` close-ups spread over `sites` in order (site `j % len`, the `j / len`-th
/// look at it), each slightly oblique, alternating sides, so repeated looks at
/// one site form a small stereo baseline.
pub fn closeups(sites: &[Site], n: usize) -> Vec<Shot> {
    (0..n)
        .filter_map(|j| {
            let site = sites.get(j % sites.len().max(1))?;
            let round = (j / sites.len()) as f64;
            let side = if (j / sites.len()).is_multiple_of(2) {
                1.0
            } else {
                -1.0
            };
            let lateral = side * site.distance * (0.2 + 0.1 * round);
            let pos = site.point + site.normal * site.distance + site.tangent * lateral;
            // Looking straight up or down, world up is undefined: keep the
            // component's long axis up in the image instead.
            let up = if site.normal.z.abs() > 0.7 {
                site.tangent
            } else {
                v3(0.0, 0.0, 1.0)
            };
            Some(Shot {
                kind: ShotKind::Closeup(site.id),
                pos,
                target: site.point,
                up,
            })
        })
        .collect()
}

/// The pose actually flown in the epoch at `month`: the plan re-flown with a
/// small error (σ 5 cm / 0.5° on the route, 2 cm / 0.3° close to the surface).
pub fn flown(shot: &Shot, seed: u64, month: u32, frame: usize) -> Camera {
    let plan = Camera::look_at(shot.pos, shot.target, shot.up);
    let (st, sr) = match shot.kind {
        ShotKind::Route => (0.05, 0.5),
        ShotKind::Closeup(_) => (0.02, 0.3),
    };
    let mut rng = Rng::new(&[seed, tag::JITTER, u64::from(month), frame as u64]);
    let dt = v3(rng.normal(), rng.normal(), rng.normal()) * st;
    let axis = rng.unit_vector();
    let angle = (rng.normal() * sr).to_radians();
    plan.perturbed(dt, &axis_angle(axis, angle))
}

/// The prior a GPS/IMU would have given: the true pose moved 0.1–0.3 m in a
/// random direction and turned 1–2° about a random axis.
pub fn prior(cam: &Camera, seed: u64, month: u32, frame: usize) -> Camera {
    let mut rng = Rng::new(&[seed, tag::PRIOR, u64::from(month), frame as u64]);
    let dt = rng.unit_vector() * rng.range(0.1, 0.3);
    let axis = rng.unit_vector();
    let angle = rng.range(1.0, 2.0).to_radians();
    cam.perturbed(dt, &axis_angle(axis, angle))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::math::{rotation_angle, transpose};

    #[test]
    fn look_at_is_a_right_handed_opencv_frame() {
        let cam = Camera::look_at(v3(0.0, 0.0, 0.0), v3(0.0, 5.0, 0.0), v3(0.0, 0.0, 1.0));
        let k = Intrinsics::from_hfov(64, 48, 90.0);
        assert!((cam.ray(&k, 32.0, 24.0) - v3(0.0, 1.0, 0.0)).len() < 1e-12);
        // Image right is world +X, image down is world −Z.
        assert!(cam.ray(&k, 63.0, 24.0).x > 0.0 && cam.ray(&k, 32.0, 47.0).z < 0.0);
        twinvault_schema::camera::check_rigid(&cam.c2w()).unwrap();
        let p = prior(&cam, 1, 0, 0);
        let moved = (p.centre - cam.centre).len();
        let turned = rotation_angle(&mat_mul(&p.rot, &transpose(&cam.rot))).to_degrees();
        assert!((0.1..=0.3).contains(&moved) && (1.0..=2.0).contains(&turned));
    }
}
