//! The seed's Table 2 shape: each image of a later epoch localized from its
//! prior against the twin, per branch, X̂ scored against the true coordinates.

use std::time::Instant;

use serde::Serialize;
use twinvault_compute::field::{PinholeCamera, TrainedField};
use twinvault_compute::localize::{Branch, LocalizeConfig, ReferenceView, localize};
use twinvault_compute::reconstruct::render_view;

use super::data::EpochData;

/// One branch on one epoch span.
#[derive(Debug, Serialize)]
pub struct LocalizationRow {
    pub span_months: u32,
    pub branch: &'static str,
    pub images: usize,
    pub registered: usize,
    /// Over pixels with both a true point and X̂, registered images only.
    pub mae_mm: f64,
    /// Share of every true-surface pixel (failed images included) whose X̂ is within 5 cm.
    pub recall_5cm: f64,
    pub seconds_per_image: f64,
    /// Per failed image, the figure that failed.
    pub failures: Vec<String>,
}

pub fn branch_name(b: Branch) -> &'static str {
    match b {
        Branch::Spatial => "spatial",
        Branch::Frequency => "frequency",
        Branch::Fused => "fused",
    }
}

/// X̂ scored against the true coordinates, image by image.
#[derive(Debug, Default)]
pub struct CoordScore {
    abs_sum: f64,
    scored: usize,
    hits: usize,
    surface: usize,
    failures: Vec<String>,
    images: usize,
}

impl CoordScore {
    /// One image: its X̂ (`Err`: why it did not register) against `truth`.
    pub fn add(&mut self, found: Result<&[Option<[f32; 3]>], String>, truth: &[Option<[f32; 3]>]) {
        self.images += 1;
        self.surface += truth.iter().filter(|t| t.is_some()).count();
        match found {
            Ok(coords) => {
                for (x, t) in coords.iter().zip(truth) {
                    if let (Some(x), Some(t)) = (x, t) {
                        let d = (0..3).map(|k| (x[k] - t[k]).powi(2)).sum::<f32>().sqrt();
                        self.abs_sum += f64::from(d);
                        self.scored += 1;
                        self.hits += usize::from(d <= 0.05);
                    }
                }
            }
            Err(why) => self.failures.push(why),
        }
    }

    pub fn row(self, span_months: u32, branch: &'static str, seconds: f64) -> LocalizationRow {
        LocalizationRow {
            span_months,
            branch,
            images: self.images,
            registered: self.images - self.failures.len(),
            mae_mm: if self.scored == 0 {
                f64::NAN
            } else {
                1000.0 * self.abs_sum / self.scored as f64
            },
            recall_5cm: self.hits as f64 / self.surface.max(1) as f64,
            seconds_per_image: seconds / self.images.max(1) as f64,
            failures: self.failures,
        }
    }
}

/// Localizes `epoch`'s images with `branch`; the refined cameras (the prior
/// where registration failed) come back with the row.
pub fn localize_epoch(
    twin: &TrainedField,
    epoch: &EpochData,
    branch: Branch,
) -> (LocalizationRow, Vec<Option<PinholeCamera>>) {
    let cfg = LocalizeConfig {
        branch,
        ..LocalizeConfig::default()
    };
    let render = |c: &PinholeCamera| ReferenceView::from_rendered(c, render_view(twin, c), 0.5);
    let mut score = CoordScore::default();
    let mut cameras = Vec::new();
    let mut seconds = 0.0;
    for ((view, prior), truth) in epoch.views.iter().zip(&epoch.priors).zip(&epoch.coords) {
        let start = Instant::now();
        let found = localize(&view.image, prior, &render, &cfg);
        seconds += start.elapsed().as_secs_f64();
        match &found {
            Ok(l) => score.add(Ok(&l.coords), truth),
            Err(e) => score.add(Err(e.to_string()), truth),
        }
        cameras.push(found.ok().map(|l| l.camera));
    }
    (
        score.row(epoch.month, branch_name(branch), seconds),
        cameras,
    )
}
