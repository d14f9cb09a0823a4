//! Localization of a new inspection image against the twin (seed §3.2,
//! equations 9–14): pixel-level scene coordinates X̂ and a refined camera pose.
//!
//! The seed regresses coordinates with a trained dual-branch network; no weights
//! exist here, so the same structure is built from fixed operators. The twin is
//! rendered at the prior pose ([`ReferenceView`]); both images go through a
//! spatial branch (a 4-level pyramid of contrast-normalised luminance) and a
//! frequency branch (equation 9: patch FFT, standardised magnitude, phase kept,
//! inverse), fused per level by the gate of equations 10–11 (a documented fixed
//! function replaces the MLP, see `fusion_gate`). A lattice of the new image is
//! matched coarse-to-fine into the render, each match pairing a pixel with the
//! twin's world point; RANSAC and Huber-weighted Levenberg–Marquardt minimise the
//! reprojection error of equation 12; the first render, warped to the refined
//! pose ([`ReferenceView::warped_to`]: the rounds move the pose by
//! centimetres), is matched again in a smaller window until the pose stops
//! moving, and warped once more to the final pose (or, with
//! `warp_final_view` off, the twin is rendered there). X̂ is the
//! twin's surface seen from there, so equation 13's distance to the
//! twin is zero at every output pixel by construction; the model term is instead
//! evaluated on the matched points (`model_rms_m`, `model_loss`): each matched
//! twin point against the twin point the refined pose puts under its pixel. A
//! small value says the matches and the pose agree in 3-D, not only in pixels,
//! and it weights the confidence map.
//!
//! The twin may be seen through the photographs it was made from
//! ([`ReferenceView::through_photograph`]): the render's geometry, the nearest
//! photograph's colours, so that a field that is still fog where one view saw
//! it registers a later epoch all the same (the update job does this).
//!
//! The prior must be near: the first round searches `search_radius_px` around
//! each pixel (32 px: at a 260 px focal length about 1 m sideways at 8 m, or
//! 7° of rotation), and coarse peaks are pulled toward the prior so that a
//! repetitive texture's aliases lose to the nearer peak. Beyond that the
//! matches disagree and the call fails with [`LocalizeError::TooFewInliers`];
//! an alias inside the window that wins anyway is not detected.
//!
//! ```
//! use twinvault_compute::field::PinholeCamera;
//! use twinvault_compute::freq::ImageF32;
//! use twinvault_compute::localize::{LocalizeConfig, ReferenceView, localize};
//!
//! // A textured wall at z = 5 m seen by a 128×96 camera looking along +z.
//! let texture = |x: f64, y: f64| {
//!     let waves = [(9.1, 3.7, 0.3), (-4.3, 11.9, 1.1), (17.3, -13.1, 2.0), (2.9, 23.7, 0.7)];
//!     0.5 + waves.iter().map(|(a, b, p)| 0.1 * (a * x + b * y + p).sin()).sum::<f64>()
//! };
//! let render = |camera: &PinholeCamera| {
//!     let (w, h) = (camera.width, camera.height);
//!     let mut image = ImageF32::filled(w, h, 1, 0.0);
//!     let mut coords = vec![None; w * h];
//!     for y in 0..h {
//!         for x in 0..w {
//!             let ray = camera.ray(x, y);
//!             let t = (5.0 - ray.origin[2]) / ray.dir[2];
//!             let p: [f32; 3] = std::array::from_fn(|k| ray.origin[k] + t * ray.dir[k]);
//!             image.data[y * w + x] = texture(f64::from(p[0]), f64::from(p[1])) as f32;
//!             coords[y * w + x] = Some(p);
//!         }
//!     }
//!     ReferenceView { camera: *camera, image, coords, surface: None, colour_depth: None }
//! };
//! let mut c2w = [[0.0; 4]; 4];
//! (0..4).for_each(|k| c2w[k][k] = 1.0);
//! let truth = PinholeCamera { fx: 110.0, fy: 110.0, cx: 64.0, cy: 48.0, width: 128, height: 96, c2w };
//! let mut prior = truth;
//! prior.c2w[0][3] += 0.05;
//! let cfg = LocalizeConfig { levels: 3, min_matches: 30, min_inliers: 20, ..LocalizeConfig::default() };
//! let found = localize(&render(&truth).image, &prior, &render, &cfg).expect("localizes");
//! assert!(found.camera.c2w[0][3].abs() < 0.01, "x {}", found.camera.c2w[0][3]);
//! assert_eq!(found.coords.len(), 128 * 96);
//! ```

