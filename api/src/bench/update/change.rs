//! The seed's Figure 6 shape: change masks from the new epoch's evidence
//! against the twin, for several κ and for one fixed threshold, scored
//! against the synthetic ground truth's geometric change.

use serde::Serialize;
use twinvault_compute::change::{ChangeConfig, MaskScore, detect, detect_fixed};
use twinvault_compute::field::TrainView;
use twinvault_compute::update::ViewEvidence;

use crate::bench::median;

/// κ of equation 16 swept, the seed's 2.5 in the middle.
pub const KAPPAS: [f32; 5] = [1.5, 2.0, 2.5, 3.0, 3.5];

/// The fixed threshold compared, metres: twice the default noise floor.
pub const FIXED_THRESHOLD_M: f32 = 0.02;

#[derive(Debug, Serialize)]
pub struct ChangeRow {
    pub span_months: u32,
    /// `kappa=2.5` or `fixed=0.02m`.
    pub threshold: String,
    pub f1: f64,
    pub iou: f64,
    pub flagged_fraction: f64,
    pub true_fraction: f64,
}

fn row(span: u32, threshold: String, score: MaskScore, pixels: usize) -> ChangeRow {
    let n = pixels.max(1) as f64;
    ChangeRow {
        span_months: span,
        threshold,
        f1: score.f1(),
        iou: score.iou(),
        flagged_fraction: (score.true_positive + score.false_positive) as f64 / n,
        true_fraction: (score.true_positive + score.false_negative) as f64 / n,
    }
}

/// Rows for every κ and the fixed threshold, on evidence gathered once.
pub fn sweep(
    span: u32,
    views: &[TrainView],
    evidence: &[ViewEvidence],
    truth: &[Vec<bool>],
    base: &ChangeConfig,
) -> Vec<ChangeRow> {
    let pixels: usize = truth.iter().map(Vec::len).sum();
    let mut rows = Vec::new();
    for kappa in KAPPAS {
        let cfg = ChangeConfig { kappa, ..*base };
        let mut score = MaskScore::default();
        for ((v, e), t) in views.iter().zip(evidence).zip(truth) {
            let c = &v.camera;
            let map = detect(&e.x_hat, &e.x_ref, &v.rgb, c.width, c.height, &cfg);
            score.add(&MaskScore::of(&map.mask, t));
        }
        rows.push(row(span, format!("kappa={kappa}"), score, pixels));
    }
    let mut score = MaskScore::default();
    for ((v, e), t) in views.iter().zip(evidence).zip(truth) {
        let c = &v.camera;
        let map = detect_fixed(
            &e.x_hat,
            &e.x_ref,
            &v.rgb,
            c.width,
            c.height,
            FIXED_THRESHOLD_M,
            base,
        );
        score.add(&MaskScore::of(&map.mask, t));
    }
    rows.push(row(
        span,
        format!("fixed={FIXED_THRESHOLD_M}m"),
        score,
        pixels,
    ));
    rows
}

/// What equation 15 has to work with on one span: how much of the truly
/// changed surface has an X̂ at all, and the deviation on and off it.
#[derive(Debug, Serialize)]
pub struct EvidenceCoverage {
    pub span_months: u32,
    pub changed_pixels: usize,
    /// Changed pixels with an X̂ (the new epoch matched there) and an X_ref.
    pub changed_with_deviation: usize,
    /// Every pixel with both, changed or not.
    pub pixels_with_deviation: usize,
    /// Median ‖X̂ − X_ref‖ over changed and unchanged pixels, metres (NaN: none).
    pub median_deviation_changed_m: f64,
    pub median_deviation_unchanged_m: f64,
}

impl EvidenceCoverage {
    pub fn of(span: u32, evidence: &[ViewEvidence], truth: &[Vec<bool>]) -> Self {
        let (mut on, mut off) = (Vec::new(), Vec::new());
        for (e, t) in evidence.iter().zip(truth) {
            for (d, &changed) in e.change.deviation.iter().zip(t) {
                match (d, changed) {
                    (Some(d), true) => on.push(f64::from(*d)),
                    (Some(d), false) => off.push(f64::from(*d)),
                    (None, _) => {}
                }
            }
        }
        Self {
            span_months: span,
            changed_pixels: truth.iter().flatten().filter(|c| **c).count(),
            changed_with_deviation: on.len(),
            pixels_with_deviation: on.len() + off.len(),
            median_deviation_changed_m: median(&mut on),
            median_deviation_unchanged_m: median(&mut off),
        }
    }
}
