//! Importance sampling of pixels (rays) with probability proportional to a weight
//! map, by Vose's alias method: O(n) to build, O(1) per draw.

use rand::Rng;

/// Draws pixel indices i.i.d. with probability ∝ their weight.
#[derive(Clone, Debug)]
pub struct RaySampler {
    /// Probability of each index (sums to 1).
    probabilities: Vec<f64>,
    /// Chance of keeping column `i` rather than taking its alias.
    keep: Vec<f64>,
    alias: Vec<u32>,
}

impl RaySampler {
    /// A sampler over `weights.len()` pixels. Panics unless the weights are finite,
    /// non-negative and not all zero.
    pub fn new(weights: &[f32]) -> Self {
        assert!(!weights.is_empty(), "no pixels to sample");
        assert!(
            u32::try_from(weights.len()).is_ok(),
            "more pixels than u32 indices"
        );
        assert!(
            weights.iter().all(|w| w.is_finite() && *w >= 0.0),
            "weights must be finite and non-negative"
        );
        let total: f64 = weights.iter().map(|&w| f64::from(w)).sum();
        assert!(total > 0.0, "all weights are zero");
        let n = weights.len();
        let probabilities: Vec<f64> = weights.iter().map(|&w| f64::from(w) / total).collect();
        let mut keep: Vec<f64> = probabilities.iter().map(|p| p * n as f64).collect();
        let mut alias: Vec<u32> = (0..n as u32).collect();
        let (mut small, mut large): (Vec<u32>, Vec<u32>) =
            (0..n as u32).partition(|&i| keep[i as usize] < 1.0);
        while let (Some(s), Some(&l)) = (small.pop(), large.last()) {
            alias[s as usize] = l;
            keep[l as usize] -= 1.0 - keep[s as usize];
            if keep[l as usize] < 1.0 {
                large.pop();
                small.push(l);
            }
        }
        // Whatever is left is 1 up to rounding.
        for i in small.into_iter().chain(large) {
            keep[i as usize] = 1.0;
        }
        Self {
            probabilities,
            keep,
            alias,
        }
    }

    /// A sampler drawing each of `n` pixels with probability `1 / n`.
    pub fn uniform(n: usize) -> Self {
        Self::new(&vec![1.0; n])
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.probabilities.len()
    }

    /// Always false: a sampler has at least one pixel.
    pub fn is_empty(&self) -> bool {
        self.probabilities.is_empty()
    }

    /// Probability of drawing pixel `i`, e.g. for an importance weight `1 / (n · p)`.
    pub fn probability(&self, i: usize) -> f64 {
        self.probabilities[i]
    }

    /// Probability of every pixel.
    pub fn probabilities(&self) -> &[f64] {
        &self.probabilities
    }

    /// One pixel index.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> usize {
        let column = rng.gen_range(0..self.len());
        if rng.r#gen::<f64>() < self.keep[column] {
            column
        } else {
            self.alias[column] as usize
        }
    }

    /// `count` pixel indices.
    pub fn sample_n<R: Rng + ?Sized>(&self, rng: &mut R, count: usize) -> Vec<usize> {
        (0..count).map(|_| self.sample(rng)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Pearson's chi-square statistic of `counts` against `probabilities`.
    fn chi_square(counts: &[usize], probabilities: &[f64]) -> f64 {
        let total: usize = counts.iter().sum();
        counts
            .iter()
            .zip(probabilities)
            .map(|(&c, &p)| (c as f64 - total as f64 * p).powi(2) / (total as f64 * p))
            .sum()
    }

    fn counts(sampler: &RaySampler, draws: usize, seed: u64) -> Vec<usize> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut counts = vec![0; sampler.len()];
        for i in sampler.sample_n(&mut rng, draws) {
            counts[i] += 1;
        }
        counts
    }

    #[test]
    fn empirical_frequencies_match_the_weights() {
        let weights: Vec<f32> = (0..20).map(|i| ((i * 37) % 11) as f32 + 0.5).collect();
        let sampler = RaySampler::new(&weights);
        let c = counts(&sampler, 200_000, 1);
        // 19 degrees of freedom: the 99.9th percentile of chi-square is about 43.8.
        let stat = chi_square(&c, sampler.probabilities());
        assert!(stat < 43.8, "chi-square {stat}");
        let total: f32 = weights.iter().sum();
        assert!((sampler.probability(3) - f64::from(weights[3] / total)).abs() < 1e-9);
    }

    #[test]
    fn equal_weights_sample_uniformly() {
        let sampler = RaySampler::uniform(16);
        assert!(
            sampler
                .probabilities()
                .iter()
                .all(|&p| (p - 1.0 / 16.0).abs() < 1e-12)
        );
        let stat = chi_square(&counts(&sampler, 160_000, 2), sampler.probabilities());
        assert!(stat < 37.7, "chi-square {stat} (15 dof, 99.9%)");
    }

    #[test]
    fn zero_weight_pixels_are_never_drawn() {
        let sampler = RaySampler::new(&[0.0, 3.0, 0.0, 1.0]);
        let c = counts(&sampler, 40_000, 3);
        assert_eq!((c[0], c[2]), (0, 0));
        assert!((c[1] as f64 / 40_000.0 - 0.75).abs() < 0.01);
    }

    #[test]
    fn same_seed_draws_the_same_indices() {
        let sampler = RaySampler::new(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        let draw = |seed| sampler.sample_n(&mut ChaCha8Rng::seed_from_u64(seed), 100);
        assert_eq!(draw(9), draw(9));
        assert_ne!(draw(9), draw(10));
    }

    #[test]
    #[should_panic(expected = "all weights are zero")]
    fn all_zero_weights_are_refused() {
        let _ = RaySampler::new(&[0.0, 0.0]);
    }
}
