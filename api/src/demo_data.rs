//! Small deterministic synthetic twins for the demo and the store benchmark: a deck
//! slab as a density + colour grid and as a plate mesh, and local damage to both.
//! (The full synthetic scenes with ground truth arrive with `twinvault synth`.)

use twinvault_schema::{Grid, Mesh};

/// A hash of integer coordinates to [0, 1): repeatable noise without a crate.
fn lattice(x: i64, y: i64, z: i64, seed: u64) -> f32 {
    let mut h = seed ^ 0x9e37_79b9_7f4a_7c15;
    for v in [x, y, z] {
        h ^= v as u64;
        h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h ^= h >> 31;
    }
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Value noise, trilinear between lattice points `period` voxels apart.
pub fn smooth_noise(x: usize, y: usize, z: usize, period: usize, seed: u64) -> f32 {
    let p = period.max(1) as f32;
    let (fx, fy, fz) = (x as f32 / p, y as f32 / p, z as f32 / p);
    let (ix, iy, iz) = (fx.floor() as i64, fy.floor() as i64, fz.floor() as i64);
    let (tx, ty, tz) = (fx - ix as f32, fy - iy as f32, fz - iz as f32);
    let mut acc = 0.0;
    for (dz, wz) in [(0, 1.0 - tz), (1, tz)] {
        for (dy, wy) in [(0, 1.0 - ty), (1, ty)] {
            for (dx, wx) in [(0, 1.0 - tx), (1, tx)] {
                acc += wx * wy * wz * lattice(ix + dx, iy + dy, iz + dz, seed);
            }
        }
    }
    acc
}

/// A deck slab filling the middle third of a `n`³ grid (0.05 m voxels): density
/// in channel 0, concrete-grey colour with texture in channels 1–3.
pub fn deck_field(n: usize, seed: u64) -> Grid {
    let mut grid = Grid::zeros([n, n, n], 4, [0.0, 0.0, 0.0], 0.05);
    let (lo, hi) = (n / 3, 2 * n / 3);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let texture = smooth_noise(x, y, z, 4, seed);
                let inside = (lo..hi).contains(&z);
                let density = if inside {
                    20.0 + 5.0 * texture
                } else {
                    0.02 * texture
                };
                let grey = 0.55 + 0.2 * texture;
                grid.voxel_mut(x, y, z)
                    .copy_from_slice(&[density, grey, grey, grey * 0.95]);
            }
        }
    }
    grid
}

/// Removes material in a ball (a spall): density drops, exposed colour darkens.
pub fn carve_spall(grid: &mut Grid, centre: [usize; 3], radius: usize) {
    let r2 = (radius * radius) as i64;
    let range = |c: usize, d: usize| c.saturating_sub(radius)..(c + radius + 1).min(d);
    for z in range(centre[2], grid.dims[2]) {
        for y in range(centre[1], grid.dims[1]) {
            for x in range(centre[0], grid.dims[0]) {
                let d2: i64 = [x, y, z]
                    .iter()
                    .zip(centre)
                    .map(|(&a, c)| (a as i64 - c as i64).pow(2))
                    .sum();
                if d2 <= r2 {
                    let v = grid.voxel_mut(x, y, z);
                    v[0] *= 0.05;
                    for c in &mut v[1..] {
                        *c *= 0.6;
                    }
                }
            }
        }
    }
}

/// Pushes the surface down by up to `depth` metres within `radius` of `centre`.
pub fn dent_mesh(mesh: &mut Mesh, centre: [f32; 2], radius: f32, depth: f32) {
    for p in &mut mesh.positions {
        let d = ((p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2)).sqrt();
        if d < radius {
            p[2] -= depth * (1.0 - d / radius);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_data_is_deterministic_and_local() {
        assert_eq!(deck_field(16, 3), deck_field(16, 3));
        assert_ne!(deck_field(16, 3), deck_field(16, 4));
        let before = deck_field(32, 1);
        let mut after = before.clone();
        carve_spall(&mut after, [16, 16, 16], 2);
        let changed = before
            .data
            .iter()
            .zip(&after.data)
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(changed, 33 * 4, "a radius-2 ball holds 33 voxels");
        let mut mesh = Mesh::plane(4, 4.0, 1.0);
        dent_mesh(&mut mesh, [2.0, 2.0], 1.1, 0.1);
        assert!((mesh.positions[12][2] - 0.9).abs() < 1e-6);
        assert_eq!(mesh.positions[0][2], 1.0);
    }
}
