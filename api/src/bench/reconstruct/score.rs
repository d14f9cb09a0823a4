//! Scoring a cell of a synthetic scene against its truth: Chamfer and F1 of
//! the points (accuracy against the whole true surface, completeness against
//! the observed one), the rendered and the stereo depths' errors, and the
//! coverage ceilings of the training views.

use twinvault_compute::field::{PinholeCamera, TrainedField};
use twinvault_compute::metrics::{KdTree, chamfer_from_distances, f1_from_distances};
use twinvault_compute::reconstruct::render_view;

use super::scene::{BenchScene, in_some_frustum, views_seeing};
use super::{Method, Row};

/// Chamfer and F1 of `points` (inside the box and some route view) against
/// the truth; the rest of the row is left unmeasured (NaN, 0).
pub(super) fn score_geometry(
    data: &BenchScene,
    train_idx: &[usize],
    method: Method,
    points: &[[f64; 3]],
) -> Row {
    let cameras: Vec<PinholeCamera> = data.views.iter().map(|v| v.camera).collect();
    let pred: Vec<[f64; 3]> = points
        .iter()
        .filter(|p| inside(p, &data.roi) && in_some_frustum(&cameras, **p))
        .copied()
        .collect();
    // Accuracy against the whole true surface (a correct guess at an unseen
    // face is not an error); completeness against the observed surface.
    let (pred_to_gt, gt_to_pred) = if pred.is_empty() {
        (Vec::new(), vec![f64::INFINITY; data.gt_observed.len()])
    } else {
        (
            KdTree::new(&data.gt_points).nearest_distances(&pred),
            KdTree::new(&pred).nearest_distances(&data.gt_observed),
        )
    };
    let (by_one, by_two) = training_coverage(data, train_idx);
    let f10 = f1_from_distances(&pred_to_gt, &gt_to_pred, 0.10);
    let f5 = f1_from_distances(&pred_to_gt, &gt_to_pred, 0.05);
    Row {
        scene: data.name,
        method,
        views: train_idx.len(),
        chamfer_m: chamfer_from_distances(&pred_to_gt, &gt_to_pred),
        f1_10cm: f10.f1,
        f1_5cm: f5.f1,
        precision_10cm: f10.precision,
        recall_10cm: f10.recall,
        observed_by_one_training_view: by_one,
        observed_by_two_training_views: by_two,
        scored_points: pred.len(),
        psnr_db: f64::NAN,
        depth_rel_error: f64::NAN,
        stereo_matches: 0,
        stereo_rel_error: f64::NAN,
        seconds: f64::NAN,
        peak_mb: f64::NAN,
        mesh_triangles: 0,
    }
}

pub(super) fn median_depth_error(
    data: &BenchScene,
    trained: &TrainedField,
    views: &[usize],
) -> f64 {
    let mut errors = Vec::new();
    for &i in views {
        let cam = &data.views[i].camera;
        let r = render_view(trained, cam);
        for (p, gt) in data.depths[i].iter().enumerate() {
            if *gt <= 0.0 || r.opacity[p] < 0.5 {
                continue;
            }
            let ray = cam.ray(p % cam.width, p / cam.width);
            let cos = cam.depth_cosine(&ray);
            errors.push((f64::from(r.depth[p]) * cos - f64::from(*gt)).abs() / f64::from(*gt));
        }
    }
    if errors.is_empty() {
        f64::NAN
    } else {
        crate::bench::median(&mut errors)
    }
}

/// How many stereo depths the training views `train_idx` got, and their
/// median error against the true depth where the true point is in the box.
pub(super) fn stereo_accuracy(
    data: &BenchScene,
    train_idx: &[usize],
    stereo_depths: &[Vec<(usize, f32)>],
) -> (usize, f64) {
    let mut errors = Vec::new();
    for (depths, &i) in stereo_depths.iter().zip(train_idx) {
        let cam = &data.views[i].camera;
        for &(p, distance) in depths {
            let gt = f64::from(data.depths[i][p]);
            let ray = cam.ray(p % cam.width, p / cam.width);
            let cos = cam.depth_cosine(&ray);
            let truth = twinvault_compute::field::point(&ray, (gt / cos) as f32).map(f64::from);
            if gt > 0.0 && inside(&truth, &data.roi) {
                errors.push((f64::from(distance) * cos - gt).abs() / gt);
            }
        }
    }
    let matches = stereo_depths.iter().map(Vec::len).sum();
    (matches, crate::bench::median(&mut errors))
}

/// Shares of the observed surface that at least one, and at least two, of the
/// training views see.
fn training_coverage(data: &BenchScene, train_idx: &[usize]) -> (f64, f64) {
    let counts: Vec<usize> = data
        .gt_observed
        .iter()
        .map(|p| views_seeing(&data.views, &data.depths, train_idx, *p))
        .collect();
    let share =
        |k: usize| counts.iter().filter(|&&c| c >= k).count() as f64 / counts.len().max(1) as f64;
    (share(1), share(2))
}

pub(super) fn inside(p: &[f64; 3], roi: &[[f64; 3]; 2]) -> bool {
    (0..3).all(|k| p[k] >= roi[0][k] && p[k] <= roi[1][k])
}
