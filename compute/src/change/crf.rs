//! A fully connected two-label CRF (change / no change) over the pixels,
//! solved by mean-field iterations whose message passing is Gaussian filtering
//! on the permutohedral lattice (Krähenbühl and Koltun, 2011): an appearance
//! (bilateral: position and colour) kernel and a smoothness (position) kernel,
//! Potts compatibility.

use super::lattice::Lattice;

/// Kernel widths and weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrfConfig {
    /// Appearance kernel: position σ (pixels), colour σ (0–1 units), weight.
    pub bilateral_xy: f32,
    pub bilateral_rgb: f32,
    pub bilateral_weight: f32,
    /// Smoothness kernel: position σ (pixels), weight.
    pub gaussian_xy: f32,
    pub gaussian_weight: f32,
    pub iterations: usize,
}

impl Default for CrfConfig {
    fn default() -> Self {
        Self {
            bilateral_xy: 6.0,
            bilateral_rgb: 0.1,
            bilateral_weight: 3.0,
            gaussian_xy: 2.0,
            gaussian_weight: 3.0,
            iterations: 5,
        }
    }
}

/// Per-pixel features of a kernel: position (and colour), divided by their σ.
fn features(width: usize, height: usize, xy: f32, rgb: Option<(&[[f32; 3]], f32)>) -> Vec<f32> {
    let d = if rgb.is_some() { 5 } else { 2 };
    let mut f = Vec::with_capacity(width * height * d);
    for y in 0..height {
        for x in 0..width {
            f.push(x as f32 / xy);
            f.push(y as f32 / xy);
            if let Some((colours, s)) = rgb {
                f.extend(colours[y * width + x].map(|c| c / s));
            }
        }
    }
    f
}

/// The marginal probability of change per pixel after mean-field inference,
/// starting from `probability` (equation 17's map) as the unary, with `colour`
/// (the new epoch's image, 0–1) guiding the appearance kernel.
pub fn dense_crf(
    probability: &[f32],
    colour: &[[f32; 3]],
    width: usize,
    height: usize,
    cfg: &CrfConfig,
) -> Vec<f32> {
    let n = width * height;
    assert_eq!(probability.len(), n, "probability map size");
    assert_eq!(colour.len(), n, "guide image size");
    let bilateral = Lattice::new(
        &features(
            width,
            height,
            cfg.bilateral_xy,
            Some((colour, cfg.bilateral_rgb)),
        ),
        5,
    );
    let smooth = Lattice::new(&features(width, height, cfg.gaussian_xy, None), 2);
    // Normalisers: each kernel's total weight at each pixel. The lattice's
    // self weight is not exactly 1, so the pixel is kept in its own mean rather
    // than subtracted approximately.
    let ones = vec![1f32; n];
    let norm =
        |l: &Lattice| -> Vec<f32> { l.filter(&ones, 1).iter().map(|s| s.max(1e-6)).collect() };
    let (norm_b, norm_g) = (norm(&bilateral), norm(&smooth));
    let eps = 1e-6f32;
    let unary: Vec<[f32; 2]> = probability
        .iter()
        .map(|&p| {
            let p = p.clamp(eps, 1.0 - eps);
            [-(1.0 - p).ln(), -p.ln()]
        })
        .collect();
    let mut q: Vec<f32> = probability.to_vec();
    for _ in 0..cfg.iterations {
        // Messages: the kernel-weighted mean of the neighbours' label-1 marginals.
        let mb = bilateral.filter(&q, 1);
        let mg = smooth.filter(&q, 1);
        for i in 0..n {
            let mean_b = mb[i] / norm_b[i];
            let mean_g = mg[i] / norm_g[i];
            let pull = cfg.bilateral_weight * mean_b + cfg.gaussian_weight * mean_g;
            let push = cfg.bilateral_weight * (1.0 - mean_b) + cfg.gaussian_weight * (1.0 - mean_g);
            // Potts: label 1 pays for neighbours at 0, label 0 for neighbours at 1.
            let e1 = unary[i][1] + push;
            let e0 = unary[i][0] + pull;
            q[i] = 1.0 / (1.0 + (e1 - e0).exp());
        }
    }
    q
}
