//! Crack segmentation scores with a pixel tolerance, the CrackForest protocol: a
//! predicted pixel is correct if a ground-truth pixel lies within `tol` pixels,
//! and a ground-truth pixel is found if a predicted one lies within `tol`.

use crate::raster::distance_sq;

/// Pixel counts of one or more images, summed; scores follow from them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counts {
    /// Predicted pixels near a ground-truth pixel.
    pub matched_pred: u64,
    pub pred: u64,
    /// Ground-truth pixels near a predicted pixel.
    pub matched_gt: u64,
    pub gt: u64,
}

impl Counts {
    /// The counts of one prediction against its ground truth (booleans, rows first).
    pub fn of(pred: &[bool], gt: &[bool], w: usize, h: usize, tol: f32) -> Self {
        let (to_gt, to_pred) = (distance_sq(gt, w, h), distance_sq(pred, w, h));
        let near = |on: &[bool], d: &[f32]| {
            on.iter()
                .zip(d)
                .filter(|&(&o, &d)| o && d <= tol * tol)
                .count() as u64
        };
        Counts {
            matched_pred: near(pred, &to_gt),
            pred: pred.iter().filter(|&&p| p).count() as u64,
            matched_gt: near(gt, &to_pred),
            gt: gt.iter().filter(|&&g| g).count() as u64,
        }
    }

    /// Precision; 1 when nothing was predicted (nothing wrong was said).
    pub fn precision(&self) -> f64 {
        if self.pred == 0 {
            1.0
        } else {
            self.matched_pred as f64 / self.pred as f64
        }
    }

    /// Recall; 1 when there was nothing to find.
    pub fn recall(&self) -> f64 {
        if self.gt == 0 {
            1.0
        } else {
            self.matched_gt as f64 / self.gt as f64
        }
    }

    pub fn f1(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }
}

impl std::ops::Add for Counts {
    type Output = Counts;
    fn add(self, o: Counts) -> Counts {
        Counts {
            matched_pred: self.matched_pred + o.matched_pred,
            pred: self.pred + o.pred,
            matched_gt: self.matched_gt + o.matched_gt,
            gt: self.gt + o.gt,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prediction_two_pixels_off_counts_and_three_off_does_not() {
        let (w, h) = (10, 10);
        let line = |x: usize| (0..w * h).map(|i| i % w == x).collect::<Vec<bool>>();
        let gt = line(4);
        let near = Counts::of(&line(6), &gt, w, h, 2.0);
        assert_eq!((near.precision(), near.recall()), (1.0, 1.0));
        let far = Counts::of(&line(7), &gt, w, h, 2.0);
        assert_eq!((far.precision(), far.recall(), far.f1()), (0.0, 0.0, 0.0));
        let half = Counts::of(&line(4), &gt, w, h, 2.0) + far;
        assert!((half.precision() - 0.5).abs() < 1e-12);
    }
}
