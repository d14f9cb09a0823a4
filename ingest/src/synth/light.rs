//! Per-epoch illumination and the camera's response. A bridge is lit by the
//! sun (direction, strength and colour drawn per epoch), a blue sky and light
//! bounced off the ground; a tunnel by ceiling lamps with inverse-square
//! falloff, with its second epoch a low-light one (half the lamps off, the rest
//! dimmed, exposure pushed, sensor noise up). Every direct light casts shadows
//! through a shadow ray. The camera applies exposure, a white-balance error,
//! read and shot noise, a soft highlight shoulder and the sRGB curve.

use serde::Serialize;

use super::geom::{Cavity, Hit, NUDGE, World};
use super::math::{V3, v3};
use super::rng::{Rng, hash, mix64, quick_gaussian, tag};

/// A point light.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Lamp {
    pub position: [f64; 3],
    /// Irradiance at 1 m, facing the lamp.
    pub power: f64,
}

/// The light of one epoch, as written to `scene.json` too.
#[derive(Clone, Debug, Serialize)]
pub struct Lighting {
    /// Compass of the sun: degrees from world +X towards +Y; `None` in a tunnel.
    pub sun_azimuth_deg: Option<f64>,
    pub sun_elevation_deg: Option<f64>,
    pub sun_strength: f64,
    pub sun_rgb: [f64; 3],
    pub sky: f64,
    pub sky_rgb: [f64; 3],
    /// Light reflected from the ground onto downward-facing surfaces.
    pub bounce: f64,
    pub lamps: Vec<Lamp>,
    pub lamp_rgb: [f64; 3],
    pub exposure: f64,
    pub white_balance: [f64; 3],
    pub read_noise: f64,
    pub shot_noise: f64,
    pub low_light: bool,
    #[serde(skip)]
    sun_dir: Option<V3>,
}

impl Lighting {
    /// Daylight under a bridge at `month`.
    pub fn sun(seed: u64, month: u32) -> Self {
        let mut rng = Rng::new(&[seed, tag::LIGHT, u64::from(month)]);
        let az = rng.range(190.0, 350.0);
        let el = rng.range(15.0, 55.0);
        let strength = rng.range(1.6, 3.0);
        let warm = 1.0 - el / 90.0;
        let sky = rng.range(0.25, 0.45);
        let (a, e) = (f64::to_radians(az), f64::to_radians(el));
        let bounce = 0.3 * strength * e.sin() * 0.6 + 0.3 * sky;
        Self {
            sun_azimuth_deg: Some(az),
            sun_elevation_deg: Some(el),
            sun_strength: strength,
            sun_rgb: [1.0, 0.97 - 0.08 * warm, 0.93 - 0.2 * warm],
            sky,
            sky_rgb: [0.80, 0.90, 1.08],
            bounce,
            lamps: Vec::new(),
            lamp_rgb: [0.0; 3],
            // Metered on the shaded underside, as an inspection camera would be.
            exposure: rng.range(0.85, 1.15) * 0.45 / (bounce + 0.3 * sky),
            white_balance: [rng.range(0.92, 1.08), 1.0, rng.range(0.92, 1.08)],
            read_noise: 0.004,
            shot_noise: 0.008,
            low_light: false,
            sun_dir: Some(v3(e.cos() * a.cos(), e.cos() * a.sin(), e.sin())),
        }
    }

