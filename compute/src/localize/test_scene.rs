//! An analytic scene for the localization tests: a textured wall with a box
//! standing out of it and a floor, ray-cast exactly from any camera.

use rayon::prelude::*;

use super::ReferenceView;
use crate::field::PinholeCamera;
use crate::freq::ImageF32;

/// Which texture the surfaces carry; another seed is an unrelated structure.
#[derive(Clone, Copy, Debug)]
pub struct Scene {
    pub texture_seed: u32,
}

/// Wall plane z, box bounds and floor height (y down, as the cameras look along +z).
const WALL_Z: f64 = 8.0;
const BOX_MIN: [f64; 3] = [-1.6, -1.0, 6.8];
const BOX_MAX: [f64; 3] = [0.4, 0.8, WALL_Z];
const FLOOR_Y: f64 = 2.2;
/// Wall columns with x above this carry a weak texture (a tenth of the contrast).
const WEAK_X: f64 = 2.0;

impl Scene {
    /// Grey image (2×2 supersampled) and the exact world point of each pixel centre.
    pub fn render(&self, camera: &PinholeCamera) -> ReferenceView {
        let (w, h) = (camera.width, camera.height);
        let pixels: Vec<(f32, Option<[f32; 3]>)> = (0..w * h)
            .into_par_iter()
            .map(|p| {
                let (x, y) = (p % w, p / w);
                let world = self.hit(&camera.ray(x, y)).map(|q| q.map(|c| c as f32));
                let mut sum = 0.0;
                for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                    let ray = camera.ray_at(x as f64 + sx, y as f64 + sy);
                    sum += self.hit(&ray).map_or(0.05, |q| self.shade(q));
                }
                ((sum / 4.0) as f32, world)
            })
            .collect();
        let image = ImageF32::from_grey(w, h, pixels.iter().map(|p| p.0).collect());
        let coords = pixels.iter().map(|p| p.1).collect();
        ReferenceView {
            camera: *camera,
            image,
            coords,
            surface: None,
            colour_depth: None,
        }
    }

    /// The nearest surface point along the ray.
    fn hit(&self, ray: &crate::field::Ray) -> Option<[f64; 3]> {
        let o: [f64; 3] = ray.origin.map(f64::from);
        let d: [f64; 3] = ray.dir.map(f64::from);
        let mut best: Option<f64> = None;
        let mut consider = |t: f64| {
            if t > 1e-6 && best.is_none_or(|b| t < b) {
                best = Some(t);
            }
        };
        if d[2].abs() > 1e-12 {
            let t = (WALL_Z - o[2]) / d[2];
            let p = at(o, d, t);
            if p[0].abs() < 9.0 && p[1] > -5.0 && p[1] < FLOOR_Y {
                consider(t);
            }
        }
        if d[1].abs() > 1e-12 {
            let t = (FLOOR_Y - o[1]) / d[1];
            let p = at(o, d, t);
            if p[0].abs() < 9.0 && p[2] < WALL_Z {
                consider(t);
            }
        }
        if let Some(t) = slab(o, d) {
            consider(t);
        }
        best.map(|t| at(o, d, t))
    }

    /// Whether the world point lies on the wall's weakly textured part.
    pub fn weakly_textured(p: [f64; 3]) -> bool {
        p[2] > WALL_Z - 1e-6 && p[0] > WEAK_X
    }

    /// Multi-octave value noise of the world point, weak on part of the wall.
    fn shade(&self, p: [f64; 3]) -> f64 {
        let octaves = [
            (1.6, 0.16),
            (0.7, 0.12),
            (0.3, 0.09),
            (0.14, 0.07),
            (0.08, 0.05),
        ];
        let mut v = 0.0;
        for (k, (wavelength, amplitude)) in octaves.iter().enumerate() {
            let q = p.map(|c| c / wavelength);
            v += amplitude
                * (value_noise(q, self.texture_seed.wrapping_mul(31).wrapping_add(k as u32)) - 0.5);
        }
        let weak = Self::weakly_textured(p);
        let contrast = if weak { 0.1 * v } else { v };
        (0.5 + 1.4 * contrast).clamp(0.02, 0.98)
    }
}

fn at(o: [f64; 3], d: [f64; 3], t: f64) -> [f64; 3] {
    [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]]
}

/// Entry distance of the ray into the box, if it enters.
fn slab(o: [f64; 3], d: [f64; 3]) -> Option<f64> {
    let (mut near, mut far) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k] < BOX_MIN[k] || o[k] > BOX_MAX[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((BOX_MIN[k] - o[k]) / d[k], (BOX_MAX[k] - o[k]) / d[k]);
        near = near.max(a.min(b));
        far = far.min(a.max(b));
    }
    (near <= far && near > 0.0).then_some(near)
}

/// Trilinear value noise in [0, 1) with a smooth fade, from an integer hash.
fn value_noise(q: [f64; 3], seed: u32) -> f64 {
    let cell = q.map(|c| c.floor());
    let f = [q[0] - cell[0], q[1] - cell[1], q[2] - cell[2]].map(|t| t * t * (3.0 - 2.0 * t));
    let mut v = 0.0;
    for corner in 0..8u32 {
        let offset = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let mut weight = 1.0;
        let mut key = [0i64; 3];
        for k in 0..3 {
            key[k] = cell[k] as i64 + i64::from(offset[k]);
            weight *= if offset[k] == 1 { f[k] } else { 1.0 - f[k] };
        }
        v += weight * hash(key, seed);
    }
    v
}

fn hash(key: [i64; 3], seed: u32) -> f64 {
    let mut h = u64::from(seed).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    for k in key {
        h ^= (k as u64)
            .wrapping_add(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(h << 6)
            .wrapping_add(h >> 2);
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    }
    h ^= h >> 31;
    (h >> 11) as f64 / (1u64 << 53) as f64
}
