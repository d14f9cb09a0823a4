//! Equations 15–17: the deviation map, its local adaptive threshold from
//! summed-area tables, and the change probability.

/// Equation 15: ‖X̂ − X_ref‖ per pixel; `None` where either map has no point
/// (sky, holes, a pixel the new epoch could not match).
pub fn deviation_map(x_hat: &[Option<[f32; 3]>], x_ref: &[Option<[f32; 3]>]) -> Vec<Option<f32>> {
    x_hat
        .iter()
        .zip(x_ref)
        .map(|(a, b)| {
            let (a, b) = ((*a)?, (*b)?);
            let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
            Some((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt())
        })
        .collect()
}

/// Summed-area tables of count, Σx and Σx² over the valid pixels, with a zero
/// row and column in front so a window sum is four lookups.
struct Integrals {
    width: usize,
    count: Vec<u32>,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
}

impl Integrals {
    fn new(values: &[Option<f32>], width: usize, height: usize) -> Self {
        let stride = width + 1;
        let mut it = Integrals {
            width,
            count: vec![0; stride * (height + 1)],
            sum: vec![0.0; stride * (height + 1)],
            sum_sq: vec![0.0; stride * (height + 1)],
        };
        for y in 0..height {
            let (mut c, mut s, mut q) = (0u32, 0.0f64, 0.0f64);
            for x in 0..width {
                if let Some(v) = values[y * width + x] {
                    c += 1;
                    s += f64::from(v);
                    q += f64::from(v) * f64::from(v);
                }
                let (above, here) = (y * stride + x + 1, (y + 1) * stride + x + 1);
                it.count[here] = it.count[above] + c;
                it.sum[here] = it.sum[above] + s;
                it.sum_sq[here] = it.sum_sq[above] + q;
            }
        }
        it
    }

    /// (count, Σx, Σx²) over columns `x0..x1` and rows `y0..y1`.
    fn window(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> (u32, f64, f64) {
        let s = self.width + 1;
        let at = |x: usize, y: usize| y * s + x;
        let (a, b, c, d) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
        (
            self.count[d] + self.count[a] - self.count[b] - self.count[c],
            self.sum[d] + self.sum[a] - self.sum[b] - self.sum[c],
            self.sum_sq[d] + self.sum_sq[a] - self.sum_sq[b] - self.sum_sq[c],
        )
    }
}

/// Equation 16: δ = μ + κσ of the valid deviations in the (2·radius+1)² window
/// around each pixel (clipped at the borders), in O(1) per pixel. `None` where
/// the pixel has no deviation or its window holds fewer than two.
pub fn adaptive_threshold(
    delta: &[Option<f32>],
    width: usize,
    height: usize,
    radius: usize,
    kappa: f32,
) -> Vec<Option<f32>> {
    assert_eq!(delta.len(), width * height, "deviation map size");
    let it = Integrals::new(delta, width, height);
    let mut out = vec![None; delta.len()];
    for y in 0..height {
        let (y0, y1) = (y.saturating_sub(radius), (y + radius + 1).min(height));
        for x in 0..width {
            if delta[y * width + x].is_none() {
                continue;
            }
            let (x0, x1) = (x.saturating_sub(radius), (x + radius + 1).min(width));
            let (n, s, q) = it.window(x0, y0, x1, y1);
            if n < 2 {
                continue;
            }
            let mean = s / f64::from(n);
            // Population variance; rounding can leave a tiny negative.
            let var = (q / f64::from(n) - mean * mean).max(0.0);
            out[y * width + x] = Some((mean + f64::from(kappa) * var.sqrt()) as f32);
        }
    }
    out
}

/// Equation 17: sigmoid((Δ − δ)/τ); pixels without either get 0 (no evidence of change).
pub fn change_probability(delta: &[Option<f32>], threshold: &[Option<f32>], tau: f32) -> Vec<f32> {
    delta
        .iter()
        .zip(threshold)
        .map(|(d, t)| match (d, t) {
            (Some(d), Some(t)) => 1.0 / (1.0 + (-(d - t) / tau).exp()),
            _ => 0.0,
        })
        .collect()
}
