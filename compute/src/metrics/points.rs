//! Point-set reconstruction metrics: symmetric Chamfer distance and F1 at a
//! distance threshold, from one pair of nearest-neighbour passes.

use super::kdtree::KdTree;

/// Precision, recall and their harmonic mean at one distance threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct F1 {
    /// Share of predicted points within the threshold of the ground truth.
    pub precision: f64,
    /// Share of ground-truth points within the threshold of the prediction.
    pub recall: f64,
    /// `2pr / (p + r)`, 0 when both are 0.
    pub f1: f64,
}

/// The reconstruction metrics the seed paper reports, distances in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointMetrics {
    /// `(accuracy + completeness) / 2`.
    pub chamfer: f64,
    /// Mean distance from a predicted point to the ground truth.
    pub accuracy: f64,
    /// Mean distance from a ground-truth point to the prediction.
    pub completeness: f64,
    pub precision_10cm: f64,
    pub recall_10cm: f64,
    pub f1_10cm: f64,
    pub precision_5cm: f64,
    pub recall_5cm: f64,
    pub f1_5cm: f64,
}

/// Nearest-neighbour distances `(pred → gt, gt → pred)`; a point's distance is
/// infinite when the other set is empty.
pub fn nearest_distances_both(pred: &[[f64; 3]], gt: &[[f64; 3]]) -> (Vec<f64>, Vec<f64>) {
    let pred_to_gt = KdTree::new(gt).nearest_distances(pred);
    let gt_to_pred = KdTree::new(pred).nearest_distances(gt);
    (pred_to_gt, gt_to_pred)
}

/// Symmetric Chamfer distance `(mean_a d(a, B) + mean_b d(b, A)) / 2`: 0 for two
/// empty sets, infinite when exactly one is empty.
pub fn chamfer(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let (ab, ba) = nearest_distances_both(a, b);
    chamfer_from_distances(&ab, &ba)
}

/// F1 of `pred` against `gt` at threshold `tau` (metres, inclusive). An empty
/// prediction has precision 0, an empty ground truth recall 0.
pub fn f1_at(pred: &[[f64; 3]], gt: &[[f64; 3]], tau: f64) -> F1 {
    let (pg, gp) = nearest_distances_both(pred, gt);
    f1_from_distances(&pg, &gp, tau)
}

/// Every [`PointMetrics`] field from one pair of nearest-neighbour passes.
pub fn point_metrics(pred: &[[f64; 3]], gt: &[[f64; 3]]) -> PointMetrics {
    let (pg, gp) = nearest_distances_both(pred, gt);
    let (at_10, at_5) = (
        f1_from_distances(&pg, &gp, 0.10),
        f1_from_distances(&pg, &gp, 0.05),
    );
    PointMetrics {
        chamfer: chamfer_from_distances(&pg, &gp),
        accuracy: mean(&pg),
        completeness: mean(&gp),
        precision_10cm: at_10.precision,
        recall_10cm: at_10.recall,
        f1_10cm: at_10.f1,
        precision_5cm: at_5.precision,
        recall_5cm: at_5.recall,
        f1_5cm: at_5.f1,
    }
}

/// Chamfer distance from precomputed distance arrays.
pub fn chamfer_from_distances(pred_to_gt: &[f64], gt_to_pred: &[f64]) -> f64 {
    match (pred_to_gt.is_empty(), gt_to_pred.is_empty()) {
        (true, true) => 0.0,
        (false, false) => 0.5 * (mean(pred_to_gt) + mean(gt_to_pred)),
        _ => f64::INFINITY,
    }
}

/// F1 at `tau` from precomputed distance arrays.
pub fn f1_from_distances(pred_to_gt: &[f64], gt_to_pred: &[f64], tau: f64) -> F1 {
    let share_within = |d: &[f64]| {
        if d.is_empty() {
            0.0
        } else {
            d.iter().filter(|&&x| x <= tau).count() as f64 / d.len() as f64
        }
    };
    let (precision, recall) = (share_within(pred_to_gt), share_within(gt_to_pred));
    let sum = precision + recall;
    let f1 = if sum > 0.0 {
        2.0 * precision * recall / sum
    } else {
        0.0
    };
    F1 {
        precision,
        recall,
        f1,
    }
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `n` × `n` grid of points `step` apart in the plane `z`.
    fn plate(n: usize, step: f64, z: f64) -> Vec<[f64; 3]> {
        (0..n * n)
            .map(|i| [(i % n) as f64 * step, (i / n) as f64 * step, z])
            .collect()
    }

    #[test]
    fn offset_sets_have_chamfer_equal_to_the_offset() {
        let gt = plate(30, 0.5, 0.0);
        let pred = plate(30, 0.5, 0.07);
        assert!((chamfer(&pred, &gt) - 0.07).abs() < 1e-12);
        let m = point_metrics(&pred, &gt);
        assert!((m.accuracy - 0.07).abs() < 1e-12 && (m.completeness - 0.07).abs() < 1e-12);
        assert_eq!(
            (m.precision_10cm, m.recall_10cm, m.f1_10cm),
            (1.0, 1.0, 1.0)
        );
        assert_eq!((m.precision_5cm, m.recall_5cm, m.f1_5cm), (0.0, 0.0, 0.0));
    }

    #[test]
    fn identical_sets_score_perfectly() {
        let pts = plate(20, 0.3, 1.0);
        assert_eq!(chamfer(&pts, &pts), 0.0);
        assert_eq!(
            f1_at(&pts, &pts, 0.01),
            F1 {
                precision: 1.0,
                recall: 1.0,
                f1: 1.0
            }
        );
    }

    #[test]
    fn a_partial_prediction_has_full_precision_and_partial_recall() {
        let gt: Vec<[f64; 3]> = (0..11).map(|i| [f64::from(i), 0.0, 0.0]).collect();
        let pred = gt[..5].to_vec();
        let f1 = f1_at(&pred, &gt, 0.1);
        assert_eq!(f1.precision, 1.0);
        assert!((f1.recall - 5.0 / 11.0).abs() < 1e-12);
        let expected = 2.0 * f1.recall / (1.0 + f1.recall);
        assert!((f1.f1 - expected).abs() < 1e-12);
        // Ground truth 5..10 lie 1..6 m from point 4: completeness (1+…+6)/11, accuracy 0.
        assert!((chamfer(&pred, &gt) - 0.5 * 21.0 / 11.0).abs() < 1e-12);
    }

    #[test]
    fn empty_sets_follow_the_documented_conventions() {
        let pts = plate(3, 1.0, 0.0);
        assert_eq!(chamfer(&[], &[]), 0.0);
        assert_eq!(chamfer(&pts, &[]), f64::INFINITY);
        assert_eq!(f1_at(&[], &pts, 0.1).f1, 0.0);
    }
}
