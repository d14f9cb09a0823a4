//! The localization loop: render, features, gate, match, robust PnP, re-render,
//! until the pose stops moving; then X̂, equation 13's model term and confidence.

use super::fusion_gate::{BranchFeatures, fuse, gates};
use super::matching::{Match, MatchParams, match_lattice};
use super::pnp::{Intrinsics, Pose, RansacParams, huber, inliers, ransac, refine};
use super::spatial::Plane;
use super::{Localization, LocalizeConfig, LocalizeError, ReferenceView};
use crate::field::PinholeCamera;
use crate::freq::ImageF32;

/// Levenberg–Marquardt iterations of each refinement on the inliers.
const REFINE_ITERATIONS: usize = 20;
/// Half-size, in lattice nodes, of the window the confidence map averages.
const CONFIDENCE_RADIUS: isize = 2;

/// Localizes `image`, taken near `prior` (whose intrinsics and size it shares),
/// against the twin that `render` draws from any camera.
pub fn localize(
    image: &ImageF32,
    prior: &PinholeCamera,
    render: &(dyn Fn(&PinholeCamera) -> ReferenceView + Sync),
    cfg: &LocalizeConfig,
) -> Result<Localization, LocalizeError> {
    validate(image, prior, cfg)?;
    let luminance = luminance_plane(image)?;
    let new_features = BranchFeatures::of(&luminance, cfg);
    let k = Intrinsics::of(prior);
    let mut camera = *prior;
    let mut view = checked_render(render, &camera)?;
    let mut last = None;
    for round in 0..cfg.outer_iterations {
        let reference = BranchFeatures::of(&luminance_plane(&view.image)?, cfg);
        let g = gates(&new_features, &reference, cfg);
        let params = MatchParams {
            lattice_step: cfg.lattice_step,
            patch_radius: cfg.patch_radius,
            search_radius_px: if round == 0 {
                cfg.search_radius_px
            } else {
                cfg.refine_search_radius_px
            },
            min_score: cfg.min_score,
            uniqueness_margin: cfg.uniqueness_margin,
        };
        let matches = match_lattice(
            &fuse(&new_features, &g),
            &fuse(&reference, &g),
            &view.coords,
            &camera,
            &params,
        );
        if matches.len() < cfg.min_matches {
            return Err(LocalizeError::TooFewMatches {
                found: matches.len(),
                needed: cfg.min_matches,
            });
        }
        let start = Pose::of_camera(&camera);
        let (pose, mask) = solve(start, &k, &matches, cfg);
        let kept: Vec<Match> = matches
            .iter()
            .zip(&mask)
            .filter(|(_, keep)| **keep)
            .map(|(m, _)| *m)
            .collect();
        let needed = cfg
            .min_inliers
            .max((cfg.min_inlier_ratio * matches.len() as f64).ceil() as usize);
        if kept.len() < needed {
            return Err(LocalizeError::TooFewInliers {
                inliers: kept.len(),
                needed,
                matches: matches.len(),
            });
        }
        let moved = (pose.centre() - start.centre()).norm();
        let turned = pose.angle_to(&start).to_degrees();
        camera = pose.to_camera(prior);
        view = checked_render(render, &camera)?;
        let rms = rms_px(&pose, &k, &kept);
        last = Some((round + 1, matches.len(), kept, rms, g));
        if moved < cfg.converged_translation_m && turned < cfg.converged_rotation_deg {
            break;
        }
    }
    let Some((iterations, match_count, kept, rms, g)) = last else {
        return Err(LocalizeError::BadInput("outer_iterations is 0".into()));
    };
    if rms > cfg.max_rms_px {
        return Err(LocalizeError::ReprojectionTooLarge {
            rms_px: rms,
            limit_px: cfg.max_rms_px,
        });
    }
    let pose = Pose::of_camera(&camera);
    let model: Vec<Option<f64>> = kept.iter().map(|m| model_distance(m, &view)).collect();
    let distances: Vec<f64> = model.iter().flatten().copied().collect();
    let model_loss = distances.iter().map(|&d| huber(d, cfg.huber_delta_m)).sum();
    let model_rms_m =
        (distances.iter().map(|d| d * d).sum::<f64>() / distances.len().max(1) as f64).sqrt();
    let confidence = confidence_map(&kept, &model, &pose, &k, &view, cfg);
    Ok(Localization {
        camera,
        coords: view.coords,
        confidence,
        matches: match_count,
        inliers: kept.len(),
        reprojection_rms_px: rms,
        model_rms_m,
        model_loss,
        iterations,
        gates: g,
    })
}

