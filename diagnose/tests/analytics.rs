//! Markov deterioration chains recovered from inspections simulated with a known
//! matrix and a seeded RNG, and the adapters from stored tracks.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use twinvault_diagnose::analytics::growth;
use twinvault_diagnose::analytics::markov::{
    self, Inspection, MarkovOptions, Matrix, StateHistory, estimate, estimate_pairs,
};
use twinvault_diagnose::analytics::years;
use twinvault_schema::record::{DefectTrack, Measurement};

const TRUE_P: Matrix = [
    [0.85, 0.12, 0.03, 0.0],
    [0.0, 0.80, 0.15, 0.05],
    [0.0, 0.0, 0.75, 0.25],
    [0.0, 0.0, 0.0, 1.0],
];

fn step(rng: &mut ChaCha8Rng, p: &Matrix, s: usize) -> usize {
    let u: f64 = rng.r#gen();
    let mut acc = 0.0;
    for (j, v) in p[s].iter().enumerate() {
        acc += v;
        if u < acc {
            return j;
        }
    }
    s
}

/// Units of element `element` followed yearly, inspected every `gap(rng)` years
/// (with `jitter` years of timing noise), `inspections` times from CS1.
fn simulate(
    p: &Matrix,
    units: usize,
    inspections: usize,
    seed: u64,
    gap: impl Fn(&mut ChaCha8Rng) -> u32,
    jitter: f64,
) -> Vec<StateHistory> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..units)
        .map(|u| {
            let (mut s, mut year) = (0, 0u32);
            let mut ins = vec![Inspection {
                years: 0.0,
                state: 1,
            }];
            for _ in 1..inspections {
                let g = gap(&mut rng);
                for _ in 0..g {
                    s = step(&mut rng, p, s);
                }
                year += g;
                let noise = rng.gen_range(-jitter..=jitter);
                ins.push(Inspection {
                    years: f64::from(year) + noise,
                    state: s as u8 + 1,
                });
            }
            StateHistory {
                element: "12".into(),
                unit: format!("u{u}"),
                inspections: ins,
            }
        })
        .collect()
}

fn assert_close(m: &Matrix, want: &Matrix, tol: f64) {
    for i in 0..4 {
        for j in 0..4 {
            assert!(
                (m[i][j] - want[i][j]).abs() < tol,
                "[{i}][{j}]: {:?} vs {:?}",
                m,
                want
            );
        }
    }
}

fn assert_stochastic(m: &Matrix) {
    for row in m {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{row:?}");
        assert!(row.iter().all(|&v| v >= 0.0), "{row:?}");
    }
}

#[test]
fn markov_recovers_a_known_chain_from_yearly_inspections() {
    let h = simulate(&TRUE_P, 3000, 8, 7, |_| 1, 0.0);
    let models = estimate(&h, &MarkovOptions::default()).unwrap();
    assert_eq!(models.len(), 1);
    let m = &models[0];
    assert_eq!(m.element, "12");
    assert_stochastic(&m.matrix);
    assert_close(&m.matrix, &TRUE_P, 0.02);
    assert_eq!(m.pairs, 3000 * 7);
}

#[test]
fn markov_recovers_a_known_chain_from_mixed_intervals() {
    // Yearly or biennial, with up to a month and a half of timing noise.
    let h = simulate(&TRUE_P, 3000, 6, 11, |r| r.gen_range(1..=2), 0.12);
    let m = &estimate(&h, &MarkovOptions::default()).unwrap()[0];
    assert_stochastic(&m.matrix);
    assert_close(&m.matrix, &TRUE_P, 0.025);
    // Biennial-only data still identifies the yearly matrix (EM over the gaps).
    let h2 = simulate(&TRUE_P, 3000, 5, 13, |_| 2, 0.0);
    let m2 = &estimate(&h2, &MarkovOptions::default()).unwrap()[0];
    assert_close(&m2.matrix, &TRUE_P, 0.03);
    assert!(m2.iterations > 1);
}

#[test]
fn markov_period_scales_the_matrix() {
    // Inspected every two years and estimated with a two-year period: P².
    let h = simulate(&TRUE_P, 3000, 6, 17, |_| 2, 0.0);
    let opts = MarkovOptions {
        period_years: 2.0,
        ..MarkovOptions::default()
    };
    let m = &estimate(&h, &opts).unwrap()[0];
    assert_close(&m.matrix, &markov::mat_pow(&TRUE_P, 2), 0.025);
}

