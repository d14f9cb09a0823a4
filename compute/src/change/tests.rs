//! Change detection on maps whose answer is known.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::lattice::Lattice;
use super::*;

/// Brute-force μ + κσ over the clipped window, for comparison.
fn threshold_by_hand(
    d: &[Option<f32>],
    w: usize,
    h: usize,
    r: usize,
    kappa: f32,
) -> Vec<Option<f32>> {
    let mut out = vec![None; d.len()];
    for y in 0..h {
        for x in 0..w {
            if d[y * w + x].is_none() {
                continue;
            }
            let mut vals = Vec::new();
            for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
                for xx in x.saturating_sub(r)..(x + r + 1).min(w) {
                    if let Some(v) = d[yy * w + xx] {
                        vals.push(f64::from(v));
                    }
                }
            }
            if vals.len() < 2 {
                continue;
            }
            let n = vals.len() as f64;
            let mean = vals.iter().sum::<f64>() / n;
            let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
            out[y * w + x] = Some((mean + f64::from(kappa) * var.sqrt()) as f32);
        }
    }
    out
}

#[test]
fn summed_area_threshold_equals_the_window_by_hand() {
    let (w, h) = (23, 17);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let d: Vec<Option<f32>> = (0..w * h)
        .map(|_| rng.gen_bool(0.85).then(|| rng.gen_range(0.0..0.2)))
        .collect();
    for r in [1, 4, 30] {
        let fast = adaptive_threshold(&d, w, h, r, 2.5);
        let slow = threshold_by_hand(&d, w, h, r, 2.5);
        for (a, b) in fast.iter().zip(&slow) {
            match (a, b) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 1e-5, "{a} vs {b} at r {r}"),
                (a, b) => assert_eq!(a.is_some(), b.is_some()),
            }
        }
    }
}

#[test]
fn deviation_and_probability_follow_equations_15_and_17() {
    let a = [Some([0.0, 0.0, 1.0]), None, Some([1.0, 2.0, 2.0])];
    let b = [Some([0.0, 0.0, 1.0]), Some([0.0; 3]), Some([0.0, 0.0, 0.0])];
    let d = deviation_map(&a, &b);
    assert_eq!(d, [Some(0.0), None, Some(3.0)]);
    let p = change_probability(&d, &[Some(0.0), Some(0.0), Some(3.0)], 0.5);
    assert_eq!(p, [0.5, 0.0, 0.5]);
    let p = change_probability(&[Some(1.0)], &[Some(0.0)], 0.5);
    assert!((p[0] - 1.0 / (1.0 + (-2.0f32).exp())).abs() < 1e-6);
}

/// Gaussian sums by brute force over every pair.
fn gaussian_by_hand(f: &[f32], d: usize, v: &[f32]) -> Vec<f32> {
    let n = v.len();
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    let r2: f32 = (0..d).map(|k| (f[i * d + k] - f[j * d + k]).powi(2)).sum();
                    (-0.5 * r2).exp() * v[j]
                })
                .sum()
        })
        .collect()
}

#[test]
fn the_lattice_approximates_a_normalised_gaussian_filter() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (d, extent) in [(2usize, 8.0f32), (5, 3.0)] {
        let n = 600;
        let f: Vec<f32> = (0..n * d).map(|_| rng.gen_range(0.0..extent)).collect();
        let v: Vec<f32> = (0..n).map(|_| rng.gen_range(0.0..1.0)).collect();
        let lattice = Lattice::new(&f, d);
        let (num, den) = (lattice.filter(&v, 1), lattice.filter(&vec![1.0; n], 1));
        let (bnum, bden) = (
            gaussian_by_hand(&f, d, &v),
            gaussian_by_hand(&f, d, &vec![1.0; n]),
        );
        let mean_abs = |g: &dyn Fn(usize) -> f32| (0..n).map(g).sum::<f32>() / n as f32;
        let err = mean_abs(&|i| (num[i] / den[i] - bnum[i] / bden[i]).abs());
        // What not filtering at all would miss by: the scale of the smoothing.
        let unfiltered = mean_abs(&|i| (v[i] - bnum[i] / bden[i]).abs());
        eprintln!("d {d}: lattice error {err:.4}, unfiltered {unfiltered:.4}");
        assert!(err < 0.1 * unfiltered, "d {d}: {err} vs {unfiltered}");
    }
}

fn wall(w: usize, h: usize) -> Vec<Option<[f32; 3]>> {
    (0..w * h).map(|_| Some([0.0, 0.0, 10.0])).collect()
}

#[test]
fn a_bulge_is_found_and_isolated_noise_is_not() {
    let (w, h) = (64, 48);
    let reference = wall(w, h);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    // Matching noise of a few millimetres everywhere, a few 3 cm outliers, and
    // a 10×8 patch 4 cm nearer.
    let mut new: Vec<Option<[f32; 3]>> = reference
        .iter()
        .map(|p| p.map(|p| [p[0], p[1], p[2] + rng.gen_range(-0.003..0.003)]))
        .collect();
    let mut truth = vec![false; w * h];
    for y in 20..28 {
        for x in 30..40 {
            new[y * w + x] = Some([0.0, 0.0, 9.96]);
            truth[y * w + x] = true;
        }
    }
    for &(x, y) in &[(5, 5), (50, 40), (10, 40), (60, 3)] {
        new[y * w + x] = Some([0.0, 0.0, 9.97]);
    }
    let grey = vec![[0.5f32; 3]; w * h];
    let raw = detect(
        &new,
        &reference,
        &grey,
        w,
        h,
        &ChangeConfig {
            crf: None,
            ..Default::default()
        },
    );
    let smoothed = detect(&new, &reference, &grey, w, h, &ChangeConfig::default());
    let (raw_s, crf_s) = (
        MaskScore::of(&raw.mask, &truth),
        MaskScore::of(&smoothed.mask, &truth),
    );
    assert!(
        raw_s.false_positive >= 4,
        "the outliers pass the threshold alone: {raw_s:?}"
    );
    assert!(
        crf_s.false_positive < raw_s.false_positive,
        "{crf_s:?} vs {raw_s:?}"
    );
    assert!(crf_s.f1() > 0.9, "{crf_s:?}");
}

#[test]
fn scores_count_pixels() {
    let s = MaskScore::of(&[true, true, false, false], &[true, false, true, false]);
    assert_eq!(
        (s.true_positive, s.false_positive, s.false_negative),
        (1, 1, 1)
    );
    assert!((s.f1() - 0.5).abs() < 1e-12 && (s.iou() - 1.0 / 3.0).abs() < 1e-12);
    assert_eq!(MaskScore::default().f1(), 1.0);
}
