//! Condition-state deterioration per element as a discrete-time Markov chain
//! over CS1–CS4, estimated by maximum likelihood from pairs of successive
//! inspections whose intervals may span several periods.
//!
//! Method: each interval is rounded to a whole number k ≥ 1 of periods (one
//! year by default), so a pair (i → j over k) has likelihood (P^k)_ij. The
//! unseen intermediate states are filled in by expectation–maximisation: the
//! E step takes the expected one-period transition counts given both ends,
//! Σ_s (P^s)_ia P_ab (P^(k−1−s))_bj / (P^k)_ij, the M step normalises them per
//! row. With one-period intervals this is the plain count estimator. Without
//! repair (as BrM deterioration matrices) improvements are set aside and P is
//! kept upper-triangular — EM never makes a zero entry positive. A row no
//! expected transition starts from defaults to "stay" (1 on the diagonal).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

pub use super::records::histories_from_tracks;
use crate::{Error, Result};

/// Condition states CS1 … CS4.
pub const STATES: usize = 4;

/// Row-stochastic transition matrix: `m[i][j]` = P(CS j+1 next period | CS i+1 now).
pub type Matrix = [[f64; STATES]; STATES];

/// Shares (or quantities) of CS1 … CS4.
pub type Distribution = [f64; STATES];

/// One inspection's condition state (1–4) at `years`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Inspection {
    pub years: f64,
    pub state: u8,
}

/// The inspections of one unit (a defect track or an element instance).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateHistory {
    /// AASHTO element number the unit belongs to (e.g. "12").
    pub element: String,
    pub unit: String,
    pub inspections: Vec<Inspection>,
}

/// How to estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkovOptions {
    /// Length of one step of the matrix, in years.
    pub period_years: f64,
    /// Whether improvements (repairs) are part of the chain.
    pub allow_repair: bool,
    pub max_iterations: usize,
    /// Stop when no entry moves by more than this between iterations.
    pub tolerance: f64,
}

impl Default for MarkovOptions {
    fn default() -> Self {
        MarkovOptions {
            period_years: 1.0,
            allow_repair: false,
            max_iterations: 2000,
            tolerance: 1e-10,
        }
    }
}

/// An estimated chain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TransitionModel {
    /// The element, empty from [`estimate_pairs`].
    pub element: String,
    pub period_years: f64,
    pub matrix: Matrix,
    /// Inspection pairs used, and improvements set aside (no-repair mode).
    pub pairs: usize,
    pub skipped_improvements: usize,
    /// Expected one-period steps starting in each state: the rows' evidence.
    pub exposure: [f64; STATES],
    /// Rows set to "stay" for want of data.
    pub defaulted: [bool; STATES],
    pub iterations: usize,
    pub log_likelihood: f64,
}

impl TransitionModel {
    /// The distribution `periods` periods after `from`.
    pub fn predict(&self, from: &Distribution, periods: u32) -> Distribution {
        predict(&self.matrix, from, periods)
    }
}

/// `a · b`.
pub fn mat_mul(a: &Matrix, b: &Matrix) -> Matrix {
    let mut m = [[0.0; STATES]; STATES];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..STATES).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// `m^k`, by squaring.
pub fn mat_pow(m: &Matrix, mut k: u32) -> Matrix {
    let mut out = identity();
    let mut base = *m;
    while k > 0 {
        if k & 1 == 1 {
            out = mat_mul(&out, &base);
        }
        base = mat_mul(&base, &base);
        k >>= 1;
    }
    out
}

fn identity() -> Matrix {
    let mut m = [[0.0; STATES]; STATES];
    (0..STATES).for_each(|i| m[i][i] = 1.0);
    m
}

/// The distribution `periods` steps after `from` (a row vector times `m^periods`).
pub fn predict(m: &Matrix, from: &Distribution, periods: u32) -> Distribution {
    let p = mat_pow(m, periods);
    let mut out = [0.0; STATES];
    for (j, v) in out.iter_mut().enumerate() {
        *v = (0..STATES).map(|i| from[i] * p[i][j]).sum();
    }
    out
}

