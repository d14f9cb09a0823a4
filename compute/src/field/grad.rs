//! Gradient accumulation over the voxels a batch touched, and the sparse Adam
//! step that updates only those (a dense step would cost the whole grid).

use rayon::prelude::*;

use super::background::{BG_CHANNELS, BgTaps};
use super::grid::{CHANNELS, Corners, DENSITY, VoxelField};

/// One thread's gradients for a batch.
#[derive(Debug)]
pub struct GradBuf {
    pub grid: Vec<f32>,
    pub background: Vec<f32>,
    /// Voxels with a non-zero gradient, each once, and their bitmap (the
    /// two kept in step, so the fields are private).
    touched: Vec<u32>,
    marked: Vec<u64>,
}

impl GradBuf {
    pub fn new(voxels: usize, background_cells: usize) -> Self {
        Self {
            grid: vec![0.0; voxels * CHANNELS],
            background: vec![0.0; background_cells * BG_CHANNELS],
            touched: Vec::new(),
            marked: vec![0; voxels.div_ceil(64)],
        }
    }

    /// Gradients worked out elsewhere (the GPU path's) over the voxels `touched`.
    pub fn with_gradients(grid: Vec<f32>, background: Vec<f32>, touched: &[u32]) -> Self {
        let mut buf = Self {
            marked: vec![0; (grid.len() / CHANNELS).div_ceil(64)],
            grid,
            background,
            touched: Vec::with_capacity(touched.len()),
        };
        for &v in touched {
            buf.mark(v);
        }
        buf
    }

    /// Voxels with a non-zero gradient, each once, in the order first touched.
    pub fn touched(&self) -> &[u32] {
        &self.touched
    }

    pub fn add_corners(&mut self, corners: &Corners, d_raw: &[f32; CHANNELS]) {
        for n in 0..8 {
            let w = corners.weight[n];
            if w == 0.0 {
                continue;
            }
            let v = corners.voxel[n];
            self.mark(v);
            let o = v as usize * CHANNELS;
            for (g, d) in self.grid[o..o + CHANNELS].iter_mut().zip(d_raw) {
                *g += w * d;
            }
        }
    }

    /// Adds `d` to the raw density of voxel `v`.
    pub fn add_density(&mut self, v: u32, d: f32) {
        self.add_channel(v, DENSITY, d);
    }

    /// Adds `d` to raw channel `channel` of voxel `v`.
    pub fn add_channel(&mut self, v: u32, channel: usize, d: f32) {
        self.mark(v);
        self.grid[v as usize * CHANNELS + channel] += d;
    }

    pub fn add_background(&mut self, taps: &BgTaps, channel: usize, d: f32) {
        for (cell, w) in taps.cell.iter().zip(taps.weight) {
            self.background[*cell as usize * BG_CHANNELS + channel] += w * d;
        }
    }

    /// Whether voxel `v` has a gradient in this batch.
    pub fn is_touched(&self, v: u32) -> bool {
        self.marked[v as usize / 64] & (1u64 << (v % 64)) != 0
    }

    fn mark(&mut self, v: u32) {
        let (word, bit) = (v as usize / 64, 1u64 << (v % 64));
        if self.marked[word] & bit == 0 {
            self.marked[word] |= bit;
            self.touched.push(v);
        }
    }

    /// Adds `other` into `self` and clears `other`.
    pub fn absorb(&mut self, other: &mut GradBuf) {
        for &v in &other.touched {
            let o = v as usize * CHANNELS;
            self.mark(v);
            for c in 0..CHANNELS {
                self.grid[o + c] += other.grid[o + c];
            }
        }
        for (a, b) in self.background.iter_mut().zip(other.background.iter_mut()) {
            *a += *b;
            *b = 0.0;
        }
        other.clear();
    }

    /// Drops the gradients of voxels outside `trainable`: a local update's
    /// frozen base (seed §3.3) keeps its values exactly.
    pub fn retain_voxels(&mut self, trainable: &[bool]) {
        let mut kept = Vec::with_capacity(self.touched.len());
        for &v in &self.touched {
            if trainable[v as usize] {
                kept.push(v);
            } else {
                let o = v as usize * CHANNELS;
                self.grid[o..o + CHANNELS].fill(0.0);
                self.marked[v as usize / 64] &= !(1u64 << (v % 64));
            }
        }
        self.touched = kept;
    }

