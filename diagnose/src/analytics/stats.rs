//! Small statistics the fits need: the Student t quantile for 95 % intervals and
//! ordinary least squares of a line with its slope's standard error.

use serde::{Deserialize, Serialize};

/// Two-sided 95 % points t(0.975, df) for df = 1 … 30, to six decimals
/// (standard tables, e.g. NIST/SEMATECH e-Handbook 1.3.6.7.2).
const T975: [f64; 30] = [
    12.706205, 4.302653, 3.182446, 2.776445, 2.570582, 2.446912, 2.364624, 2.306004, 2.262157,
    2.228139, 2.200985, 2.178813, 2.160369, 2.144787, 2.131450, 2.119905, 2.109816, 2.100922,
    2.093024, 2.085963, 2.079614, 2.073873, 2.068658, 2.063899, 2.059539, 2.055529, 2.051831,
    2.048407, 2.045230, 2.042272,
];

/// The standard normal's 0.975 quantile.
const Z975: f64 = 1.959_963_984_540_054;

/// The 0.975 quantile of Student's t with `df` degrees of freedom: the table up
/// to 30, beyond it the Cornish–Fisher expansion in 1/df (error < 1e-6 there);
/// `None` for df = 0, where no interval exists.
pub fn t_quantile_975(df: usize) -> Option<f64> {
    match df {
        0 => None,
        1..=30 => Some(T975[df - 1]),
        _ => Some(cornish_fisher(Z975, df as f64)),
    }
}

/// Student t quantile from the normal quantile `z` (Abramowitz & Stegun 26.7.5).
fn cornish_fisher(z: f64, v: f64) -> f64 {
    let (z3, z5, z7) = (z.powi(3), z.powi(5), z.powi(7));
    let g1 = (z3 + z) / 4.0;
    let g2 = (5.0 * z5 + 16.0 * z3 + 3.0 * z) / 96.0;
    let g3 = (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / 384.0;
    let g4 = (79.0 * z.powi(9) + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z) / 92160.0;
    z + g1 / v + g2 / v.powi(2) + g3 / v.powi(3) + g4 / v.powi(4)
}

/// A least-squares line `y = intercept + slope·x` and how well it is known.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    pub intercept: f64,
    pub slope: f64,
    /// Standard error of the slope; `None` with two points (no residual freedom).
    pub slope_se: Option<f64>,
    /// 95 % interval of the slope from t(0.975, n − 2).
    pub slope_interval: Option<(f64, f64)>,
    /// Sum of squared residuals, in the fitted scale.
    pub residual_ss: f64,
    /// The x and y means: the pivot where intercept and slope are uncorrelated.
    pub x_mean: f64,
    pub y_mean: f64,
    pub points: usize,
}

impl LineFit {
    /// The fitted value at `x`.
    pub fn at(&self, x: f64) -> f64 {
        self.intercept + self.slope * x
    }
}

/// Ordinary least squares of `y` over `x`; `None` when the x do not vary.
pub(crate) fn ols(x: &[f64], y: &[f64]) -> Option<LineFit> {
    let n = x.len();
    let nf = n as f64;
    let (mx, my) = (x.iter().sum::<f64>() / nf, y.iter().sum::<f64>() / nf);
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    // Relative test: times in years since 1970 are large, their spread small.
    if n < 2 || sxx <= 1e-18 * (mx * mx + 1.0) * nf {
        return None;
    }
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let residual_ss: f64 = x
        .iter()
        .zip(y)
        .map(|(a, b)| (b - intercept - slope * a).powi(2))
        .sum();
    let df = n - 2;
    let slope_se = (df > 0).then(|| (residual_ss / df as f64 / sxx).sqrt());
    let slope_interval = slope_se
        .zip(t_quantile_975(df))
        .map(|(se, t)| (slope - t * se, slope + t * se));
    Some(LineFit {
        intercept,
        slope,
        slope_se,
        slope_interval,
        residual_ss,
        x_mean: mx,
        y_mean: my,
        points: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_join_the_expansion_and_tend_to_normal() {
        // The expansion at df = 30 must agree with the table it continues.
        assert!((cornish_fisher(Z975, 30.0) - T975[29]).abs() < 1e-5);
        assert!((cornish_fisher(Z975, 10.0) - T975[9]).abs() < 1e-3);
        let q: Vec<f64> = (1..200).map(|d| t_quantile_975(d).unwrap()).collect();
        assert!(q.windows(2).all(|w| w[1] < w[0]), "decreasing in df");
        assert!((t_quantile_975(100_000).unwrap() - Z975).abs() < 1e-4);
        assert_eq!(t_quantile_975(0), None);
    }

    #[test]
    fn ols_of_a_hand_worked_example() {
        // x̄ = 2, ȳ = 3, Sxy = 8, Sxx = 10: slope 0.8, intercept 1.4, SSR 3.6.
        let fit = ols(&[0.0, 1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 5.0, 4.0]).unwrap();
        assert!((fit.slope - 0.8).abs() < 1e-12 && (fit.intercept - 1.4).abs() < 1e-12);
        assert!((fit.residual_ss - 3.6).abs() < 1e-12);
        let se = (3.6 / 3.0 / 10.0_f64).sqrt();
        assert!((fit.slope_se.unwrap() - se).abs() < 1e-12);
        let (lo, hi) = fit.slope_interval.unwrap();
        assert!(
            (lo - (0.8 - 3.182446 * se)).abs() < 1e-9 && (hi - (0.8 + 3.182446 * se)).abs() < 1e-9
        );
        assert!(ols(&[1.0, 1.0], &[1.0, 2.0]).is_none());
    }
}