    /// Lamps in a tunnel at `month`; `low_light` dims them and raises noise.
    pub fn lamps(seed: u64, month: u32, positions: &[V3], low_light: bool) -> Self {
        let mut rng = Rng::new(&[seed, tag::LIGHT, u64::from(month)]);
        let power = rng.range(3.0, 4.0) * if low_light { 0.18 } else { 1.0 };
        let lamps = positions
            .iter()
            .enumerate()
            .filter(|(i, _)| !low_light || i % 2 == 0)
            .map(|(_, p)| Lamp {
                position: p.to_array(),
                power,
            })
            .collect();
        let warm = rng.range(0.0, 1.0);
        let ambient = 0.06 * power;
        Self {
            sun_azimuth_deg: None,
            sun_elevation_deg: None,
            sun_strength: 0.0,
            sun_rgb: [0.0; 3],
            sky: ambient,
            sky_rgb: [1.0, 0.97, 0.92],
            bounce: ambient,
            lamps,
            lamp_rgb: [1.0, 0.96 - 0.06 * warm, 0.90 - 0.15 * warm],
            exposure: rng.range(0.9, 1.1) * 0.9 / power.max(1e-3)
                * if low_light { 0.45 } else { 1.0 },
            white_balance: [rng.range(0.9, 1.05), 1.0, rng.range(0.95, 1.1)],
            read_noise: if low_light { 0.025 } else { 0.005 },
            shot_noise: if low_light { 0.04 } else { 0.01 },
            low_light,
            sun_dir: None,
        }
    }

    /// Linear radiance of a hit with albedo `albedo`; `shiny` adds a specular lobe
    /// (bare steel) seen from direction `view` (from the camera to the hit).
    pub fn shade(
        &self,
        world: &World,
        hit: &Hit,
        cavities: &[Cavity],
        albedo: [f64; 3],
        view: V3,
        shiny: bool,
    ) -> [f64; 3] {
        let n = hit.normal;
        let up = 0.5 + 0.5 * n.z;
        let mut irr: [f64; 3] = std::array::from_fn(|c| {
            self.sky * self.sky_rgb[c] * up + self.bounce * self.sky_rgb[c] * (1.0 - up)
        });
        let mut spec = [0.0; 3];
        let origin = hit.point + n * NUDGE;
        let mut add = |l: V3, dist: f64, e: f64, rgb: [f64; 3]| {
            let cos = n.dot(l);
            if cos <= 0.0 || e <= 0.0 || world.occluded(origin, l, dist, hit.kind, cavities) {
                return;
            }
            let s = if shiny {
                0.5 * n.dot((l - view).norm()).max(0.0).powi(40)
            } else {
                0.0
            };
            for c in 0..3 {
                irr[c] += e * cos * rgb[c];
                spec[c] += e * s * rgb[c];
            }
        };
        if let Some(l) = self.sun_dir {
            add(l, f64::INFINITY, self.sun_strength, self.sun_rgb);
        }
        for lamp in &self.lamps {
            let to = v3(lamp.position[0], lamp.position[1], lamp.position[2]) - hit.point;
            let d2 = to.dot(to);
            // Lamps beyond 9 m add under 2 % of a near lamp: skip their shadow rays.
            if d2 < 81.0 {
                add(
                    to.norm(),
                    d2.sqrt(),
                    lamp.power / d2.max(0.04),
                    self.lamp_rgb,
                );
            }
        }
        std::array::from_fn(|c| albedo[c] * irr[c] + spec[c])
    }

    /// Radiance where a ray leaves the scene.
    pub fn background(&self) -> [f64; 3] {
        std::array::from_fn(|c| 2.2 * self.sky * self.sky_rgb[c] + 0.2 * self.sun_strength)
    }

    /// Camera response: exposure, white balance, noise keyed by `key` (epoch,
    /// frame, pixel), highlight shoulder, sRGB 8-bit.
    pub fn develop(&self, radiance: [f64; 3], key: &[u64]) -> [u8; 3] {
        std::array::from_fn(|c| {
            let x = radiance[c] * self.exposure * self.white_balance[c];
            // Extended Reinhard with white point 2: linear below ~0.2, 2 → 1.
            let y = x * (1.0 + x / 4.0) / (1.0 + x);
            let h = hash(&[hash(key), tag::SENSOR, c as u64]);
            let noisy = y
                + self.read_noise * quick_gaussian(h)
                + self.shot_noise * y.max(0.0).sqrt() * quick_gaussian(mix64(h));
            (srgb(noisy.clamp(0.0, 1.0)) * 255.0).round() as u8
        })
    }
}

/// The sRGB transfer curve.
pub fn srgb(x: f64) -> f64 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}
