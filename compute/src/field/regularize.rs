//! Smoothness of the density where a batch looked: total variation over the
//! touched voxels and their axis neighbours (dense TV would cost the whole grid),
//! on the activated density so empty space (raw values far below zero) is free.

use super::grad::GradBuf;
use super::grid::{CHANNELS, DENSITY, VoxelField};

/// Adds ∂/∂raw of `weight · Σ (σ_v − σ_n)²` over each touched voxel `v` and
/// its +x, +y, +z neighbours `n`, divided by the touched count.
pub fn add_total_variation(field: &VoxelField, grads: &mut GradBuf, weight: f32) {
    if weight <= 0.0 {
        return;
    }
    let d = field.dims();
    let strides = [1usize, d[0], d[0] * d[1]];
    let touched = grads.touched.clone();
    let w = weight / touched.len().max(1) as f32;
    let raw = |i: usize| field.grid.data[i * CHANNELS + DENSITY];
    // dσ/draw of softplus(raw + shift).
    let slope = |r: f32| super::grid::sigmoid(r + field.density_shift);
    for v in touched {
        let i = v as usize;
        let xyz = [i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])];
        let (rv, sv) = (raw(i), field.sigma(raw(i)));
        for k in 0..3 {
            if xyz[k] + 1 >= d[k] {
                continue;
            }
            let n = i + strides[k];
            let diff = sv - field.sigma(raw(n));
            grads.add_density(v, 2.0 * w * diff * slope(rv));
            grads.add_density(n as u32, -2.0 * w * diff * slope(raw(n)));
        }
    }
}