mod checks;
mod confidence;
mod frequency;
mod fusion_gate;
mod matching;
mod patch;
mod photograph;
mod pipeline;
mod pnp;
mod pose;
mod reference;
mod spatial;
mod surface;
mod warp;

#[cfg(test)]
mod failure_tests;
#[cfg(test)]
mod illumination_tests;
#[cfg(test)]
mod test_scene;
#[cfg(test)]
mod tests;

pub use frequency::{illumination_robust, standardise_magnitude};
pub use photograph::{Photograph, PhotographChoice, nearest_photograph};
pub use pipeline::localize;
pub use spatial::Plane;

use crate::field::PinholeCamera;
use crate::freq::ImageF32;

/// A posed view with world coordinates per pixel: what the twin shows from a camera
/// (from the radiance field: [`ReferenceView::from_rendered`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceView {
    pub camera: PinholeCamera,
    /// RGB or grey, 0–1, the camera's size.
    pub image: ImageF32,
    /// Row-major world point per pixel, `None` where the twin shows nothing:
    /// what matches are lifted to.
    pub coords: Vec<Option<[f32; 3]>>,
    /// The twin's surface at the same pixels when it differs from `coords`
    /// (a field's median depth against its expected one): X̂ is read from it.
    /// `None`: X̂ is `coords`.
    pub surface: Option<Vec<Option<[f32; 3]>>>,
    /// Distance along each pixel's ray of what its colour shows, metres, where
    /// that reaches beyond `coords` (a field's expected depth through fog too
    /// thin to keep a world point); 0 or not finite where the ray misses the
    /// twin's box, whose colour is then the sky's. `None`: the colour is
    /// `coords`' point, or the sky's where that is `None`.
    /// Warping a view ([`ReferenceView::warped_to`]) moves colours by it.
    pub colour_depth: Option<Vec<f32>>,
}

/// Which features are matched: one branch alone (the ablation of the seed's
/// Table 2) or both through the gate of equations 10–11.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Branch {
    Spatial,
    Frequency,
    Fused,
}

/// Parameters of [`localize`]; pixel figures are at full resolution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalizeConfig {
    pub branch: Branch,
    /// Pyramid levels (the seed's four), each half the previous size.
    pub levels: usize,
    /// Equation 9's patch side and stride, pixels (16 and 8 in the seed).
    pub patch: usize,
    pub stride: usize,
    /// Half-size of the window of the local contrast normalisation.
    pub contrast_radius: usize,
    /// Half-size of the matched patches at every level.
    pub patch_radius: usize,
    /// Spacing of the lattice of matched pixels.
    pub lattice_step: usize,
    /// Largest displacement searched in the first round, and in later rounds.
    pub search_radius_px: f64,
    pub refine_search_radius_px: f64,
    /// Least NCC of a kept match, and the least lead of the best coarse peak over
    /// the runner-up outside its neighbourhood.
    pub min_score: f32,
    pub uniqueness_margin: f32,
    pub ransac_iterations: usize,
    pub inlier_threshold_px: f64,
    /// δ of the Huber kernel on reprojection residuals (equation 12's refinement).
    pub huber_delta_px: f64,
    /// δ of the Huber kernel of equation 13, metres.
    pub huber_delta_m: f64,
    /// Render–match–solve rounds at most; fewer once the pose moves less than
    /// both convergence figures. The second round corrects the first by
    /// millimetres (its render is seen from nearly the right place); later ones
    /// move by the estimate's own jitter, about a millimetre on noisy images.
    pub outer_iterations: usize,
    pub converged_translation_m: f64,
    pub converged_rotation_deg: f64,
    /// Rounds after the first match against the prior's render carried to
    /// their pose ([`ReferenceView::warped_to`]) rather than a new render.
    pub warp_middle_rounds: bool,
    /// X̂, the model term and the confidence are read from the prior's
    /// render warped to the final pose rather than from a render there (one
    /// render an image, not two; the pose has moved by centimetres).
    pub warp_final_view: bool,
    /// A warped view keeps no world point within this many pixels of where
    /// the prior's render does not reach: the matched patches' half-size (8,
    /// the photographs' margin, left the demo's quick twin 52 matches where
    /// 60 are needed).
    pub warp_edge_margin_px: usize,
    pub min_matches: usize,
    /// Inliers needed: the count in every round, and at the final pose also
    /// the share of the matches.
    pub min_inliers: usize,
    pub min_inlier_ratio: f64,
    pub max_rms_px: f64,
    /// The largest correction of the prior accepted, metres and degrees.
    pub max_correction_m: f64,
    pub max_correction_deg: f64,
    /// The fixed gate of equation 11: `g = sigmoid(bias + slope · (d_f − d_s))`.
    pub gate_bias: f32,
    pub gate_slope: f32,
    /// Seed of RANSAC's sampling.
    pub seed: u64,
}

