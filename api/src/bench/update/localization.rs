//! The seed's Table 2 shape: each image of a later epoch localized from its
//! prior against the twin, per branch, X̂ scored against the true coordinates.

use std::time::Instant;

use serde::Serialize;
use twinvault_compute::field::{PinholeCamera, TrainedField, VoxelField};
use twinvault_compute::jobs::registration::{photographed_twin_view, twin_view};
use twinvault_compute::localize::{
    Branch, LocalizeConfig, PhotographChoice, ReferenceView, localize,
};
use twinvault_compute::reconstruct::InputView;

use super::data::EpochData;
use crate::bench::median;

/// One branch on one epoch span.
#[derive(Debug, Serialize)]
pub struct LocalizationRow {
    pub span_months: u32,
    pub branch: String,
    pub images: usize,
    pub registered: usize,
    /// Over pixels with both a true point and X̂, registered images only.
    pub mae_mm: f64,
    /// Share of every true-surface pixel (failed images included) whose X̂ is within 5 cm.
    pub recall_5cm: f64,
    /// The same two over the true points inside the twin's box: the asset.
    /// The background beyond the box (hillsides, the far bank) is in the
    /// images but not in the twin, and its X̂ is the box's edge, metres off.
    pub mae_in_box_mm: f64,
    pub recall_5cm_in_box: f64,
    pub seconds_per_image: f64,
    /// Median distance of the registered cameras' centres from the true ones.
    pub pose_error_mm: f64,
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

/// A registered image: the camera found and X̂ per pixel.
pub type Registered<'a> = (&'a PinholeCamera, &'a [Option<[f32; 3]>]);

/// Sums for MAE and recall over one set of pixels.
#[derive(Debug, Default)]
struct Tally {
    abs_sum: f64,
    scored: usize,
    hits: usize,
    surface: usize,
}

impl Tally {
    /// One pixel whose X̂ is `d` metres from its true point.
    fn add(&mut self, d: f32) {
        self.abs_sum += f64::from(d);
        self.scored += 1;
        self.hits += usize::from(d <= 0.05);
    }

    fn mae_mm(&self) -> f64 {
        if self.scored == 0 {
            f64::NAN
        } else {
            1000.0 * self.abs_sum / self.scored as f64
        }
    }

    fn recall(&self) -> f64 {
        self.hits as f64 / self.surface.max(1) as f64
    }
}

/// X̂ scored against the true coordinates, image by image, over every pixel
/// and over those whose true point is inside the twin's box.
#[derive(Debug)]
pub struct CoordScore<'a> {
    twin: &'a VoxelField,
    all: Tally,
    in_box: Tally,
    failures: Vec<String>,
    images: usize,
    pose_errors_m: Vec<f64>,
}

impl<'a> CoordScore<'a> {
    pub fn new(twin: &'a VoxelField) -> Self {
        Self {
            twin,
            all: Tally::default(),
            in_box: Tally::default(),
            failures: Vec::new(),
            images: 0,
            pose_errors_m: Vec::new(),
        }
    }

    /// One image: the camera found and its X̂ (`Err`: why it did not
    /// register) against the true camera and coordinates.
    pub fn add(
        &mut self,
        found: Result<Registered<'_>, String>,
        true_camera: &PinholeCamera,
        truth: &[Option<[f32; 3]>],
    ) {
        self.images += 1;
        let inside: Vec<bool> = truth
            .iter()
            .map(|t| t.is_some_and(|t| self.twin.corners(t).is_some()))
            .collect();
        self.all.surface += truth.iter().flatten().count();
        self.in_box.surface += inside.iter().filter(|i| **i).count();
        match found {
            Ok((camera, coords)) => {
                let (a, b) = (camera.centre(), true_camera.centre());
                let off = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
                self.pose_errors_m.push(off);
                for ((x, t), &inside) in coords.iter().zip(truth).zip(&inside) {
                    if let (Some(x), Some(t)) = (x, t) {
                        let d = (0..3).map(|k| (x[k] - t[k]).powi(2)).sum::<f32>().sqrt();
                        self.all.add(d);
                        if inside {
                            self.in_box.add(d);
                        }
                    }
                }
            }
            Err(why) => self.failures.push(why),
        }
    }

    pub fn row(mut self, span_months: u32, branch: String, seconds: f64) -> LocalizationRow {
        LocalizationRow {
            span_months,
            branch,
            images: self.images,
            registered: self.images - self.failures.len(),
            mae_mm: self.all.mae_mm(),
            recall_5cm: self.all.recall(),
            mae_in_box_mm: self.in_box.mae_mm(),
            recall_5cm_in_box: self.in_box.recall(),
            seconds_per_image: seconds / self.images.max(1) as f64,
            pose_error_mm: 1000.0 * median(&mut self.pose_errors_m),
            failures: self.failures,
        }
    }
}

