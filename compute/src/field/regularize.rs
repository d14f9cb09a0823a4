//! Smoothness where a batch looked: total variation over the touched voxels
//! and their axis neighbours (dense TV would cost the whole grid), of the
//! activated density, so empty space (raw values far below zero) is free, and
//! of the raw colours (Plenoxels smooths its colour coefficients too), so that
//! sparse views do not give each ray its own speckle of colour.

use rayon::prelude::*;

use super::grad::GradBuf;
use super::grid::{AUX, CHANNELS, DENSITY, VoxelField};

/// The colour channels colour TV smooths: RGB and the auxiliary luminance.
const COLOUR: std::ops::RangeInclusive<usize> = 1..=AUX;

/// Softplus density and its slope at every voxel, kept in step with the grid
/// by [`ActivatedDensity::refresh`] after each step (only the stepped voxels
/// change): density TV reads them rather than taking a logarithm and two
/// exponentials for each voxel of each pair, every batch.
#[derive(Clone, Debug, PartialEq)]
pub struct ActivatedDensity {
    sigma: Vec<f32>,
    slope: Vec<f32>,
}

impl ActivatedDensity {
    pub fn new(field: &VoxelField) -> Self {
        let (sigma, slope) = (0..field.grid.voxel_count())
            .into_par_iter()
            .map(|v| activate(field, v))
            .unzip();
        Self { sigma, slope }
    }

    /// Brings `voxels` up to date with `field`.
    pub fn refresh(&mut self, field: &VoxelField, voxels: &[u32]) {
        let values: Vec<(f32, f32)> = voxels
            .par_iter()
            .map(|&v| activate(field, v as usize))
            .collect();
        for (&v, (sigma, slope)) in voxels.iter().zip(values) {
            self.sigma[v as usize] = sigma;
            self.slope[v as usize] = slope;
        }
    }
}

/// σ of voxel `v` and dσ/draw (softplus(raw + shift) and its sigmoid).
fn activate(field: &VoxelField, v: usize) -> (f32, f32) {
    let raw = field.grid.data[v * CHANNELS + DENSITY];
    (
        field.sigma(raw),
        super::grid::sigmoid(raw + field.density_shift),
    )
}

/// A chunk of touched voxels' own TV sums, in order, and the terms of their
/// untouched +axis neighbours.
type ChunkTerms = (Vec<f32>, Vec<(u32, f32)>);

/// Adds ∂/∂raw of `weight · Σ (σ_v − σ_n)²` over each touched voxel `v` and
/// its +x, +y, +z neighbours `n`, divided by the touched count; `density` is
/// `field`'s. Each touched voxel gathers its own sum on every thread (from its
/// pairs and from those of its touched −axis neighbours); the untouched
/// neighbours' terms are added after, in the touched order.
pub fn add_total_variation(
    field: &VoxelField,
    density: &ActivatedDensity,
    grads: &mut GradBuf,
    weight: f32,
) {
    if weight <= 0.0 {
        return;
    }
    let d = field.dims();
    let strides = [1usize, d[0], d[0] * d[1]];
    let w2 = 2.0 * weight / grads.touched().len().max(1) as f32;
    let (sigma, slope) = (&density.sigma, &density.slope);
    let buf = &*grads;
    let chunk = buf
        .touched()
        .len()
        .div_ceil(4 * rayon::current_num_threads())
        .max(1);
    let parts: Vec<ChunkTerms> = buf
        .touched()
        .par_chunks(chunk)
        .map(|vs| {
            let mut own = Vec::with_capacity(vs.len());
            let mut beyond = Vec::new();
            for &v in vs {
                let i = v as usize;
                let xyz = [i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])];
                let mut g = 0.0;
                for k in 0..3 {
                    if xyz[k] + 1 < d[k] {
                        let n = i + strides[k];
                        let diff = sigma[i] - sigma[n];
                        g += w2 * diff * slope[i];
                        if !buf.is_touched(n as u32) {
                            beyond.push((n as u32, -w2 * diff * slope[n]));
                        }
                    }
                    if xyz[k] > 0 && buf.is_touched((i - strides[k]) as u32) {
                        g += w2 * (sigma[i] - sigma[i - strides[k]]) * slope[i];
                    }
                }
                own.push(g);
            }
            (own, beyond)
        })
        .collect();
    let mut next = 0;
    for (own, beyond) in parts {
        for g in own {
            let v = grads.touched()[next];
            grads.add_density(v, g);
            next += 1;
        }
        for (n, g) in beyond {
            grads.add_density(n, g);
        }
    }
}

