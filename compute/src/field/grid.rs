//! The field's voxel grid: raw density and colour channels at voxel centres,
//! read by trilinear interpolation, and its activations.

use twinvault_schema::Grid;

use super::camera::Ray;

/// Channel 0 is raw density; 1–3 raw RGB; 4 raw auxiliary luminance (the
/// enhanced or equalised image the geometry is also fitted to).
pub const CHANNELS: usize = 5;
pub const DENSITY: usize = 0;
pub const AUX: usize = 4;

/// The eight corners around a point and their trilinear weights.
#[derive(Clone, Copy, Debug, Default)]
pub struct Corners {
    /// Voxel indices (`(z * ny + y) * nx + x`).
    pub voxel: [u32; 8],
    pub weight: [f32; 8],
    /// Fractional position inside the cell, for gradients of the weights.
    pub frac: [f32; 3],
}

/// A radiance field over an axis-aligned box.
#[derive(Clone, Debug, PartialEq)]
pub struct VoxelField {
    /// `channels == CHANNELS`; samples sit at voxel centres.
    pub grid: Grid,
    /// Added to raw density before softplus, so a zero grid is nearly empty.
    pub density_shift: f32,
}

pub fn softplus(x: f32) -> f32 {
    if x > 20.0 {
        x
    } else if x < -20.0 {
        // ln(1 + e) rounds to e itself for e < 2⁻²⁴: empty space, the common
        // case, skips the logarithm.
        x.exp()
    } else {
        x.exp().ln_1p()
    }
}

pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl VoxelField {
    /// A field of `dims` voxels of `voxel_size` metres from `origin`, with every
    /// voxel at opacity `alpha_init` over one voxel and grey colour.
    pub fn empty(dims: [usize; 3], origin: [f64; 3], voxel_size: f64, alpha_init: f32) -> Self {
        let grid = Grid::zeros(dims, CHANNELS, origin, voxel_size);
        // softplus(shift) · voxel = −ln(1 − α): the density that gives α per voxel.
        let sigma = -(1.0 - alpha_init).ln() / voxel_size as f32;
        let density_shift = (sigma.exp_m1()).ln();
        Self {
            grid,
            density_shift,
        }
    }

    pub fn dims(&self) -> [usize; 3] {
        self.grid.dims
    }

    pub fn voxel_size(&self) -> f32 {
        self.grid.voxel_size as f32
    }

    pub fn voxel_index(&self, x: usize, y: usize, z: usize) -> usize {
        let d = self.grid.dims;
        (z * d[1] + y) * d[0] + x
    }

    /// Density (per metre) of a raw value.
    pub fn sigma(&self, raw: f32) -> f32 {
        softplus(raw + self.density_shift)
    }

    /// The corners around world point `p`, or `None` outside the sampled box.
    #[inline(always)]
    pub fn corners(&self, p: [f32; 3]) -> Option<Corners> {
        let d = self.grid.dims;
        let inv = 1.0 / self.voxel_size();
        let mut base = [0usize; 3];
        let mut frac = [0f32; 3];
        for k in 0..3 {
            let g = (p[k] - self.grid.origin[k] as f32) * inv - 0.5;
            let top = (d[k] - 1) as f32;
            // A hair of slack so rounding on the box's faces stays inside.
            if !(-1e-3..=top + 1e-3).contains(&g) {
                return None;
            }
            let g = g.clamp(0.0, top);
            // g ≥ 0, so truncation is the floor (and no libm call).
            let i = (g as usize).min(d[k].saturating_sub(2));
            base[k] = i;
            frac[k] = g - i as f32;
        }
        let mut c = Corners {
            frac,
            ..Corners::default()
        };
        let [fx, fy, fz] = frac;
        // Index steps to the +1 corner along each axis (0 on a one-voxel axis).
        let strides = [1, d[0], d[0] * d[1]];
        let step = [0, 1, 2].map(|k| if base[k] + 1 < d[k] { strides[k] } else { 0 });
        let first = self.voxel_index(base[0], base[1], base[2]);
        for n in 0..8 {
            let (dx, dy, dz) = (n & 1, (n >> 1) & 1, (n >> 2) & 1);
            c.voxel[n] = (first + dx * step[0] + dy * step[1] + dz * step[2]) as u32;
            let wx = if dx == 1 { fx } else { 1.0 - fx };
            let wy = if dy == 1 { fy } else { 1.0 - fy };
            let wz = if dz == 1 { fz } else { 1.0 - fz };
            c.weight[n] = wx * wy * wz;
        }
        Some(c)
    }

    /// All raw channels at the corners' point.
    pub fn interpolate(&self, c: &Corners) -> [f32; CHANNELS] {
        let mut out = [0f32; CHANNELS];
        for n in 0..8 {
            let o = c.voxel[n] as usize * CHANNELS;
            let w = c.weight[n];
            let v = &self.grid.data[o..o + CHANNELS];
            for (acc, x) in out.iter_mut().zip(v) {
                *acc += w * x;
            }
        }
        out
    }

    /// The raw density alone at the corners' point (the same value as
    /// [`Self::interpolate`]'s, at an eighth of the reads).
    #[inline(always)]
    pub fn interpolate_density(&self, c: &Corners) -> f32 {
        let mut out = 0f32;
        for n in 0..8 {
            out += c.weight[n] * self.grid.data[c.voxel[n] as usize * CHANNELS + DENSITY];
        }
        out
    }

    /// ∂(interpolated value)/∂p per corner, in world units: the trilinear
    /// weights' spatial derivatives, for normals from the density gradient.
    pub fn weight_gradients(&self, c: &Corners) -> [[f32; 3]; 8] {
        let inv = 1.0 / self.voxel_size();
        let [fx, fy, fz] = c.frac;
        let mut out = [[0f32; 3]; 8];
        for (n, g) in out.iter_mut().enumerate() {
            let (dx, dy, dz) = (n & 1, (n >> 1) & 1, (n >> 2) & 1);
            let (wx, sx) = if dx == 1 { (fx, 1.0) } else { (1.0 - fx, -1.0) };
            let (wy, sy) = if dy == 1 { (fy, 1.0) } else { (1.0 - fy, -1.0) };
            let (wz, sz) = if dz == 1 { (fz, 1.0) } else { (1.0 - fz, -1.0) };
            *g = [sx * wy * wz * inv, wx * sy * wz * inv, wx * wy * sz * inv];
        }
        out
    }

    /// The raw density gradient at the corners' point.
    pub fn density_gradient(&self, c: &Corners) -> [f32; 3] {
        let wg = self.weight_gradients(c);
        let mut g = [0f32; 3];
        for (w, &voxel) in wg.iter().zip(&c.voxel) {
            let v = self.grid.data[voxel as usize * CHANNELS + DENSITY];
            for k in 0..3 {
                g[k] += w[k] * v;
            }
        }
        g
    }

    /// Where a ray enters and leaves the sampled box, if it meets it ahead.
    pub fn ray_box(&self, origin: [f32; 3], dir: [f32; 3]) -> Option<(f32, f32)> {
        let v = self.voxel_size();
        // Samples live between the first and last voxel centres.
        let lo: [f32; 3] = [0, 1, 2].map(|k| self.grid.origin[k] as f32 + 0.5 * v);
        let hi: [f32; 3] = [0, 1, 2].map(|k| lo[k] + (self.grid.dims[k] - 1) as f32 * v);
        ray_aabb(lo, hi, &Ray { origin, dir })
    }

    /// Resamples to voxels of `voxel` metres over the same box by trilinear interpolation: the
    /// coarse stage's field is where the fine stage starts.
    pub fn resample(&self, voxel: f64) -> Self {
        let dims = self
            .grid
            .dims
            .map(|n| ((n as f64 * self.grid.voxel_size / voxel).round() as usize).max(2));
        let mut out = Self {
            grid: Grid::zeros(dims, CHANNELS, self.grid.origin, voxel),
            density_shift: self.density_shift,
        };
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let p = out.centre(x, y, z);
                    let q = self.clamp_inside(p);
                    let c = self.corners(q).expect("clamped inside");
                    let v = self.interpolate(&c);
                    let o = out.voxel_index(x, y, z) * CHANNELS;
                    out.grid.data[o..o + CHANNELS].copy_from_slice(&v);
                }
            }
        }
        out
    }

    /// The world position of voxel `(x, y, z)`'s centre.
    pub fn centre(&self, x: usize, y: usize, z: usize) -> [f32; 3] {
        let v = self.grid.voxel_size;
        let o = self.grid.origin;
        [
            (o[0] + (x as f64 + 0.5) * v) as f32,
            (o[1] + (y as f64 + 0.5) * v) as f32,
            (o[2] + (z as f64 + 0.5) * v) as f32,
        ]
    }

    fn clamp_inside(&self, p: [f32; 3]) -> [f32; 3] {
        let v = self.voxel_size();
        let mut q = p;
        for k in 0..3 {
            let lo = self.grid.origin[k] as f32 + 0.5 * v;
            let hi = lo + (self.grid.dims[k] - 1) as f32 * v;
            q[k] = p[k].clamp(lo, hi);
        }
        q
    }
}

/// Where a ray enters and leaves the box `[lo, hi]`, if it meets it ahead (slabs).
pub fn ray_aabb(lo: [f32; 3], hi: [f32; 3], ray: &Ray) -> Option<(f32, f32)> {
    let (mut t0, mut t1) = (0f32, f32::INFINITY);
    for (k, (l, h)) in lo.iter().zip(&hi).enumerate() {
        let (o, d) = (ray.origin[k], ray.dir[k]);
        if d.abs() < 1e-9 {
            if o < *l || o > *h {
                return None;
            }
            continue;
        }
        let (a, b) = ((l - o) / d, (h - o) / d);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t1 > t0).then_some((t0, t1))
}