/// RANSAC from `start`, then two rounds of Huber refinement on the inliers, the
/// inliers re-selected at the refined pose between them.
fn solve(
    start: Pose,
    k: &Intrinsics,
    matches: &[Match],
    cfg: &LocalizeConfig,
) -> (Pose, Vec<bool>) {
    let ransac_params = RansacParams {
        iterations: cfg.ransac_iterations,
        threshold_px: cfg.inlier_threshold_px,
        seed: cfg.seed,
    };
    let (mut pose, mut mask) = ransac(start, k, matches, &ransac_params);
    for _ in 0..2 {
        let kept: Vec<Match> = matches
            .iter()
            .zip(&mask)
            .filter(|(_, keep)| **keep)
            .map(|(m, _)| *m)
            .collect();
        if kept.len() < 4 {
            break;
        }
        pose = refine(pose, k, &kept, cfg.huber_delta_px, REFINE_ITERATIONS);
        mask = inliers(&pose, k, matches, cfg.inlier_threshold_px);
    }
    (pose, mask)
}

fn rms_px(pose: &Pose, k: &Intrinsics, matches: &[Match]) -> f64 {
    let sum: f64 = matches
        .iter()
        .filter_map(|m| k.residual(pose, m))
        .map(|r| r.norm_squared())
        .sum();
    (sum / matches.len().max(1) as f64).sqrt()
}

/// Equation 13's `dist(X, P)` for one match: its twin point against the twin
/// point the refined render puts under its pixel.
fn model_distance(m: &Match, view: &ReferenceView) -> Option<f64> {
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
fn confidence_map(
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

fn luminance_plane(image: &ImageF32) -> Result<Plane, LocalizeError> {
    let (w, h) = (image.width, image.height);
    if image.channels == 0 || image.data.len() != w * h * image.channels {
        return Err(LocalizeError::BadInput(format!(
            "image data holds {} values, not {w}×{h}×{}",
            image.data.len(),
            image.channels
        )));
    }
    Plane::new(w, h, image.luminance())
        .ok_or_else(|| LocalizeError::BadInput("luminance size".into()))
}

fn checked_render(
    render: &(dyn Fn(&PinholeCamera) -> ReferenceView + Sync),
    camera: &PinholeCamera,
) -> Result<ReferenceView, LocalizeError> {
    let view = render(camera);
    let (w, h) = (camera.width, camera.height);
    if view.image.width != w || view.image.height != h || view.coords.len() != w * h {
        return Err(LocalizeError::BadInput(format!(
            "render gave a {}×{} image and {} coordinates for a {w}×{h} camera",
            view.image.width,
            view.image.height,
            view.coords.len()
        )));
    }
    Ok(view)
}

fn validate(
    image: &ImageF32,
    prior: &PinholeCamera,
    cfg: &LocalizeConfig,
) -> Result<(), LocalizeError> {
    let bad = |what: String| Err(LocalizeError::BadInput(what));
    if image.width != prior.width || image.height != prior.height {
        return bad(format!(
            "image is {}×{}, the prior camera {}×{}",
            image.width, image.height, prior.width, prior.height
        ));
    }
    if cfg.levels == 0 || cfg.levels > 8 || (image.width.min(image.height) >> (cfg.levels - 1)) < 4
    {
        return bad(format!(
            "{} levels for a {}×{} image",
            cfg.levels, image.width, image.height
        ));
    }
    if cfg.patch < 2 || cfg.stride == 0 || cfg.stride > cfg.patch {
        return bad(format!("patch {} with stride {}", cfg.patch, cfg.stride));
    }
    if cfg.lattice_step == 0
        || cfg.patch_radius == 0
        || cfg.outer_iterations == 0
        || cfg.min_matches < 4
    {
        return bad(
            "lattice step, patch radius, outer iterations must be positive, min matches ≥ 4".into(),
        );
    }
    let positive = [
        cfg.search_radius_px,
        cfg.refine_search_radius_px,
        cfg.inlier_threshold_px,
        cfg.huber_delta_px,
        cfg.huber_delta_m,
        cfg.max_rms_px,
    ];
    if positive.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return bad("radii, thresholds and Huber deltas must be positive".into());
    }
    if !(prior.fx > 0.0 && prior.fy > 0.0) {
        return bad(format!("focal lengths {} {}", prior.fx, prior.fy));
    }
    Ok(())
}
