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
    let (mut abs_sum, mut scored, mut hits, mut surface) = (0.0f64, 0usize, 0usize, 0usize);
    let mut cameras = Vec::new();
    let mut failures = Vec::new();
    let mut seconds = 0.0;
    for ((view, prior), truth) in epoch.views.iter().zip(&epoch.priors).zip(&epoch.coords) {
        surface += truth.iter().filter(|t| t.is_some()).count();
        let start = Instant::now();
        let found = localize(&view.image, prior, &render, &cfg);
        seconds += start.elapsed().as_secs_f64();
        match found {
            Ok(l) => {
                for (x, t) in l.coords.iter().zip(truth) {
                    if let (Some(x), Some(t)) = (x, t) {
                        let d = (0..3).map(|k| (x[k] - t[k]).powi(2)).sum::<f32>().sqrt();
                        abs_sum += f64::from(d);
                        scored += 1;
                        hits += usize::from(d <= 0.05);
                    }
                }
                cameras.push(Some(l.camera));
            }
            Err(e) => {
                failures.push(e.to_string());
                cameras.push(None);
            }
        }
    }
    let n = epoch.views.len();
    let row = LocalizationRow {
        span_months: epoch.month,
        branch: branch_name(branch),
        images: n,
        registered: n - failures.len(),
        mae_mm: if scored == 0 {
            f64::NAN
        } else {
            1000.0 * abs_sum / scored as f64
        },
        recall_5cm: hits as f64 / surface.max(1) as f64,
        seconds_per_image: seconds / n.max(1) as f64,
        failures,
    };
    (row, cameras)
}
