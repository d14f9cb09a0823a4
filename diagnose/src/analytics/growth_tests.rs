//! Growth fits against known curves, edge cases, and the interval's coverage on noisy lines.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::growth::{self, Crossing, Model};
use super::t_quantile_975;

#[test]
fn growth_of_an_exact_line_crosses_where_the_line_does() {
    let pts: Vec<(f64, f64)> = (0..6)
        .map(|t| (f64::from(t), 1.0 + 2.0 * f64::from(t)))
        .collect();
    let g = growth::fit(&pts).unwrap();
    assert_eq!(g.chosen, Model::Linear);
    assert!((g.rate() - 2.0).abs() < 1e-12);
    let Crossing::Predicted {
        years,
        earliest,
        latest,
    } = g.crossing(15.0)
    else {
        panic!()
    };
    assert!((years - 7.0).abs() < 1e-9);
    // No residual: the interval collapses onto the prediction.
    assert!((earliest.unwrap() - 7.0).abs() < 1e-6 && (latest.unwrap() - 7.0).abs() < 1e-6);
    assert_eq!(g.crossing(11.0), Crossing::Reached { years: 5.0 });
}

#[test]
fn growth_of_an_exact_exponential_chooses_it() {
    let pts: Vec<(f64, f64)> = (0..6)
        .map(|t| (f64::from(t), 0.2 * (0.3 * f64::from(t)).exp()))
        .collect();
    let g = growth::fit(&pts).unwrap();
    assert_eq!(g.chosen, Model::Exponential);
    assert!((g.rate() - 0.3).abs() < 1e-9);
    assert!((g.value_at(10.0) - 0.2 * 3.0_f64.exp()).abs() < 1e-9);
    let Crossing::Predicted { years, .. } = g.crossing(1.27) else {
        panic!()
    };
    assert!((years - (1.27_f64 / 0.2).ln() / 0.3).abs() < 1e-9);
}

#[test]
fn growth_that_does_not_grow_never_crosses() {
    let falling = growth::fit(&[(0.0, 3.0), (1.0, 2.5), (2.0, 2.6), (3.0, 2.0)]).unwrap();
    assert!(falling.rate() < 0.0);
    assert_eq!(falling.crossing(5.0), Crossing::Never);
    let flat = growth::fit(&[(0.0, 2.0), (1.0, 2.0), (2.0, 2.0)]).unwrap();
    assert_eq!(flat.crossing(5.0), Crossing::Never);
}

#[test]
fn growth_edge_cases() {
    assert!(growth::fit(&[]).is_err());
    assert!(growth::fit(&[(1.0, 2.0)]).is_err());
    assert!(
        growth::fit(&[(1.0, 2.0), (1.0, 3.0)]).is_err(),
        "one time only"
    );
    assert!(growth::fit(&[(0.0, f64::NAN), (1.0, 3.0)]).is_err());
    // Two points: a line without an interval.
    let two = growth::fit(&[(2020.0, 1.0), (2022.0, 2.0)]).unwrap();
    assert_eq!(two.chosen, Model::Linear);
    assert!(two.exponential.is_none() && two.linear.slope_interval.is_none());
    let Crossing::Predicted {
        years,
        earliest,
        latest,
    } = two.crossing(3.0)
    else {
        panic!()
    };
    assert!((years - 2024.0).abs() < 1e-9 && earliest.is_none() && latest.is_none());
    // A zero value rules the exponential out.
    let zero = growth::fit(&[(0.0, 0.0), (1.0, 1.0), (2.0, 4.0), (3.0, 9.0)]).unwrap();
    assert!(zero.exponential.is_none());
    assert_eq!(zero.chosen, Model::Linear);
}

#[test]
fn growth_interval_of_noisy_lines_covers_the_true_slope_about_95_percent() {
    // Five points (t with 3 degrees of freedom): a normal quantile would undercover.
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let (runs, mut covered, mut crossing_bracketed) = (2000, 0, 0);
    for _ in 0..runs {
        let pts: Vec<(f64, f64)> = (0..5)
            .map(|t| {
                let t = f64::from(t);
                let noise: f64 = (0..12).map(|_| rng.r#gen::<f64>()).sum::<f64>() - 6.0;
                (t, 0.3 + 0.1 * t + 0.05 * noise)
            })
            .collect();
        let g = growth::fit(&pts).unwrap();
        let (lo, hi) = g.linear.slope_interval.unwrap();
        covered += usize::from(lo <= 0.1 && 0.1 <= hi);
        if let Crossing::Predicted {
            years,
            earliest: Some(e),
            latest,
        } = g.crossing_with(Model::Linear, 1.27).unwrap()
        {
            assert!(e <= years && latest.is_none_or(|l| years <= l));
            crossing_bracketed += usize::from(e <= 9.7 && latest.is_none_or(|l| 9.7 <= l));
        }
    }
    let rate = covered as f64 / runs as f64;
    assert!((0.93..=0.97).contains(&rate), "coverage {rate}");
    assert!(
        crossing_bracketed as f64 / runs as f64 > 0.85,
        "{crossing_bracketed}"
    );
    assert!((t_quantile_975(3).unwrap() - 3.182446).abs() < 1e-6);
}

#[test]
fn growth_prefers_the_exponential_for_multiplicative_noise() {
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let (runs, mut exp_chosen) = (200, 0);
    for _ in 0..runs {
        let pts: Vec<(f64, f64)> = (0..10)
            .map(|t| {
                let t = f64::from(t);
                let noise = rng.gen_range(-0.05..0.05_f64);
                (t, 0.1 * (0.4 * t + noise).exp())
            })
            .collect();
        exp_chosen += usize::from(growth::fit(&pts).unwrap().chosen == Model::Exponential);
    }
    assert!(exp_chosen > runs * 9 / 10, "{exp_chosen}/{runs}");
}