/// What each image is registered against.
#[derive(Clone, Copy, Debug)]
pub enum Reference<'a> {
    /// The twin's render alone, as the seed does.
    Render,
    /// The render coloured through the nearest of these earlier photographs.
    Photographs(&'a [InputView]),
}

impl Reference<'_> {
    pub fn view(&self, twin: &TrainedField, camera: &PinholeCamera) -> ReferenceView {
        match self {
            Reference::Render => twin_view(twin, camera, MIN_OPACITY),
            Reference::Photographs(photos) => photographed_twin_view(
                twin,
                photos,
                &PhotographChoice::default(),
                camera,
                MIN_OPACITY,
            ),
        }
    }
}

/// Opacity from which a rendered pixel has a world point.
pub const MIN_OPACITY: f32 = 0.5;

/// Localizes `epoch`'s images as `cfg` says against `reference`; the refined
/// cameras (`None` where registration failed) come back with the row.
pub fn localize_epoch(
    twin: &TrainedField,
    epoch: &EpochData,
    cfg: LocalizeConfig,
    reference: Reference<'_>,
) -> (LocalizationRow, Vec<Option<PinholeCamera>>) {
    let render = |c: &PinholeCamera| reference.view(twin, c);
    let mut score = CoordScore::new(&twin.field);
    let mut cameras = Vec::new();
    let mut seconds = 0.0;
    for ((view, prior), truth) in epoch.views.iter().zip(&epoch.priors).zip(&epoch.coords) {
        let start = Instant::now();
        let found = localize(&view.image, prior, &render, &cfg);
        seconds += start.elapsed().as_secs_f64();
        match &found {
            Ok(l) => score.add(Ok((&l.camera, &l.coords)), &view.camera, truth),
            Err(e) => score.add(Err(e.to_string()), &view.camera, truth),
        }
        cameras.push(found.ok().map(|l| l.camera));
    }
    let mut name = branch_name(cfg.branch).to_string();
    if let Reference::Render = reference {
        name += ", render";
    }
    match (cfg.warp_middle_rounds, cfg.warp_final_view) {
        (false, false) => name += ", every round rendered",
        (true, false) => name += ", final pose rendered",
        (false, true) => name += ", final pose warped",
        (true, true) => {}
    }
    (score.row(epoch.month, name, seconds), cameras)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_beyond_the_twins_box_count_in_every_pixel_figure_but_not_in_the_boxs() {
        // A 1 m box at the origin; a camera somewhere in front of it.
        let twin = VoxelField::empty([11, 11, 11], [0.0, 0.0, 0.0], 0.1, 1e-4);
        let camera = PinholeCamera {
            fx: 10.0,
            fy: 10.0,
            cx: 1.0,
            cy: 1.0,
            width: 2,
            height: 2,
            c2w: [
                [1.0, 0.0, 0.0, 0.5],
                [0.0, 1.0, 0.0, 0.5],
                [0.0, 0.0, 1.0, -2.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
        };
        // In the box: 2 cm and 10 cm off; beyond it, a hillside 3 m off; no surface.
        let truth = [
            Some([0.5, 0.5, 0.5]),
            Some([0.2, 0.8, 0.9]),
            Some([0.5, 0.5, 9.0]),
            None,
        ];
        let found = [
            Some([0.5, 0.5, 0.52]),
            Some([0.3, 0.8, 0.9]),
            Some([0.5, 0.5, 6.0]),
            None,
        ];
        let mut score = CoordScore::new(&twin);
        score.add(Ok((&camera, &found)), &camera, &truth);
        // A second image that failed still counts its surface in the recall.
        score.add(Err("no pose".into()), &camera, &truth);
        let row = score.row(12, "fused".into(), 1.0);
        assert!(
            (row.mae_mm - (20.0 + 100.0 + 3000.0) / 3.0).abs() < 0.5,
            "{}",
            row.mae_mm
        );
        assert!(
            (row.mae_in_box_mm - 60.0).abs() < 0.5,
            "{}",
            row.mae_in_box_mm
        );
        assert!((row.recall_5cm - 1.0 / 6.0).abs() < 1e-9);
        assert!((row.recall_5cm_in_box - 1.0 / 4.0).abs() < 1e-9);
        assert_eq!((row.images, row.registered), (2, 1));
    }
}
