//! Equation 13's model distance of the matched points and the per-pixel
//! confidence map built from the inliers' residuals.

use super::matching::Match;
use super::pose::{Intrinsics, Pose};
use super::{LocalizeConfig, ReferenceView};

/// Half-size, in lattice nodes, of the window the confidence map averages.
const CONFIDENCE_RADIUS: isize = 2;

/// Equation 13's `dist(X, P)` for one match: its twin point against the twin
/// point the refined render puts under its pixel.
pub fn model_distance(m: &Match, view: &ReferenceView) -> Option<f64> {
    let (x, y) = (m.pixel[0].floor() as usize, m.pixel[1].floor() as usize);
    let w = view.image.width;
    let seen = (*view.coords.get(y * w + x)?)?;
    Some(
        (0..3)
            .map(|c| (m.world[c] - f64::from(seen[c])).powi(2))
            .sum::<f64>()
            .sqrt(),
    )
}

/// Per-pixel inlier support: each inlier node weighs `exp(−(r/τ)²) / (1 + (d/δ)²)`
/// (reprojection residual `r`, model distance `d`), averaged over a window of nodes.
pub fn confidence_map(
    kept: &[Match],
    model: &[Option<f64>],
    pose: &Pose,
    k: &Intrinsics,
    view: &ReferenceView,
    cfg: &LocalizeConfig,
) -> Vec<f32> {
    let (w, h) = (view.image.width, view.image.height);
    let step = cfg.lattice_step.max(1);
    let (nx, ny) = (nodes_along(w, step) as isize, nodes_along(h, step) as isize);
    let mut support = vec![0.0f64; (nx * ny) as usize];
    for (m, d) in kept.iter().zip(model) {
        let (Some(r), Some(d)) = (k.residual(pose, m), d) else {
            continue;
        };
        let weight = (-(r.norm() / cfg.inlier_threshold_px).powi(2)).exp()
            / (1.0 + (d / cfg.huber_delta_m).powi(2));
        support[m.node.1 * nx as usize + m.node.0] = weight;
    }
    let window = ((2 * CONFIDENCE_RADIUS + 1) * (2 * CONFIDENCE_RADIUS + 1)) as f64;
    let averaged: Vec<f64> = (0..ny)
        .flat_map(|j| (0..nx).map(move |i| (i, j)))
        .map(|(i, j)| {
            let mut sum = 0.0;
            for vj in (j - CONFIDENCE_RADIUS).max(0)..(j + CONFIDENCE_RADIUS + 1).min(ny) {
                for vi in (i - CONFIDENCE_RADIUS).max(0)..(i + CONFIDENCE_RADIUS + 1).min(nx) {
                    sum += support[(vj * nx + vi) as usize];
                }
            }
            sum / window
        })
        .collect();
    // The nearest node to coordinate c is round((c − step/2) / step) = ⌊c / step⌋.
    let node_of = |c: usize, n: isize| ((c / step) as isize).clamp(0, n - 1);
    (0..w * h)
        .map(|p| {
            if view.coords[p].is_none() {
                return 0.0;
            }
            let (i, j) = (node_of(p % w, nx), node_of(p / w, ny));
            averaged[(j * nx + i) as usize] as f32
        })
        .collect()
}

fn nodes_along(len: usize, step: usize) -> usize {
    (0..)
        .map(|k| step / 2 + k * step)
        .take_while(|&c| c < len)
        .count()
}
