//! Empty-space skipping: which blocks of the grid may hold matter, so rays
//! step over the rest without reading voxels.

use super::camera::PinholeCamera;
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
        Self::grown(field, block, |raw| {
            1.0 - (-field.sigma(raw) * step).exp() >= min_alpha
        })
    }

    /// Blocks where some voxel's raw density reaches `min_raw`, grown by one
    /// block: a point outside them interpolates only voxels below `min_raw`,
    /// so its density is below it too and a ray may step over the block.
    pub fn from_raw_density(field: &VoxelField, block: usize, min_raw: f32) -> Self {
        Self::grown(field, block, |raw| raw >= min_raw)
    }

    /// Blocks holding a voxel whose raw density is `matter`, and their 26 neighbours.
    fn grown(field: &VoxelField, block: usize, matter: impl Fn(f32) -> bool) -> Self {
        let d = field.dims();
        let dims = d.map(|n| n.div_ceil(block));
        let mut raw = vec![false; dims[0] * dims[1] * dims[2]];
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    let o = field.voxel_index(x, y, z) * CHANNELS + DENSITY;
                    if matter(field.grid.data[o]) {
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
        Self::over(field, block, dims, bits)
    }

    /// Blocks holding a voxel centre that at least `min_views` of `cameras`
    /// see (inside the image, farther than `near`). Matter seen by one view
    /// only is unconstrained by the others: few-view fits paint each image onto
    /// fog in front of its own camera there, so rays skip such blocks.
    pub fn covisible(
        field: &VoxelField,
        cameras: &[PinholeCamera],
        block: usize,
        min_views: usize,
        near: f64,
    ) -> Self {
        let d = field.dims();
        let dims = d.map(|n| n.div_ceil(block));
        let mut bits = vec![false; dims[0] * dims[1] * dims[2]];
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    let b = ((z / block) * dims[1] + y / block) * dims[0] + x / block;
                    if bits[b] {
                        continue;
                    }
                    let p = field.centre(x, y, z).map(f64::from);
                    let seen = cameras
                        .iter()
                        .filter(|c| c.pixel_of(p).is_some_and(|(_, depth)| depth > near))
                        .count();
                    bits[b] = seen >= min_views;
                }
            }
        }
        Self::over(field, block, dims, bits)
    }

    /// Blocks of `block³` voxels of `field`, `dims` of them, flagged by `bits`.
    fn over(field: &VoxelField, block: usize, dims: [usize; 3], bits: Vec<bool>) -> Self {
        Self {
            block,
            dims,
            origin: field.grid.origin.map(|o| o as f32),
            inv_block_size: 1.0 / (field.voxel_size() * block as f32),
            bits,
        }
    }

    /// Keeps only the blocks `other` marks too (the same field and block size).
    pub fn intersect(&mut self, other: &Occupancy) {
        assert_eq!(
            (self.block, self.dims),
            (other.block, other.dims),
            "occupancies of different grids"
        );
        for (a, b) in self.bits.iter_mut().zip(&other.bits) {
            *a &= *b;
        }
    }

    pub fn is_occupied(&self, p: [f32; 3]) -> bool {
        self.block_of(p)
            .is_some_and(|i| self.bits[(i[2] * self.dims[1] + i[1]) * self.dims[0] + i[0]])
    }

    /// How far along `dir` (in its own units) `p` stays inside its block when
    /// that block is empty; `None` where it holds matter or `p` is outside.
    pub fn empty_run(&self, p: [f32; 3], dir: [f32; 3]) -> Option<f32> {
        let i = self.block_of(p)?;
        if self.bits[(i[2] * self.dims[1] + i[1]) * self.dims[0] + i[0]] {
            return None;
        }
        let mut run = f32::INFINITY;
        for k in 0..3 {
            // Block coordinates of p along axis k, and the face the ray leaves by.
            let g = (p[k] - self.origin[k]) * self.inv_block_size;
            let to_face = if dir[k] > 0.0 {
                (i[k] + 1) as f32 - g
            } else if dir[k] < 0.0 {
                i[k] as f32 - g
            } else {
                continue;
            };
            run = run.min(to_face / (dir[k] * self.inv_block_size));
        }
        Some(run.max(0.0))
    }

    fn block_of(&self, p: [f32; 3]) -> Option<[usize; 3]> {
        let mut i = [0usize; 3];
        for k in 0..3 {
            let g = (p[k] - self.origin[k]) * self.inv_block_size;
            if g < 0.0 {
                return None;
            }
            i[k] = g as usize;
            if i[k] >= self.dims[k] {
                return None;
            }
        }
        Some(i)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A 50×50 pixel camera at `(-2, y, 2)` looking along +x (28° field of view).
    fn camera_at(y: f64) -> PinholeCamera {
        PinholeCamera {
            fx: 100.0,
            fy: 100.0,
            cx: 25.0,
            cy: 25.0,
            width: 50,
            height: 50,
            // Columns: right −y, down −z, forward +x.
            c2w: [
                [0.0, 0.0, 1.0, -2.0],
                [-1.0, 0.0, 0.0, y],
                [0.0, -1.0, 0.0, 2.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
        }
    }

    #[test]
    fn an_empty_blocks_run_ends_at_the_face_the_ray_leaves_by() {
        let mut field = VoxelField::empty([8, 8, 8], [0.0; 3], 0.5, 1e-4);
        // Matter in the far corner voxel only: its block (1 m blocks) and its
        // neighbours are marked, the block at the origin is not.
        let o = field.voxel_index(7, 7, 7) * CHANNELS + DENSITY;
        field.grid.data[o] = 50.0;
        let occupancy = Occupancy::from_raw_density(&field, 2, 10.0);
        assert!(occupancy.is_occupied([3.9, 3.9, 3.9]));
        assert!(occupancy.is_occupied([2.1, 2.1, 2.1]), "a neighbour block");
        let p = [0.25, 0.5, 0.75];
        let run = |dir| occupancy.empty_run(p, dir).expect("empty block");
        assert!((run([1.0, 0.0, 0.0]) - 0.75).abs() < 1e-6);
        assert!((run([-1.0, 0.0, 0.0]) - 0.25).abs() < 1e-6);
        // Leaving by the +z face (0.25 m away at speed 0.5) before the +x face.
        assert!((run([1.0, 0.0, 0.5]) - 0.5).abs() < 1e-6);
        assert_eq!(occupancy.empty_run([3.5, 3.5, 3.5], [1.0, 0.0, 0.0]), None);
        assert_eq!(occupancy.empty_run([-0.1, 0.5, 0.5], [1.0, 0.0, 0.0]), None);
    }

    #[test]
    fn only_what_two_views_see_is_covisible() {
        let field = VoxelField::empty([8, 8, 8], [0.0; 3], 0.5, 1e-4);
        let cams = [camera_at(1.0), camera_at(3.0)];
        let two = Occupancy::covisible(&field, &cams, 1, 2, 0.2);
        let one = Occupancy::covisible(&field, &cams, 1, 1, 0.2);
        // Near the cameras their frusta do not overlap yet; far off they do.
        let near_a = field.centre(0, 2, 4);
        let far_between = field.centre(7, 4, 4);
        assert!(one.is_occupied(near_a));
        assert!(!two.is_occupied(near_a));
        assert!(two.is_occupied(far_between));
        // A point neither camera sees is empty for either threshold.
        let outside = field.centre(0, 7, 0);
        assert!(!one.is_occupied(outside));
        let mut both = Occupancy::from_field(&field, 1, 0.5, 0.0);
        both.intersect(&two);
        assert_eq!(both.fraction(), two.fraction());
        assert!(two.fraction() < one.fraction());
    }
}
