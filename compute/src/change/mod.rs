//! Change detection between a new epoch and the reference twin (seed §3.3,
//! equations 15–17): the per-pixel deviation ‖X̂ − X_ref‖, a local adaptive
//! threshold μ + κσ over a sliding window, a sigmoid change probability, a
//! fully connected CRF over the image, and the binary mask.
//!
//! ```
//! use twinvault_compute::change::{ChangeConfig, detect};
//!
//! // A flat wall 10 m away; a 6×6 patch bulges 5 cm towards the camera.
//! let (w, h) = (32, 32);
//! let reference: Vec<_> = (0..w * h).map(|_| Some([0.0f32, 0.0, 10.0])).collect();
//! let mut new = reference.clone();
//! for y in 12..18 {
//!     for x in 12..18 {
//!         new[y * w + x] = Some([0.0, 0.0, 9.95]);
//!     }
//! }
//! let grey = vec![[0.5f32; 3]; w * h];
//! let map = detect(&new, &reference, &grey, w, h, &ChangeConfig::default());
//! assert!(map.mask[15 * w + 15] && !map.mask[2 * w + 2]);
//! ```

mod crf;
pub mod lattice;
mod threshold;

#[cfg(test)]
mod tests;

pub use crf::{CrfConfig, dense_crf};
pub use threshold::{adaptive_threshold, change_probability, deviation_map};

/// Parameters of equations 16–17 and the smoothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChangeConfig {
    /// κ of equation 16 (2.5 in the seed).
    pub kappa: f32,
    /// Half-width of the sliding window, pixels; it must exceed the changes sought,
    /// or their own deviations raise the threshold over them.
    pub window_radius: usize,
    /// τ of equation 17, metres.
    pub tau: f32,
    /// A threshold never below this, metres: the deviation the twin's own error
    /// and the new epoch's matching produce where nothing changed.
    pub noise_floor: f32,
    /// `None`: the sigmoid map is thresholded as it is.
    pub crf: Option<CrfConfig>,
    /// The CRF's unary for a pixel the twin covers but the new epoch did not
    /// match (sparse X̂): 0.5 says nothing, so its label comes from matched
    /// neighbours of like colour rather than defaulting to "unchanged".
    pub unmatched_prior: f32,
}

impl Default for ChangeConfig {
    fn default() -> Self {
        Self {
            kappa: 2.5,
            window_radius: 24,
            tau: 0.005,
            noise_floor: 0.01,
            crf: Some(CrfConfig::default()),
            unmatched_prior: 0.5,
        }
    }
}

/// Every intermediate map, row-major, so each can be inspected or exported.
#[derive(Clone, Debug, PartialEq)]
pub struct ChangeMap {
    pub deviation: Vec<Option<f32>>,
    pub threshold: Vec<Option<f32>>,
    pub probability: Vec<f32>,
    /// After the CRF when one ran, else equal to `probability`.
    pub smoothed: Vec<f32>,
    pub mask: Vec<bool>,
}

/// Detects change between the new epoch's coordinates `x_hat` and the
/// reference's `x_ref` for one image of `width × height`, `colour` (0–1) guiding the CRF.
pub fn detect(
    x_hat: &[Option<[f32; 3]>],
    x_ref: &[Option<[f32; 3]>],
    colour: &[[f32; 3]],
    width: usize,
    height: usize,
    cfg: &ChangeConfig,
) -> ChangeMap {
    let deviation = deviation_map(x_hat, x_ref);
    let threshold: Vec<Option<f32>> =
        adaptive_threshold(&deviation, width, height, cfg.window_radius, cfg.kappa)
            .into_iter()
            .map(|t| t.map(|t| t.max(cfg.noise_floor)))
            .collect();
    smooth_and_binarise(
        deviation, threshold, x_hat, x_ref, colour, width, height, cfg,
    )
}

/// [`detect`] with one threshold everywhere instead of equation 16's: the
/// fixed-threshold baseline the seed compares against.
pub fn detect_fixed(
    x_hat: &[Option<[f32; 3]>],
    x_ref: &[Option<[f32; 3]>],
    colour: &[[f32; 3]],
    width: usize,
    height: usize,
    threshold_m: f32,
    cfg: &ChangeConfig,
) -> ChangeMap {
    let deviation = deviation_map(x_hat, x_ref);
    let threshold = deviation.iter().map(|d| d.map(|_| threshold_m)).collect();
    smooth_and_binarise(
        deviation, threshold, x_hat, x_ref, colour, width, height, cfg,
    )
}

/// Equation 17, the CRF and the binary mask, after a threshold is chosen.
#[allow(clippy::too_many_arguments)]
fn smooth_and_binarise(
    deviation: Vec<Option<f32>>,
    threshold: Vec<Option<f32>>,
    x_hat: &[Option<[f32; 3]>],
    x_ref: &[Option<[f32; 3]>],
    colour: &[[f32; 3]],
    width: usize,
    height: usize,
    cfg: &ChangeConfig,
) -> ChangeMap {
    let probability = change_probability(&deviation, &threshold, cfg.tau);
    let smoothed = match &cfg.crf {
        Some(c) => {
            let unary: Vec<f32> = probability
                .iter()
                .zip(x_hat.iter().zip(x_ref))
                .map(|(&p, (h, r))| match (h, r) {
                    (None, Some(_)) => cfg.unmatched_prior,
                    _ => p,
                })
                .collect();
            dense_crf(&unary, colour, width, height, c)
        }
        None => probability.clone(),
    };
    let mask = smoothed.iter().map(|&p| p > 0.5).collect();
    ChangeMap {
        deviation,
        threshold,
        probability,
        smoothed,
        mask,
    }
}

/// F1 and IoU of a mask against ground truth, pixel by pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MaskScore {
    pub true_positive: u64,
    pub false_positive: u64,
    pub false_negative: u64,
}

impl MaskScore {
    pub fn of(mask: &[bool], truth: &[bool]) -> Self {
        let mut s = MaskScore::default();
        for (&m, &t) in mask.iter().zip(truth) {
            match (m, t) {
                (true, true) => s.true_positive += 1,
                (true, false) => s.false_positive += 1,
                (false, true) => s.false_negative += 1,
                (false, false) => {}
            }
        }
        s
    }

    /// Sums of several images' counts.
    pub fn add(&mut self, o: &MaskScore) {
        self.true_positive += o.true_positive;
        self.false_positive += o.false_positive;
        self.false_negative += o.false_negative;
    }

    /// 1 when both are empty (nothing changed and nothing was flagged).
    pub fn f1(&self) -> f64 {
        let tp = self.true_positive as f64;
        let denom = 2.0 * tp + (self.false_positive + self.false_negative) as f64;
        if denom == 0.0 { 1.0 } else { 2.0 * tp / denom }
    }

    pub fn iou(&self) -> f64 {
        let tp = self.true_positive as f64;
        let denom = tp + (self.false_positive + self.false_negative) as f64;
        if denom == 0.0 { 1.0 } else { tp / denom }
    }
}
