//! The localization loop: render, features, gate, match, robust PnP, the
//! render warped to the new pose, until the pose stops moving; then the twin
//! at the final pose (the render warped there, or rendered) for X̂, equation
//! 13's model term and confidence.

use super::checks::{checked_render, luminance_plane, validate};
use super::confidence::{confidence_map, model_distance};
use super::fusion_gate::{BranchFeatures, fuse, gates};
use super::matching::{Match, MatchParams, match_lattice};
use super::pnp::{RansacParams, huber, inliers, ransac, refine};
use super::pose::{Intrinsics, Pose};
use super::{Localization, LocalizeConfig, LocalizeError, ReferenceView};
use crate::field::PinholeCamera;
use crate::freq::ImageF32;

/// Levenberg–Marquardt iterations of each refinement on the inliers.
const REFINE_ITERATIONS: usize = 20;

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
    let rendered = checked_render(render, &camera)?;
    // The later rounds' view: the prior's render warped to their pose (or rendered there).
    let mut moved_view: Option<ReferenceView> = None;
    let mut last = None;
    for round in 0..cfg.outer_iterations {
        let view = moved_view.as_ref().unwrap_or(&rendered);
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
        // The share of inliers is judged at the final pose only: from a prior
        // decimetres off, matches whose twin point is metres off in depth
        // (fog) miss by pixels, and at the pose they converge to they agree.
        if kept.len() < cfg.min_inliers {
            return Err(too_few_inliers(kept.len(), matches.len(), cfg));
        }
        let moved = (pose.centre() - start.centre()).norm();
        let turned = pose.angle_to(&start).to_degrees();
        camera = pose.to_camera(prior);
        let rms = rms_px(&pose, &k, &kept);
        last = Some((round + 1, matches.len(), kept, rms, g));
        let converged = moved < cfg.converged_translation_m && turned < cfg.converged_rotation_deg;
        if converged || round + 1 == cfg.outer_iterations {
            break;
        }
        // A middle round only steers the next one's matching: the prior's
        // render carried to the new pose serves it without a march through the field.
        moved_view = Some(if cfg.warp_middle_rounds {
            rendered.warped_to(&camera, cfg.warp_edge_margin_px)
        } else {
            checked_render(render, &camera)?
        });
    }
    let Some((iterations, match_count, kept, rms, g)) = last else {
        return Err(LocalizeError::BadInput("outer_iterations is 0".into()));
    };
    if (kept.len() as f64) < cfg.min_inlier_ratio * match_count as f64 {
        return Err(too_few_inliers(kept.len(), match_count, cfg));
    }
    if rms > cfg.max_rms_px {
        return Err(LocalizeError::ReprojectionTooLarge {
            rms_px: rms,
            limit_px: cfg.max_rms_px,
        });
    }
    let pose = Pose::of_camera(&camera);
    // A GPS/IMU prior is decimetres off: a pose found metres away is an alias
    // of a repetitive texture or another structure, not this one.
    let from_prior = Pose::of_camera(prior);
    let (moved_m, turned_deg) = (
        (pose.centre() - from_prior.centre()).norm(),
        pose.angle_to(&from_prior).to_degrees(),
    );
    if moved_m > cfg.max_correction_m || turned_deg > cfg.max_correction_deg {
        return Err(LocalizeError::PriorTooFar {
            moved_m,
            turned_deg,
            limit_m: cfg.max_correction_m,
            limit_deg: cfg.max_correction_deg,
        });
    }
    // X̂, the model term and the confidence read the twin at the final pose.
    let view = if cfg.warp_final_view {
        rendered.warped_to(&camera, cfg.warp_edge_margin_px)
    } else {
        checked_render(render, &camera)?
    };
    let model: Vec<Option<f64>> = kept.iter().map(|m| model_distance(m, &view)).collect();
    let distances: Vec<f64> = model.iter().flatten().copied().collect();
    let model_loss = distances.iter().map(|&d| huber(d, cfg.huber_delta_m)).sum();
    let model_rms_m =
        (distances.iter().map(|d| d * d).sum::<f64>() / distances.len().max(1) as f64).sqrt();
    let confidence = confidence_map(&kept, &model, &pose, &k, &view, cfg);
    Ok(Localization {
        camera,
        coords: view.surface.unwrap_or(view.coords),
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

fn too_few_inliers(inliers: usize, matches: usize, cfg: &LocalizeConfig) -> LocalizeError {
    LocalizeError::TooFewInliers {
        inliers,
        needed: cfg
            .min_inliers
            .max((cfg.min_inlier_ratio * matches as f64).ceil() as usize),
        matches,
    }
}

fn rms_px(pose: &Pose, k: &Intrinsics, matches: &[Match]) -> f64 {
    let sum: f64 = matches
        .iter()
        .filter_map(|m| k.residual(pose, m))
        .map(|r| r.norm_squared())
        .sum();
    (sum / matches.len().max(1) as f64).sqrt()
}
