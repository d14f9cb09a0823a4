//! Smoothness of the density where a batch looked: total variation over the
//! touched voxels and their axis neighbours (dense TV would cost the whole grid).

use super::grad::GradBuf;
use super::grid::{CHANNELS, DENSITY, VoxelField};

/// Adds ∂/∂raw of `weight · Σ (raw_v − raw_n)²` over each touched voxel `v`
/// and its +x, +y, +z neighbours `n`.
pub fn add_total_variation(field: &VoxelField, grads: &mut GradBuf, weight: f32) {
    if weight <= 0.0 {
        return;
    }
    let d = field.dims();
    let strides = [1usize, d[0], d[0] * d[1]];
    let touched = grads.touched.clone();
    for v in touched {
        let i = v as usize;
        let xyz = [i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])];
        let raw = field.grid.data[i * CHANNELS + DENSITY];
        for k in 0..3 {
            if xyz[k] + 1 >= d[k] {
                continue;
            }
            let n = i + strides[k];
            let diff = raw - field.grid.data[n * CHANNELS + DENSITY];
            grads.add_density(v, 2.0 * weight * diff);
            grads.add_density(n as u32, -2.0 * weight * diff);
        }
    }
}