#[test]
fn markov_without_repair_is_upper_triangular_and_sets_improvements_aside() {
    let pairs = [
        (1, 1, 1),
        (1, 2, 1),
        (2, 1, 1),
        (3, 1, 2),
        (2, 3, 2),
        (3, 3, 1),
        (3, 4, 1),
    ];
    let m = estimate_pairs(&pairs, &MarkovOptions::default()).unwrap();
    assert_eq!(m.skipped_improvements, 2);
    assert_eq!(m.pairs, 5);
    assert_stochastic(&m.matrix);
    for i in 0..4 {
        for j in 0..i {
            assert_eq!(m.matrix[i][j], 0.0, "[{i}][{j}]");
        }
    }
    let with = estimate_pairs(
        &pairs,
        &MarkovOptions {
            allow_repair: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(with.skipped_improvements, 0);
    assert!(with.matrix[1][0] > 0.0);
    assert_stochastic(&with.matrix);
}

#[test]
fn markov_with_repair_recovers_a_repair_rate() {
    let mut p = TRUE_P;
    p[2] = [0.3, 0.0, 0.5, 0.2];
    let h = simulate(&p, 3000, 8, 19, |_| 1, 0.0);
    let opts = MarkovOptions {
        allow_repair: true,
        ..MarkovOptions::default()
    };
    let m = &estimate(&h, &opts).unwrap()[0];
    assert_close(&m.matrix, &p, 0.03);
}

#[test]
fn markov_rows_without_data_stay() {
    let m = estimate_pairs(
        &[(1, 1, 1), (1, 1, 1), (1, 2, 1)],
        &MarkovOptions::default(),
    )
    .unwrap();
    assert!((m.matrix[0][0] - 2.0 / 3.0).abs() < 1e-9);
    assert_eq!(m.defaulted, [false, true, true, true]);
    for i in 1..4 {
        assert_eq!(m.matrix[i][i], 1.0);
    }
    assert!(
        estimate_pairs(&[], &MarkovOptions::default())
            .unwrap()
            .defaulted
            .iter()
            .all(|&d| d)
    );
}

#[test]
fn markov_prediction_follows_matrix_powers() {
    let from = [0.5, 0.3, 0.2, 0.0];
    assert_eq!(markov::predict(&TRUE_P, &from, 0), from);
    let mut d = from;
    for n in 1..=20 {
        d = markov::predict(&TRUE_P, &d, 1);
        let direct = markov::predict(&TRUE_P, &from, n);
        for k in 0..4 {
            assert!((d[k] - direct[k]).abs() < 1e-12);
        }
        assert!((direct.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // CS1 can only be left: its share is 0.5 · 0.85ⁿ.
        assert!((direct[0] - 0.5 * 0.85_f64.powi(n as i32)).abs() < 1e-12);
    }
    assert!(d[3] > 0.5, "absorbing CS4 fills up: {d:?}");
}

#[test]
fn markov_rejects_bad_input() {
    let o = MarkovOptions::default();
    assert!(estimate_pairs(&[(0, 1, 1)], &o).is_err());
    assert!(estimate_pairs(&[(1, 5, 1)], &o).is_err());
    assert!(estimate_pairs(&[(1, 2, 0)], &o).is_err());
    let bad = MarkovOptions {
        period_years: 0.0,
        ..o
    };
    assert!(estimate(&[], &bad).is_err());
}

fn measurement(date: &str, cs: u32, width: f64) -> Measurement {
    Measurement {
        epoch_date: date.into(),
        condition_state: cs,
        max_width_mm: width,
        ..Default::default()
    }
}

#[test]
fn stored_tracks_become_histories_and_series() {
    let track = DefectTrack {
        id: 4,
        component_id: "deck-1".into(),
        measurements: vec![
            measurement("2024-01-01", 1, 0.2),
            measurement("2025-01-01", 0, 0.3),
            measurement("2026-01-01", 2, 0.4),
        ],
        ..Default::default()
    };
    let other = DefectTrack {
        id: 5,
        component_id: "unknown".into(),
        ..track.clone()
    };
    let of = |c: &str| (c == "deck-1").then(|| "12".to_string());
    let h = markov::histories_from_tracks(&[track.clone(), other], of).unwrap();
    assert_eq!(h.len(), 1);
    assert_eq!(h[0].element, "12");
    let states: Vec<u8> = h[0].inspections.iter().map(|i| i.state).collect();
    assert_eq!(states, [1, 2], "the unrated measurement is left out");
    let span = h[0].inspections[1].years - h[0].inspections[0].years;
    assert!((span - 731.0 / 365.2425).abs() < 1e-9);
    let s = growth::series(&track, growth::Quantity::MaxWidthMm).unwrap();
    assert_eq!(s.len(), 3);
    assert_eq!(s[2], (years("2026-01-01").unwrap(), 0.4));
    let mut bad = track;
    bad.measurements[0].condition_state = 7;
    assert!(markov::histories_from_tracks(&[bad], of).is_err());
}
