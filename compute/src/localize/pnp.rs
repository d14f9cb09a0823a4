//! Robust PnP with known intrinsics (seed equation 12's reprojection term):
//! RANSAC over 4-point hypotheses, each solved by Gauss–Newton from the prior
//! pose, scored by MSAC, then Huber-weighted Levenberg–Marquardt on the inliers.
//!
//! The minimal solver starts from the prior instead of a closed-form P3P: the
//! localizer only corrects a nearby prior, and the iterative solve is exact on
//! planar scenes, where DLT degenerates.

use nalgebra::{Matrix6, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::matching::Match;
use super::pose::{Intrinsics, Pose};

/// Cost charged to a point behind the camera, pixels of residual.
const BEHIND_RESIDUAL_PX: f64 = 1e3;
/// A hypothesis' points closer than this (pixels) to one another are degenerate.
const MIN_SAMPLE_SPREAD_PX: f64 = 8.0;
const SAMPLE_SIZE: usize = 4;
const SAMPLE_SOLVE_ITERATIONS: usize = 8;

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
