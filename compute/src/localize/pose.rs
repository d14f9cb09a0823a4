//! Camera poses as world-to-camera rotations and translations, their left
//! updates, and the pinhole projection with its Jacobian that PnP minimises.

use nalgebra::{Matrix2x6, Matrix3, Rotation3, Vector2, Vector3, Vector6};

use super::matching::Match;
use crate::field::PinholeCamera;

/// A world-to-camera pose `x_cam = R · x_world + t` in OpenCV axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Pose {
    pub fn of_camera(camera: &PinholeCamera) -> Self {
        let m = &camera.c2w;
        let c2w = Matrix3::from_fn(|r, c| m[r][c]);
        let rotation = c2w.transpose();
        let centre = Vector3::new(m[0][3], m[1][3], m[2][3]);
        Self {
            rotation,
            translation: -(rotation * centre),
        }
    }

    /// `template` (intrinsics, size) at this pose.
    pub fn to_camera(self, template: &PinholeCamera) -> PinholeCamera {
        let c2w = self.rotation.transpose();
        let centre = self.centre();
        let mut out = *template;
        for r in 0..3 {
            for c in 0..3 {
                out.c2w[r][c] = c2w[(r, c)];
            }
            out.c2w[r][3] = centre[r];
        }
        out.c2w[3] = [0.0, 0.0, 0.0, 1.0];
        out
    }

    pub fn centre(&self) -> Vector3<f64> {
        -(self.rotation.transpose() * self.translation)
    }

    /// Angle of the rotation between the two poses, radians.
    pub fn angle_to(&self, other: &Pose) -> f64 {
        let relative = self.rotation * other.rotation.transpose();
        ((relative.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
    }

    /// The pose after the left update `(ω, δt)`: `R ← exp(ω) R`, `t ← exp(ω) t + δt`.
    pub fn updated(&self, delta: &Vector6<f64>) -> Pose {
        let omega = Vector3::new(delta[0], delta[1], delta[2]);
        let turn = Rotation3::new(omega).into_inner();
        Pose {
            rotation: turn * self.rotation,
            translation: turn * self.translation + Vector3::new(delta[3], delta[4], delta[5]),
        }
    }
}

/// Pinhole intrinsics, pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    pub fn of(camera: &PinholeCamera) -> Self {
        Self {
            fx: camera.fx,
            fy: camera.fy,
            cx: camera.cx,
            cy: camera.cy,
        }
    }

    /// Reprojection residual `π(R X + t) − u` of one match; `None` behind the camera.
    pub fn residual(&self, pose: &Pose, m: &Match) -> Option<Vector2<f64>> {
        self.residual_and_jacobian(pose, m).map(|(r, _)| r)
    }

    pub fn residual_and_jacobian(
        &self,
        pose: &Pose,
        m: &Match,
    ) -> Option<(Vector2<f64>, Matrix2x6<f64>)> {
        let p = pose.rotation * Vector3::from(m.world) + pose.translation;
        if p.z <= 1e-6 {
            return None;
        }
        let (iz, iz2) = (1.0 / p.z, 1.0 / (p.z * p.z));
        let r = Vector2::new(
            self.fx * p.x * iz + self.cx - m.pixel[0],
            self.fy * p.y * iz + self.cy - m.pixel[1],
        );
        let d_proj = nalgebra::Matrix2x3::new(
            self.fx * iz,
            0.0,
            -self.fx * p.x * iz2,
            0.0,
            self.fy * iz,
            -self.fy * p.y * iz2,
        );
        // The left update moves the camera point by ω × p + δt.
        let mut d_point = nalgebra::Matrix3x6::zeros();
        d_point
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-p.cross_matrix()));
        d_point
            .fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Matrix3::identity());
        Some((r, d_proj * d_point))
    }
}
