//! Smoothness of the density where a batch looked: total variation over the
//! touched voxels and their axis neighbours (dense TV would cost the whole grid),
//! on the activated density so empty space (raw values far below zero) is free.

use rayon::prelude::*;

use super::grad::GradBuf;
use super::grid::{CHANNELS, DENSITY, VoxelField};

/// Adds ∂/∂raw of `weight · Σ (σ_v − σ_n)²` over each touched voxel `v` and
/// its +x, +y, +z neighbours `n`, divided by the touched count. The terms are
/// worked out on every thread and added in the touched order, as one thread would.
pub fn add_total_variation(field: &VoxelField, grads: &mut GradBuf, weight: f32) {
    if weight <= 0.0 {
        return;
    }
    let d = field.dims();
    let strides = [1usize, d[0], d[0] * d[1]];
    let w = weight / grads.touched().len().max(1) as f32;
    let raw = |i: usize| field.grid.data[i * CHANNELS + DENSITY];
    // dσ/draw of softplus(raw + shift).
    let slope = |r: f32| super::grid::sigmoid(r + field.density_shift);
    let terms = |v: u32| {
        let i = v as usize;
        let xyz = [i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])];
        let (sv, slope_v) = (field.sigma(raw(i)), slope(raw(i)));
        let mut out = [(0u32, 0f32); 6];
        let mut len = 0;
        for k in 0..3 {
            if xyz[k] + 1 >= d[k] {
                continue;
            }
            let n = i + strides[k];
            let diff = sv - field.sigma(raw(n));
            out[len] = (v, 2.0 * w * diff * slope_v);
            out[len + 1] = (n as u32, -2.0 * w * diff * slope(raw(n)));
            len += 2;
        }
        (out, len)
    };
    let chunk = grads
        .touched()
        .len()
        .div_ceil(4 * rayon::current_num_threads())
        .max(1);
    let per_chunk: Vec<Vec<(u32, f32)>> = grads
        .touched()
        .par_chunks(chunk)
        .map(|vs| {
            vs.iter()
                .flat_map(|&v| {
                    let (out, len) = terms(v);
                    out.into_iter().take(len)
                })
                .collect()
        })
        .collect();
    for (voxel, g) in per_chunk.into_iter().flatten() {
        grads.add_density(voxel, g);
    }
}
