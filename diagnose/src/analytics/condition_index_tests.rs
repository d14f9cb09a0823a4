//! The condition index: bounds, cost weighting, series over epochs and projection.

use super::condition_index::{
    ElementCondition, EpochCondition, HealthWeights, condition_index, index_series, projected_index,
};
use super::markov::{MarkovOptions, estimate_pairs};

fn el(code: &str, cost: f64, q: [f64; 4]) -> ElementCondition {
    ElementCondition {
        component: format!("{code}-a"),
        element_code: code.into(),
        replacement_cost: cost,
        quantities: q,
    }
}

#[test]
fn condition_index_bounds_and_cost_weighting() {
    let w = HealthWeights::default();
    assert_eq!(w.0, [1.0, 2.0 / 3.0, 1.0 / 3.0, 0.0]);
    let best = [
        el("12", 5.0, [10.0, 0.0, 0.0, 0.0]),
        el("107", 9.0, [3.0, 0.0, 0.0, 0.0]),
    ];
    assert!((condition_index(&best, &w).unwrap().index - 100.0).abs() < 1e-12);
    let worst = [
        el("12", 5.0, [0.0, 0.0, 0.0, 10.0]),
        el("107", 9.0, [0.0, 0.0, 0.0, 3.0]),
    ];
    assert_eq!(condition_index(&worst, &w).unwrap().index, 0.0);
    // Half CS2 half CS3 is health ½; a costlier CS1 element pulls the index up.
    let mixed = [
        el("12", 1.0, [0.0, 4.0, 4.0, 0.0]),
        el("107", 3.0, [2.0, 0.0, 0.0, 0.0]),
    ];
    let ci = condition_index(&mixed, &w).unwrap();
    assert!((ci.elements[0].health - 0.5).abs() < 1e-12);
    assert!((ci.index - 100.0 * (0.5 * 1.0 + 1.0 * 3.0) / 4.0).abs() < 1e-12);
    assert_eq!(ci.total_cost, 4.0);
}

#[test]
fn condition_index_leaves_out_uninspected_and_rejects_bad_input() {
    let w = HealthWeights::default();
    let els = [
        el("12", 2.0, [1.0, 0.0, 0.0, 0.0]),
        el("107", 8.0, [0.0; 4]),
    ];
    let ci = condition_index(&els, &w).unwrap();
    assert_eq!(ci.uninspected, ["107-a"]);
    assert_eq!(ci.index, 100.0);
    assert!(condition_index(&[el("12", 0.0, [1.0, 0.0, 0.0, 0.0])], &w).is_err());
    assert!(condition_index(&[el("12", -1.0, [1.0, 0.0, 0.0, 0.0])], &w).is_err());
    assert!(condition_index(&[el("12", 1.0, [1.0, -2.0, 0.0, 0.0])], &w).is_err());
    assert!(condition_index(&[], &w).is_err());
}

#[test]
fn condition_index_over_epochs_and_projected() {
    let w = HealthWeights::default();
    let epochs = [
        EpochCondition {
            date: "2024-01-01".into(),
            elements: vec![el("12", 1.0, [1.0, 0.0, 0.0, 0.0])],
        },
        EpochCondition {
            date: "2025-01-01".into(),
            elements: vec![el("12", 1.0, [0.5, 0.5, 0.0, 0.0])],
        },
    ];
    let s = index_series(&epochs, &w).unwrap();
    assert_eq!(s.len(), 2);
    assert_eq!(s[0].date, "2024-01-01");
    assert!((s[1].index - 100.0 * (0.5 + 0.5 * 2.0 / 3.0)).abs() < 1e-12);
    // Element 12 leaves CS1 a quarter of the time, CS2 half the time.
    let pairs = [
        (1, 1, 1),
        (1, 1, 1),
        (1, 1, 1),
        (1, 2, 1),
        (2, 2, 1),
        (2, 3, 1),
    ];
    let mut m12 = estimate_pairs(&pairs, &MarkovOptions::default()).unwrap();
    m12.element = "12".into();
    let model = [m12];
    let now = [
        el("12", 1.0, [1.0, 0.0, 0.0, 0.0]),
        el("999", 1.0, [1.0, 0.0, 0.0, 0.0]),
    ];
    let later: Vec<f64> = (0..5)
        .map(|n| projected_index(&now, &model, n, &w).unwrap().index)
        .collect();
    assert_eq!(later[0], 100.0);
    assert!(later.windows(2).all(|p| p[1] < p[0]), "{later:?}");
    // Element 999 has no model and stays at health 1: the index stays above 50.
    assert!(later[4] > 50.0);
    // Two years on: CS1 0.75² = 0.5625, CS2 0.75·0.25 + 0.25·0.5, CS3 the rest.
    let d = [0.5625, 0.3125, 0.125, 0.0];
    let got = model[0].predict(&[1.0, 0.0, 0.0, 0.0], 2);
    assert!((0..4).all(|i| (got[i] - d[i]).abs() < 1e-9), "{got:?}");
    let h12: f64 = (0..4).map(|i| d[i] * w.0[i]).sum();
    assert!((later[2] - 100.0 * (h12 + 1.0) / 2.0).abs() < 1e-9);
}
