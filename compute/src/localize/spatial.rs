//! The spatial branch: a factor-2 pyramid of grey planes and the local contrast
//! normalisation that turns each level into a feature map both branches share.

use rayon::prelude::*;

/// One grey plane, row-major, any value range.
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Plane {
    /// A plane from row-major values; `None` when the length is not `width * height`.
    pub fn new(width: usize, height: usize, data: Vec<f32>) -> Option<Self> {
        (data.len() == width * height).then_some(Self {
            width,
            height,
            data,
        })
    }

    /// The value at `(x, y)`, coordinates outside the plane clamped to its border.
    pub fn at(&self, x: isize, y: isize) -> f32 {
        let xc = x.clamp(0, self.width as isize - 1) as usize;
        let yc = y.clamp(0, self.height as isize - 1) as usize;
        self.data[yc * self.width + xc]
    }

    /// The 2×2 box average at half size (odd last rows and columns dropped).
    pub fn downsample(&self) -> Plane {
        let (w, h) = ((self.width / 2).max(1), (self.height / 2).max(1));
        let data = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| {
                let (sx, sy) = (2 * x as isize, 2 * y as isize);
                0.25 * (self.at(sx, sy)
                    + self.at(sx + 1, sy)
                    + self.at(sx, sy + 1)
                    + self.at(sx + 1, sy + 1))
            })
            .collect();
        Plane {
            width: w,
            height: h,
            data,
        }
    }

    /// Mean of all values (the global average pooling of one channel).
    pub fn mean(&self) -> f64 {
        self.data.iter().map(|&v| f64::from(v)).sum::<f64>() / self.data.len().max(1) as f64
    }
}

/// The plane under the separable binomial kernel `[1, 2, 1] / 4`: sensor noise
/// is white, the structure matched is not, so this gains signal-to-noise ratio at
/// full resolution for a quarter-pixel of blur.
pub fn smooth(plane: &Plane) -> Plane {
    let (w, h) = (plane.width as isize, plane.height as isize);
    let pass = |src: &Plane, dx: isize, dy: isize| -> Vec<f32> {
        (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| {
                0.25 * src.at(x - dx, y - dy) + 0.5 * src.at(x, y) + 0.25 * src.at(x + dx, y + dy)
            })
            .collect()
    };
    let across = Plane {
        width: plane.width,
        height: plane.height,
        data: pass(plane, 1, 0),
    };
    Plane {
        width: plane.width,
        height: plane.height,
        data: pass(&across, 0, 1),
    }
}

/// `levels` planes, level 0 the input and each next one half the size.
pub fn pyramid(base: Plane, levels: usize) -> Vec<Plane> {
    let mut out = vec![base];
    while out.len() < levels {
        let next = out[out.len() - 1].downsample();
        out.push(next);
    }
    out
}

/// A contrast-normalised level and the plane of local standard deviations the
/// normalisation divided by, whose mean is the level's contrast statistic.
#[derive(Clone, Debug, PartialEq)]
pub struct NormalisedLevel {
    pub feature: Plane,
    pub local_std: Plane,
    /// Mean of the plane before normalisation (its pooled brightness).
    pub mean: f64,
}

/// `(v − local mean) / (local std + ε)` over a `(2r+1)²` window, ε a tenth of the
/// plane's mean local std: flat regions stay near zero instead of amplified noise.
pub fn contrast_normalise(plane: &Plane, radius: usize) -> NormalisedLevel {
    let (w, h) = (plane.width, plane.height);
    let sums = SummedArea::of(plane);
    let r = radius as isize;
    let stats: Vec<(f32, f32)> = (0..h)
        .into_par_iter()
        .flat_map_iter(|y| {
            let sums = &sums;
            (0..w).map(move |x| {
                sums.mean_std(
                    x as isize - r,
                    y as isize - r,
                    x as isize + r,
                    y as isize + r,
                )
            })
        })
        .collect();
    let local_std = Plane {
        width: w,
        height: h,
        data: stats.iter().map(|s| s.1).collect(),
    };
    let eps = (0.1 * local_std.mean()) as f32 + 1e-6;
    let data = plane
        .data
        .iter()
        .zip(&stats)
        .map(|(&v, &(mean, std))| (v - mean) / (std + eps))
        .collect();
    NormalisedLevel {
        feature: Plane {
            width: w,
            height: h,
            data,
        },
        local_std,
        mean: plane.mean(),
    }
}

/// Summed-area tables of values and squares (f64, so long sums keep precision).
struct SummedArea {
    width: usize,
    height: usize,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
}

impl SummedArea {
    fn of(plane: &Plane) -> Self {
        let (w, h) = (plane.width, plane.height);
        let stride = w + 1;
        let mut sum = vec![0.0; stride * (h + 1)];
        let mut sum_sq = vec![0.0; stride * (h + 1)];
        for y in 0..h {
            let (mut row, mut row_sq) = (0.0, 0.0);
            for x in 0..w {
                let v = f64::from(plane.data[y * w + x]);
                row += v;
                row_sq += v * v;
                sum[(y + 1) * stride + x + 1] = sum[y * stride + x + 1] + row;
                sum_sq[(y + 1) * stride + x + 1] = sum_sq[y * stride + x + 1] + row_sq;
            }
        }
        Self {
            width: w,
            height: h,
            sum,
            sum_sq,
        }
    }

    /// Mean and standard deviation over the inclusive window, clipped to the plane.
    fn mean_std(&self, x0: isize, y0: isize, x1: isize, y1: isize) -> (f32, f32) {
        let x0 = x0.max(0) as usize;
        let y0 = y0.max(0) as usize;
        let x1 = (x1.max(0) as usize).min(self.width - 1) + 1;
        let y1 = (y1.max(0) as usize).min(self.height - 1) + 1;
        let s = self.width + 1;
        let area = |t: &[f64]| t[y1 * s + x1] - t[y0 * s + x1] - t[y1 * s + x0] + t[y0 * s + x0];
        let n = ((x1 - x0) * (y1 - y0)) as f64;
        let mean = area(&self.sum) / n;
        let var = (area(&self.sum_sq) / n - mean * mean).max(0.0);
        (mean as f32, var.sqrt() as f32)
    }
}
