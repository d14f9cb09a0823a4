//! A crack's width along its centre line, and its maximum read off a smoothed
//! profile. Each crack pixel's covered area goes to its nearest centre-line
//! pixel; each branch of the centre line then holds (arc length, area, length
//! element) samples, and a local linear fit over them is the width at each
//! point. A local linear fit, not a moving mean: at the crack's ends, where a
//! tapering crack is widest, a mean would pull the width toward the middle.

use super::camera::{V3, WorldMap, norm, sub};
use super::crack::chain_length;
use super::skeleton::branches;

/// One centre-line pixel: where it lies along its branch and what it covers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileSample {
    /// Arc length from the branch's first pixel, metres.
    pub arc_m: f64,
    /// Crack area assigned to this pixel, m².
    pub covered_m2: f64,
    /// Length of centre line this pixel stands for, metres.
    pub step_m: f64,
}

/// Search radius (pixels) for a crack pixel's nearest centre-line pixel.
const NEAREST_PX: isize = 5;

/// The samples of each branch of skeleton `skel`, with `covered` (m² per pixel,
/// rows first) assigned to the nearest skeleton pixel.
pub fn width_samples(skel: &[bool], covered: &[f64], map: &WorldMap) -> Vec<Vec<ProfileSample>> {
    let (w, h) = (map.width, map.height);
    let mut at_skel = vec![0.0f64; w * h];
    for q in (0..w * h).filter(|&q| covered[q] != 0.0) {
        let (qx, qy) = ((q % w) as isize, (q / w) as isize);
        let mut best: Option<(isize, usize)> = None;
        for dy in -NEAREST_PX..=NEAREST_PX {
            for dx in -NEAREST_PX..=NEAREST_PX {
                let (x, y) = (qx + dx, qy + dy);
                if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
                    continue;
                }
                let s = y as usize * w + x as usize;
                let d = dx * dx + dy * dy;
                if skel[s] && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, s));
                }
            }
        }
        if let Some((_, s)) = best {
            at_skel[s] += covered[q];
        }
    }
    branches(skel, w, h)
        .into_iter()
        .map(|chain| {
            // Pixel steps zigzag: scale them to the chord-smoothed length.
            let mut gaps: Vec<f64> = chain
                .windows(2)
                .map(|p| norm(sub(map.points[p[1]], map.points[p[0]])))
                .collect();
            let pts: Vec<V3> = chain.iter().map(|&p| map.points[p]).collect();
            let zigzag: f64 = gaps.iter().sum();
            if zigzag > 0.0 {
                let scale = chain_length(&pts) / zigzag;
                gaps.iter_mut().for_each(|g| *g *= scale);
            }
            // A junction pixel ends several branches: its area counts once.
            let mut arc = 0.0;
            chain
                .iter()
                .enumerate()
                .map(|(i, &p)| {
                    if i > 0 {
                        arc += gaps[i - 1];
                    }
                    let before = if i > 0 { gaps[i - 1] } else { 0.0 };
                    let after = gaps.get(i).copied().unwrap_or(0.0);
                    let step = if chain.len() == 1 {
                        0.0
                    } else {
                        (before + after) / 2.0
                    };
                    ProfileSample {
                        arc_m: arc,
                        covered_m2: std::mem::take(&mut at_skel[p]),
                        step_m: step,
                    }
                })
                .collect()
        })
        .collect()
}

/// The largest width along one branch: at each sample, the local linear fit
/// of width against arc length with Gaussian weights of scale `sigma_m`, each
/// sample weighted by the length it stands for. `None` for an empty branch.
pub fn max_local_linear_width(samples: &[ProfileSample], sigma_m: f64) -> Option<f64> {
    let mut best: Option<f64> = None;
    for c in samples {
        let (mut s0, mut s1, mut s2, mut t0, mut t1) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for s in samples.iter().filter(|s| s.step_m > 0.0) {
            let d = s.arc_m - c.arc_m;
            let k = (-0.5 * (d / sigma_m).powi(2)).exp() * s.step_m;
            let width = s.covered_m2 / s.step_m;
            (s0, s1, s2) = (s0 + k, s1 + k * d, s2 + k * d * d);
            (t0, t1) = (t0 + k * width, t1 + k * d * width);
        }
        if s0 <= 0.0 {
            continue;
        }
        let det = s0 * s2 - s1 * s1;
        // Too few samples on one side to fit a slope: the weighted mean.
        let fit = if det > 1e-12 * s0 * s0 * sigma_m * sigma_m {
            (s2 * t0 - s1 * t1) / det
        } else {
            t0 / s0
        };
        best = Some(best.map_or(fit, |b: f64| b.max(fit)));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plane 1 mm per pixel, rows first.
    fn flat_map(w: usize, h: usize) -> WorldMap {
        WorldMap {
            width: w,
            height: h,
            points: (0..w * h)
                .map(|p| [(p % w) as f64 * 1e-3, (p / w) as f64 * 1e-3, 0.0])
                .collect(),
            valid: vec![true; w * h],
        }
    }

    #[test]
    fn each_pixel_area_goes_to_its_nearest_centre_line_pixel_once() {
        let (w, h) = (40, 9);
        let map = flat_map(w, h);
        // A horizontal centre line on row 4 from x = 5 to 34; area on rows 3..=5.
        let skel: Vec<bool> = (0..w * h)
            .map(|p| p / w == 4 && (5..35).contains(&(p % w)))
            .collect();
        let covered: Vec<f64> = (0..w * h)
            .map(|p| {
                if (3..=5).contains(&(p / w)) && (5..35).contains(&(p % w)) {
                    1e-6
                } else {
                    0.0
                }
            })
            .collect();
        let branches = width_samples(&skel, &covered, &map);
        assert_eq!(branches.len(), 1);
        let b = &branches[0];
        assert_eq!(b.len(), 30);
        let total: f64 = b.iter().map(|s| s.covered_m2).sum();
        assert!((total - 90e-6).abs() < 1e-12, "{total}");
        assert!((b.last().unwrap().arc_m - 29e-3).abs() < 1e-9);
        // Inner pixels stand for 1 mm of line and hold their column's 3 pixels.
        assert!((b[10].step_m - 1e-3).abs() < 1e-9 && (b[10].covered_m2 - 3e-6).abs() < 1e-12);
    }

    #[test]
    fn a_tapering_width_is_read_at_its_wide_end_where_a_mean_would_fall_short() {
        // Width falls linearly from 0.5 mm to 0.1 mm over 100 samples 1 mm apart,
        // with a deterministic ±0.2 mm ripple.
        let samples: Vec<ProfileSample> = (0..100)
            .map(|i| {
                let t = f64::from(i) / 99.0;
                let ripple = 0.2e-3 * (f64::from(i) * 2.3).sin();
                ProfileSample {
                    arc_m: f64::from(i) * 1e-3,
                    covered_m2: (0.5e-3 - 0.4e-3 * t + ripple) * 1e-3,
                    step_m: 1e-3,
                }
            })
            .collect();
        let max = max_local_linear_width(&samples, 0.05).unwrap();
        assert!((max - 0.5e-3).abs() < 0.04e-3, "{max}");
        // A Gaussian mean of the same scale at the wide end, for contrast.
        let (mut num, mut den) = (0.0, 0.0);
        for s in &samples {
            let k = (-0.5 * (s.arc_m / 0.05).powi(2)).exp();
            (num, den) = (num + k * s.covered_m2 / s.step_m, den + k);
        }
        assert!(num / den < 0.42e-3, "{}", num / den);
        assert_eq!(max_local_linear_width(&[], 0.05), None);
    }
}