/// Estimates from `(from, to, periods)` triples, states 1–4, periods ≥ 1.
pub fn estimate_pairs(pairs: &[(u8, u8, u32)], opts: &MarkovOptions) -> Result<TransitionModel> {
    let mut groups: BTreeMap<(usize, usize, u32), f64> = BTreeMap::new();
    let mut skipped = 0;
    for &(i, j, k) in pairs {
        for s in [i, j] {
            if !(1..=STATES as u8).contains(&s) {
                return Err(Error::invalid(
                    "pairs",
                    "state",
                    format!("CS{s} is not 1–4"),
                ));
            }
        }
        if k == 0 {
            return Err(Error::invalid(
                "pairs",
                "periods",
                "an interval of 0 periods",
            ));
        }
        if j < i && !opts.allow_repair {
            skipped += 1;
            continue;
        }
        *groups
            .entry((i as usize - 1, j as usize - 1, k))
            .or_default() += 1.0;
    }
    let max_k = groups.keys().map(|g| g.2).max().unwrap_or(1) as usize;
    let allowed = |a: usize, b: usize| opts.allow_repair || b >= a;
    // Start sticky with the rest spread evenly over the allowed moves.
    let mut p = [[0.0; STATES]; STATES];
    for (a, row) in p.iter_mut().enumerate() {
        let moves = (0..STATES).filter(|&b| b != a && allowed(a, b)).count();
        for (b, v) in row.iter_mut().enumerate() {
            *v = match (a == b, moves) {
                (true, 0) => 1.0,
                (true, _) => 0.7,
                (false, _) if allowed(a, b) => 0.3 / moves as f64,
                _ => 0.0,
            };
        }
    }
    let (mut iterations, mut log_likelihood, mut exposure) = (0, 0.0, [0.0; STATES]);
    while iterations < opts.max_iterations {
        iterations += 1;
        let mut powers = vec![identity()];
        for s in 1..=max_k {
            powers.push(mat_mul(&powers[s - 1], &p));
        }
        let mut counts = [[0.0; STATES]; STATES];
        log_likelihood = 0.0;
        for (&(i, j, k), &w) in &groups {
            let k = k as usize;
            let denom = powers[k][i][j];
            // Impossible under the current matrix; EM keeps it so, skip it.
            if denom <= 0.0 {
                continue;
            }
            log_likelihood += w * denom.ln();
            for (a, row) in counts.iter_mut().enumerate() {
                for (b, c) in row.iter_mut().enumerate() {
                    if p[a][b] == 0.0 {
                        continue;
                    }
                    let through: f64 = (0..k)
                        .map(|s| powers[s][i][a] * powers[k - 1 - s][b][j])
                        .sum();
                    *c += w * through * p[a][b] / denom;
                }
            }
        }
        let mut next = [[0.0; STATES]; STATES];
        for a in 0..STATES {
            exposure[a] = counts[a].iter().sum();
            for b in 0..STATES {
                next[a][b] = if exposure[a] > 1e-12 {
                    counts[a][b] / exposure[a]
                } else {
                    f64::from(u8::from(a == b))
                };
            }
        }
        let moved = (0..STATES * STATES)
            .map(|n| (next[n / STATES][n % STATES] - p[n / STATES][n % STATES]).abs())
            .fold(0.0, f64::max);
        p = next;
        if moved < opts.tolerance {
            break;
        }
    }
    Ok(TransitionModel {
        element: String::new(),
        period_years: opts.period_years,
        matrix: p,
        pairs: pairs.len() - skipped,
        skipped_improvements: skipped,
        exposure,
        defaulted: exposure.map(|e| e <= 1e-12),
        iterations,
        log_likelihood,
    })
}

/// One model per element (sorted by element) from the units' histories.
/// Inspections are taken in time order; two on one date count once (the later).
pub fn estimate(histories: &[StateHistory], opts: &MarkovOptions) -> Result<Vec<TransitionModel>> {
    if !(opts.period_years.is_finite() && opts.period_years > 0.0) {
        return Err(Error::invalid("options", "period_years", "must be > 0"));
    }
    let mut by_element: BTreeMap<&str, Vec<(u8, u8, u32)>> = BTreeMap::new();
    for h in histories {
        let mut ins = h.inspections.clone();
        if ins.iter().any(|i| !i.years.is_finite()) {
            return Err(Error::invalid(&h.unit, "years", "not finite"));
        }
        ins.sort_by(|a, b| a.years.total_cmp(&b.years));
        ins.dedup_by(|later, earlier| {
            let same = later.years == earlier.years;
            if same {
                *earlier = *later;
            }
            same
        });
        let pairs = by_element.entry(&h.element).or_default();
        for w in ins.windows(2) {
            let steps = ((w[1].years - w[0].years) / opts.period_years)
                .round()
                .max(1.0);
            pairs.push((w[0].state, w[1].state, steps as u32));
        }
    }
    by_element
        .into_iter()
        .map(|(element, pairs)| {
            let mut m = estimate_pairs(&pairs, opts)?;
            m.element = element.to_string();
            Ok(m)
        })
        .collect()
}
