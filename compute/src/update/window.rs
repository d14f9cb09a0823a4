//! Where a local update may act: the change mask grown into the local
//! reconstruction window (seed §3.3), and the field bricks the window's rays
//! cross near the surface.

use crate::field::{CHANNELS, DENSITY, PinholeCamera, VoxelField, point};

/// `mask` grown by `radius` pixels in every direction (a square window:
/// separable, O(pixels) per pass).
pub fn dilate(mask: &[bool], width: usize, height: usize, radius: usize) -> Vec<bool> {
    if radius == 0 {
        return mask.to_vec();
    }
    let grow_line = |line: &[bool]| -> Vec<bool> {
        // Distance since the last set pixel, forward then backward.
        let n = line.len();
        let mut out = vec![false; n];
        let mut last: Option<usize> = None;
        for (i, &v) in line.iter().enumerate() {
            if v {
                last = Some(i);
            }
            out[i] = last.is_some_and(|l| i - l <= radius);
        }
        last = None;
        for i in (0..n).rev() {
            if line[i] {
                last = Some(i);
            }
            out[i] |= last.is_some_and(|l| l - i <= radius);
        }
        out
    };
    let mut rows = vec![false; mask.len()];
    for y in 0..height {
        let r = grow_line(&mask[y * width..(y + 1) * width]);
        rows[y * width..(y + 1) * width].copy_from_slice(&r);
    }
    let mut out = vec![false; mask.len()];
    for x in 0..width {
        let column: Vec<bool> = (0..height).map(|y| rows[y * width + x]).collect();
        for (y, v) in grow_line(&column).into_iter().enumerate() {
            out[y * width + x] = v;
        }
    }
    out
}

/// One view's window: its camera, which pixels are in it and the distances
/// along their rays at which a surface is expected (the parent's, the new
/// epoch's, or both).
#[derive(Clone, Copy, Debug)]
pub struct WindowRays<'a> {
    pub camera: &'a PinholeCamera,
    pub window: &'a [bool],
    pub surface: &'a [Vec<f32>],
}

/// The bricks of `brick` voxels a window ray crosses within `band` metres of
/// a surface distance: flags per brick (x fastest) and the brick grid's size.
pub fn touched_bricks(
    field: &VoxelField,
    windows: &[WindowRays<'_>],
    band: f32,
    brick: usize,
) -> (Vec<bool>, [usize; 3]) {
    let d = field.dims();
    let nb = d.map(|n| n.div_ceil(brick));
    let mut flags = vec![false; nb[0] * nb[1] * nb[2]];
    let v = field.voxel_size();
    let origin = field.grid.origin.map(|o| o as f32);
    let step = 0.5 * v;
    for w in windows {
        let cam = w.camera;
        for (pixel, _) in w.window.iter().enumerate().filter(|(_, in_w)| **in_w) {
            let ray = cam.ray(pixel % cam.width, pixel / cam.width);
            for &t0 in &w.surface[pixel] {
                let samples = (2.0 * band / step).ceil() as usize + 1;
                for s in 0..samples {
                    let p = point(&ray, t0 - band + s as f32 * step);
                    let mut b = [0usize; 3];
                    let inside = (0..3).all(|k| {
                        let g = ((p[k] - origin[k]) / v).floor();
                        if g < 0.0 || g as usize >= d[k] {
                            return false;
                        }
                        b[k] = g as usize / brick;
                        true
                    });
                    if inside {
                        flags[(b[2] * nb[1] + b[1]) * nb[0] + b[0]] = true;
                    }
                }
            }
        }
    }
    (flags, nb)
}

/// Per voxel: whether it lies in a flagged brick.
pub fn brick_voxels(dims: [usize; 3], bricks: &[bool], brick: usize) -> Vec<bool> {
    let nb = dims.map(|n| n.div_ceil(brick));
    let mut out = vec![false; dims[0] * dims[1] * dims[2]];
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            let row = (z * dims[1] + y) * dims[0];
            let brow = ((z / brick) * nb[1] + y / brick) * nb[0];
            for x in 0..dims[0] {
                out[row + x] = bricks[brow + x / brick];
            }
        }
    }
    out
}

/// One view's window and the new epoch's matches in it: (pixel, distance).
#[derive(Clone, Copy, Debug)]
pub struct WindowMatches<'a> {
    pub camera: &'a PinholeCamera,
    pub window: &'a [bool],
    pub matches: &'a [(usize, f32)],
}

/// Empties the trainable voxels that a new-epoch match looks through: a ray
/// that meets the surface at distance `t` crosses free space up to
/// `t − margin`, so what the parent held there is gone (a spall's lost
/// concrete). Raw 0 is the untrained field's near-empty value. Returns how
/// many voxels were emptied.
pub fn carve_free_space(
    field: &mut VoxelField,
    windows: &[WindowMatches<'_>],
    trainable: &[bool],
    near: f32,
    margin: f32,
) -> usize {
    let d = field.dims();
    let v = field.voxel_size();
    let origin = field.grid.origin.map(|o| o as f32);
    let mut carved = 0;
    for w in windows {
        let cam = w.camera;
        for &(pixel, t) in w.matches.iter().filter(|(p, _)| w.window[*p]) {
            let ray = cam.ray(pixel % cam.width, pixel / cam.width);
            let mut s = near;
            while s < t - margin {
                let p = point(&ray, s);
                s += 0.5 * v;
                let mut g = [0usize; 3];
                let inside = (0..3).all(|k| {
                    let c = ((p[k] - origin[k]) / v).floor();
                    g[k] = c as usize;
                    c >= 0.0 && (c as usize) < d[k]
                });
                if !inside {
                    continue;
                }
                let i = field.voxel_index(g[0], g[1], g[2]);
                let raw = &mut field.grid.data[i * CHANNELS + DENSITY];
                if trainable[i] && *raw > 0.0 {
                    *raw = 0.0;
                    carved += 1;
                }
            }
        }
    }
    carved
}