impl Default for LocalizeConfig {
    fn default() -> Self {
        Self {
            branch: Branch::Fused,
            levels: 4,
            patch: 16,
            stride: 8,
            contrast_radius: 3,
            patch_radius: 4,
            lattice_step: 4,
            search_radius_px: 32.0,
            refine_search_radius_px: 6.0,
            min_score: 0.6,
            uniqueness_margin: 0.03,
            ransac_iterations: 200,
            inlier_threshold_px: 2.0,
            huber_delta_px: 1.0,
            huber_delta_m: 0.05,
            outer_iterations: 3,
            converged_translation_m: 2e-3,
            converged_rotation_deg: 0.02,
            warp_middle_rounds: true,
            warp_final_view: true,
            warp_edge_margin_px: 4,
            min_matches: 60,
            min_inliers: 40,
            min_inlier_ratio: 0.4,
            max_rms_px: 1.5,
            max_correction_m: 0.75,
            max_correction_deg: 8.0,
            gate_bias: 1.0,
            gate_slope: 4.0,
            seed: 0,
        }
    }
}

/// A refined pose and the twin's coordinates under every pixel of the new image.
#[derive(Clone, Debug, PartialEq)]
pub struct Localization {
    pub camera: PinholeCamera,
    /// X̂ per pixel at the refined pose, row-major, `None` where the twin shows nothing.
    pub coords: Vec<Option<[f32; 3]>>,
    /// 0–1 per pixel: inlier support of the lattice around it, weighted by each
    /// inlier's reprojection and model residuals; 0 where `coords` is `None`.
    pub confidence: Vec<f32>,
    /// Matches and inliers of the last round.
    pub matches: usize,
    pub inliers: usize,
    pub reprojection_rms_px: f64,
    /// Equation 13 over the last round's inliers: RMS distance and Huber sum.
    pub model_rms_m: f64,
    pub model_loss: f64,
    /// Rounds run.
    pub iterations: usize,
    /// `g^(l)` of the last round, level 0 first.
    pub gates: Vec<f32>,
}

/// Why no pose was returned; each variant names the figure that failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LocalizeError {
    #[error("only {found} matches between the image and the twin's render, {needed} needed")]
    TooFewMatches { found: usize, needed: usize },
    #[error("only {inliers} of {matches} matches agree on one pose, {needed} needed")]
    TooFewInliers {
        inliers: usize,
        needed: usize,
        matches: usize,
    },
    #[error("reprojection RMS {rms_px:.2} px exceeds the limit of {limit_px:.2} px")]
    ReprojectionTooLarge { rms_px: f64, limit_px: f64 },
    #[error(
        "the pose found is {moved_m:.2} m and {turned_deg:.1}° from the prior, more than {limit_m} m or {limit_deg}°: not trusted"
    )]
    PriorTooFar {
        moved_m: f64,
        turned_deg: f64,
        limit_m: f64,
        limit_deg: f64,
    },
    #[error("bad input: {0}")]
    BadInput(String),
}
