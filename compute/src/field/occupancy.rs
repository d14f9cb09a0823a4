//! Empty-space skipping: which blocks of the grid may hold matter, so rays
//! step over the rest without reading voxels.

use super::grid::{CHANNELS, DENSITY, VoxelField};

/// One bit per block of `block³` voxels.
#[derive(Clone, Debug, PartialEq)]
pub struct Occupancy {
    block: usize,
    // Read by the GPU path, which uploads the same blocks.
    pub(crate) dims: [usize; 3],
    pub(crate) origin: [f32; 3],
    pub(crate) inv_block_size: f32,
    pub(crate) bits: Vec<bool>,
}

impl Occupancy {
    /// Blocks where some voxel reaches `min_alpha` over `step` metres, grown by
    /// one block so surfaces on block borders keep their neighbours.
    pub fn from_field(field: &VoxelField, block: usize, step: f32, min_alpha: f32) -> Self {
        let d = field.dims();
        let dims = d.map(|n| n.div_ceil(block));
        let mut raw = vec![false; dims[0] * dims[1] * dims[2]];
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    let o = field.voxel_index(x, y, z) * CHANNELS + DENSITY;
                    let sigma = field.sigma(field.grid.data[o]);
                    if 1.0 - (-sigma * step).exp() >= min_alpha {
                        raw[((z / block) * dims[1] + y / block) * dims[0] + x / block] = true;
                    }
                }
            }
        }
        let mut bits = raw.clone();
        let idx = |x: usize, y: usize, z: usize| (z * dims[1] + y) * dims[0] + x;
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    if !raw[idx(x, y, z)] {
                        continue;
                    }
                    for nz in z.saturating_sub(1)..(z + 2).min(dims[2]) {
                        for ny in y.saturating_sub(1)..(y + 2).min(dims[1]) {
                            for nx in x.saturating_sub(1)..(x + 2).min(dims[0]) {
                                bits[idx(nx, ny, nz)] = true;
                            }
                        }
                    }
                }
            }
        }
        let v = field.voxel_size();
        Self {
            block,
            dims,
            origin: field.grid.origin.map(|o| o as f32),
            inv_block_size: 1.0 / (v * block as f32),
            bits,
        }
    }

    pub fn is_occupied(&self, p: [f32; 3]) -> bool {
        let mut i = [0usize; 3];
        for k in 0..3 {
            let g = (p[k] - self.origin[k]) * self.inv_block_size;
            if g < 0.0 {
                return false;
            }
            i[k] = g as usize;
            if i[k] >= self.dims[k] {
                return false;
            }
        }
        self.bits[(i[2] * self.dims[1] + i[1]) * self.dims[0] + i[0]]
    }

    /// Marks the blocks holding any voxel of `voxels` (flags over a grid of
    /// `dims`, the field's), so rays sample where a local update may put matter.
    pub fn include_voxels(&mut self, dims: [usize; 3], voxels: &[bool]) {
        for (i, _) in voxels.iter().enumerate().filter(|(_, v)| **v) {
            let xyz = [
                i % dims[0],
                (i / dims[0]) % dims[1],
                i / (dims[0] * dims[1]),
            ];
            let b = xyz.map(|c| c / self.block);
            self.bits[(b[2] * self.dims[1] + b[1]) * self.dims[0] + b[0]] = true;
        }
    }

    /// Share of blocks marked occupied.
    pub fn fraction(&self) -> f64 {
        self.bits.iter().filter(|b| **b).count() as f64 / self.bits.len().max(1) as f64
    }

    pub fn block(&self) -> usize {
        self.block
    }
}