    /// Zeroes what the batch touched (cheap: only those voxels).
    pub fn clear(&mut self) {
        for &v in &self.touched {
            let o = v as usize * CHANNELS;
            self.grid[o..o + CHANNELS].fill(0.0);
            self.marked[v as usize / 64] = 0;
        }
        self.touched.clear();
        self.background.fill(0.0);
    }
}

/// Adam's decay rates and epsilon, shared with the GPU path's step.
pub const ADAM_BETA1: f32 = 0.9;
pub const ADAM_BETA2: f32 = 0.99;
/// A tiny epsilon: density gradients start near 1e-10 (softplus at a low
/// initial opacity), and a larger one would freeze them.
pub const ADAM_EPSILON: f32 = 1e-15;

/// Adam's moments for every parameter; updates are applied to touched voxels only.
#[derive(Debug)]
pub struct SparseAdam {
    pub lr_density: f32,
    pub lr_colour: f32,
    pub beta1: f32,
    pub beta2: f32,
    m: Vec<f32>,
    v: Vec<f32>,
    bg_m: Vec<f32>,
    bg_v: Vec<f32>,
    step: i32,
}

impl SparseAdam {
    pub fn new(params: usize, bg_params: usize, lr_density: f32, lr_colour: f32) -> Self {
        Self {
            lr_density,
            lr_colour,
            beta1: ADAM_BETA1,
            beta2: ADAM_BETA2,
            m: vec![0.0; params],
            v: vec![0.0; params],
            bg_m: vec![0.0; bg_params],
            bg_v: vec![0.0; bg_params],
            step: 0,
        }
    }

    /// One step on the voxels `grads` touched and on the whole background.
    /// The grid is cut into runs of voxels stepped on every thread; each
    /// parameter's update is the same whatever the cut.
    pub fn step(&mut self, field: &mut VoxelField, bg: &mut [f32], grads: &GradBuf) {
        self.step += 1;
        let c1 = 1.0 - self.beta1.powi(self.step);
        let c2 = 1.0 - self.beta2.powi(self.step);
        let (b1, b2) = (self.beta1, self.beta2);
        let update = |p: &mut f32, m: &mut f32, v: &mut f32, g: f32, lr: f32| {
            if !g.is_finite() {
                return;
            }
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= lr * (*m / c1) / ((*v / c2).sqrt() + ADAM_EPSILON);
        };
        let lr = |c: usize| {
            if c == DENSITY {
                self.lr_density
            } else {
                self.lr_colour
            }
        };
        // Runs of whole bitmap words, so a run's voxels are found from its bits
        // in order (a sequential sweep of its part of the grid).
        let words = grads
            .marked
            .len()
            .div_ceil(8 * rayon::current_num_threads())
            .max(1);
        let run = words * 64 * CHANNELS;
        field
            .grid
            .data
            .par_chunks_mut(run)
            .zip(self.m.par_chunks_mut(run))
            .zip(self.v.par_chunks_mut(run))
            .zip(grads.grid.par_chunks(run))
            .zip(grads.marked.par_chunks(words))
            .for_each(|((((data, m), v), g), marked)| {
                for (w, &bits) in marked.iter().enumerate() {
                    let mut bits = bits;
                    while bits != 0 {
                        let o = (w * 64 + bits.trailing_zeros() as usize) * CHANNELS;
                        bits &= bits - 1;
                        for c in 0..CHANNELS {
                            let i = o + c;
                            update(&mut data[i], &mut m[i], &mut v[i], g[i], lr(c));
                        }
                    }
                }
            });
        for (i, p) in bg.iter_mut().enumerate() {
            update(
                p,
                &mut self.bg_m[i],
                &mut self.bg_v[i],
                grads.background[i],
                self.lr_colour,
            );
        }
    }
}
