//! Robust PnP with known intrinsics (seed equation 12's reprojection term):
//! RANSAC over 4-point hypotheses, each solved by Gauss–Newton from the prior
//! pose, scored by MSAC, then Huber-weighted Levenberg–Marquardt on the inliers.
//!
//! The minimal solver starts from the prior instead of a closed-form P3P: the
//! localizer only corrects a nearby prior, and the iterative solve is exact on
//! planar scenes, where DLT degenerates.

use nalgebra::{Matrix2x6, Matrix3, Matrix6, Rotation3, Vector2, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::matching::Match;
use crate::field::PinholeCamera;

/// Cost charged to a point behind the camera, pixels of residual.
const BEHIND_RESIDUAL_PX: f64 = 1e3;
/// A hypothesis' points closer than this (pixels) to one another are degenerate.
const MIN_SAMPLE_SPREAD_PX: f64 = 8.0;
const SAMPLE_SIZE: usize = 4;
const SAMPLE_SOLVE_ITERATIONS: usize = 8;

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
    fn updated(&self, delta: &Vector6<f64>) -> Pose {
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

    fn residual_and_jacobian(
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

/// The Huber kernel `ρ_δ(r)` of a residual norm.
pub fn huber(r: f64, delta: f64) -> f64 {
    if r <= delta {
        0.5 * r * r
    } else {
        delta * (r - 0.5 * delta)
    }
}

fn robust_cost(k: &Intrinsics, pose: &Pose, matches: &[Match], delta: f64) -> f64 {
    matches
        .iter()
        .map(|m| {
            huber(
                k.residual(pose, m).map_or(BEHIND_RESIDUAL_PX, |r| r.norm()),
                delta,
            )
        })
        .sum()
}

/// Levenberg–Marquardt on the Huber-weighted reprojection error of `matches`
/// (iteratively reweighted), from `start`.
pub fn refine(
    start: Pose,
    k: &Intrinsics,
    matches: &[Match],
    huber_delta_px: f64,
    iterations: usize,
) -> Pose {
    let mut pose = start;
    let mut cost = robust_cost(k, &pose, matches, huber_delta_px);
    let mut damping = 1e-3;
    for _ in 0..iterations {
        let mut h = Matrix6::<f64>::zeros();
        let mut g = Vector6::<f64>::zeros();
        for m in matches {
            if let Some((r, j)) = k.residual_and_jacobian(&pose, m) {
                let norm = r.norm();
                let w = if norm <= huber_delta_px {
                    1.0
                } else {
                    huber_delta_px / norm
                };
                h += w * j.transpose() * j;
                g += w * j.transpose() * r;
            }
        }
        let damped = h + Matrix6::from_diagonal(&h.diagonal().map(|d| damping * d + 1e-12));
        let Some(delta) = damped.cholesky().map(|c| -c.solve(&g)) else {
            damping *= 10.0;
            continue;
        };
        let candidate = pose.updated(&delta);
        let candidate_cost = robust_cost(k, &candidate, matches, huber_delta_px);
        if candidate_cost < cost {
            pose = candidate;
            cost = candidate_cost;
            damping = (damping / 3.0).max(1e-9);
            if delta.norm() < 1e-10 {
                break;
            }
        } else {
            damping *= 4.0;
        }
    }
    pose
}

/// What [`ransac`] needs of the configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacParams {
    pub iterations: usize,
    pub threshold_px: f64,
    pub seed: u64,
}

/// The best pose among the prior and `iterations` 4-point hypotheses (lowest
/// MSAC cost over all matches) and which matches it holds within the threshold.
pub fn ransac(
    prior: Pose,
    k: &Intrinsics,
    matches: &[Match],
    p: &RansacParams,
) -> (Pose, Vec<bool>) {
    if matches.len() < SAMPLE_SIZE {
        return (prior, inliers(&prior, k, matches, p.threshold_px));
    }
    // Samples are drawn in order first, so parallel scoring stays deterministic.
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let samples: Vec<[usize; SAMPLE_SIZE]> = (0..p.iterations)
        .filter_map(|_| {
            let picked: [usize; SAMPLE_SIZE] =
                std::array::from_fn(|_| rng.gen_range(0..matches.len()));
            spread_enough(matches, &picked).then_some(picked)
        })
        .collect();
    let threshold_sq = p.threshold_px * p.threshold_px;
    let msac = |pose: &Pose| -> f64 {
        matches
            .iter()
            .map(|m| {
                k.residual(pose, m)
                    .map_or(threshold_sq, |r| r.norm_squared().min(threshold_sq))
            })
            .sum()
    };
    let mut hypotheses: Vec<(f64, Pose)> = samples
        .par_iter()
        .map(|sample| {
            let subset: Vec<Match> = sample.iter().map(|&i| matches[i]).collect();
            let pose = refine(prior, k, &subset, f64::INFINITY, SAMPLE_SOLVE_ITERATIONS);
            (msac(&pose), pose)
        })
        .collect();
    hypotheses.insert(0, (msac(&prior), prior));
    let (_, best) = hypotheses
        .iter()
        .fold((f64::INFINITY, prior), |acc, &(cost, pose)| {
            if cost < acc.0 { (cost, pose) } else { acc }
        });
    (best, inliers(&best, k, matches, p.threshold_px))
}

/// Which matches reproject within `threshold_px` at `pose`.
pub fn inliers(pose: &Pose, k: &Intrinsics, matches: &[Match], threshold_px: f64) -> Vec<bool> {
    matches
        .iter()
        .map(|m| k.residual(pose, m).is_some_and(|r| r.norm() < threshold_px))
        .collect()
}

/// Whether the sample's pixels are distinct and apart from one another.
fn spread_enough(matches: &[Match], sample: &[usize]) -> bool {
    sample.iter().enumerate().all(|(a, &i)| {
        sample[a + 1..].iter().all(|&j| {
            let (p, q) = (matches[i].pixel, matches[j].pixel);
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt() >= MIN_SAMPLE_SPREAD_PX
        })
    })
}