/// Adds ∂/∂raw of `weight · Σ_c (c_v − c_n)²` over the raw colour channels
/// of each touched voxel `v` and its +x, +y, +z neighbours `n`, divided by
/// the touched count, to the touched voxels only: an untouched neighbour's
/// colour is left as it is (Adam steps only touched voxels), and each
/// voxel's sum is gathered on its own, so the result is the same on any
/// number of threads without a second pass.
pub fn add_colour_total_variation(field: &VoxelField, grads: &mut GradBuf, weight: f32) {
    if weight <= 0.0 {
        return;
    }
    let d = field.dims();
    let strides = [1usize, d[0], d[0] * d[1]];
    let w = weight / grads.touched().len().max(1) as f32;
    let data = &field.grid.data;
    let colour = |i: usize, c: usize| data[i * CHANNELS + c];
    let buf = &*grads;
    let sums: Vec<[f32; CHANNELS]> = buf
        .touched()
        .par_iter()
        .map(|&v| {
            let i = v as usize;
            let xyz = [i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])];
            let mut g = [0f32; CHANNELS];
            for k in 0..3 {
                // Pairs (i, i + e_k), with i touched, and (i − e_k, i), with i − e_k touched.
                let up = (xyz[k] + 1 < d[k]).then(|| i + strides[k]);
                let down =
                    (xyz[k] > 0 && buf.is_touched((i - strides[k]) as u32)).then(|| i - strides[k]);
                for n in up.into_iter().chain(down) {
                    for c in COLOUR {
                        g[c] += 2.0 * w * (colour(i, c) - colour(n, c));
                    }
                }
            }
            g
        })
        .collect();
    for (n, g) in sums.into_iter().enumerate() {
        let v = grads.touched()[n];
        for c in COLOUR {
            grads.add_channel(v, c, g[c]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small field with varied raw values and a gradient buffer that has
    /// touched some of its voxels.
    fn touched_field() -> (VoxelField, GradBuf) {
        let mut field = VoxelField::empty([5, 4, 3], [0.0; 3], 0.2, 0.05);
        for (i, v) in field.grid.data.iter_mut().enumerate() {
            *v = ((i * 7919 % 101) as f32 / 101.0 - 0.5) * 3.0;
        }
        let mut grads = GradBuf::new(field.grid.voxel_count(), 0);
        // About two in five, scattered, so some touched voxels have touched
        // neighbours on every axis.
        for v in (0..field.grid.voxel_count() as u32).filter(|v| v * 7919 % 5 < 2) {
            grads.add_density(v, 0.0);
        }
        (field, grads)
    }

    /// The energy `add_*` differentiates: `value(field, voxel, channel)`
    /// squared-differenced over the touched voxels' +axis neighbours.
    fn energy(
        field: &VoxelField,
        touched: &[u32],
        channels: &[usize],
        value: impl Fn(&VoxelField, usize, usize) -> f32,
    ) -> f32 {
        let d = field.dims();
        let mut sum = 0.0;
        for &v in touched {
            let i = v as usize;
            let xyz = [i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])];
            for (k, stride) in [1, d[0], d[0] * d[1]].into_iter().enumerate() {
                if xyz[k] + 1 < d[k] {
                    for &c in channels {
                        sum += (value(field, i, c) - value(field, i + stride, c)).powi(2);
                    }
                }
            }
        }
        sum / touched.len() as f32
    }

    /// `add`'s gradients against finite differences of `energy`, at every
    /// voxel or (`touched_only`) at the touched ones, the others left at 0.
    fn check_against_finite_differences(
        add: fn(&VoxelField, &mut GradBuf, f32),
        channels: &[usize],
        touched_only: bool,
        value: impl Fn(&VoxelField, usize, usize) -> f32 + Copy,
    ) {
        let (field, mut grads) = touched_field();
        let touched = grads.touched().to_vec();
        add(&field, &mut grads, 1.0);
        let mut checked = 0;
        for v in 0..field.grid.voxel_count() {
            if touched_only && !touched.contains(&(v as u32)) {
                for &c in channels {
                    assert_eq!(grads.grid[v * CHANNELS + c], 0.0, "untouched voxel {v}");
                }
                continue;
            }
            for &c in channels {
                let i = v * CHANNELS + c;
                let h = 1e-2;
                let (mut a, mut b) = (field.clone(), field.clone());
                a.grid.data[i] += h;
                b.grid.data[i] -= h;
                let fd = (energy(&a, &touched, channels, value)
                    - energy(&b, &touched, channels, value))
                    / (2.0 * h);
                let an = grads.grid[i];
                assert!(
                    (fd - an).abs() <= 1e-4 + 0.02 * fd.abs(),
                    "voxel {v} channel {c}: fd {fd} analytic {an}"
                );
                checked += usize::from(an.abs() > 1e-3);
            }
        }
        assert!(checked > 20, "{checked} gradients checked");
    }

    #[test]
    fn density_total_variation_matches_finite_differences() {
        check_against_finite_differences(
            |f, g, w| add_total_variation(f, &ActivatedDensity::new(f), g, w),
            &[DENSITY],
            false,
            |f, i, c| f.sigma(f.grid.data[i * CHANNELS + c]),
        );
    }

    #[test]
    fn refreshing_the_stepped_voxels_matches_activating_the_whole_grid() {
        let (mut field, grads) = touched_field();
        let mut density = ActivatedDensity::new(&field);
        for &v in grads.touched() {
            field.grid.data[v as usize * CHANNELS + DENSITY] += 1.5;
        }
        assert_ne!(density, ActivatedDensity::new(&field));
        density.refresh(&field, grads.touched());
        assert_eq!(density, ActivatedDensity::new(&field));
    }

    #[test]
    fn colour_total_variation_matches_finite_differences_at_touched_voxels_and_leaves_density_alone()
     {
        let colours: Vec<usize> = COLOUR.collect();
        check_against_finite_differences(add_colour_total_variation, &colours, true, |f, i, c| {
            f.grid.data[i * CHANNELS + c]
        });
        let (field, mut grads) = touched_field();
        add_colour_total_variation(&field, &mut grads, 1.0);
        assert!(
            grads.grid.iter().step_by(CHANNELS).all(|&g| g == 0.0),
            "no density gradient"
        );
    }
}
