//! Surface albedo. Concrete is weakly textured on purpose: a few per cent of
//! multi-scale value noise, faint per-panel tints and thin formwork joints, all
//! evaluated in the face's `(u, v)` coordinates so a spot looks the same from every
//! view and in every epoch. Octaves finer than the pixel footprint fade out, and
//! joints are shaded by coverage, so distant views average rather than alias.

use super::cracks::line_coverage;
use super::geom::Material;
use super::rng::{hash, unit, value_noise};

/// Sum of noise octaves `(period m, amplitude)`, each faded as its period nears
/// the footprint `f`.
fn fbm(key: u64, u: f64, v: f64, f: f64, octaves: &[(f64, f64)]) -> f64 {
    octaves
        .iter()
        .enumerate()
        .map(|(i, &(period, amp))| {
            let fade = ((period / f - 2.0) / 4.0).clamp(0.0, 1.0);
            if fade == 0.0 {
                0.0
            } else {
                fade * amp * value_noise(key ^ ((i as u64 + 1) * 0x9e37), u / period, v / period)
            }
        })
        .sum()
}

/// Formwork panels: 1.2 m along `u`, 2.4 m along `v`, joints 5 mm wide.
const PANEL: [f64; 2] = [1.2, 2.4];
const JOINT: f64 = 0.005;

fn joint_coverage(u: f64, v: f64, f: f64) -> f64 {
    let d = |x: f64, p: f64| (x - p * (x / p).round()).abs();
    let cu = line_coverage(d(u, PANEL[0]), JOINT, f);
    let cv = line_coverage(d(v, PANEL[1]), JOINT, f);
    1.0 - (1.0 - cu) * (1.0 - cv)
}

/// Albedo of an intact surface of `material` at `(u, v)`; `key` identifies the
/// face so neighbouring faces do not share a pattern.
pub fn albedo(material: Material, key: u64, u: f64, v: f64, f: f64) -> [f64; 3] {
    match material {
        Material::Concrete => {
            let panel = hash(&[
                key,
                (u / PANEL[0]).floor() as i64 as u64,
                (v / PANEL[1]).floor() as i64 as u64,
            ]);
            let tint = 1.0 + 0.03 * (unit(panel) * 2.0 - 1.0);
            let n = fbm(
                key,
                u,
                v,
                f,
                &[(2.0, 0.05), (0.5, 0.035), (0.12, 0.02), (0.03, 0.012)],
            );
            let k = tint * (1.0 + n) * (1.0 - 0.3 * joint_coverage(u, v, f));
            [0.56 * k, 0.55 * k, 0.52 * k]
        }
        Material::Ground => {
            let n = fbm(
                key,
                u,
                v,
                f,
                &[(3.0, 0.15), (0.6, 0.1), (0.1, 0.08), (0.025, 0.06)],
            );
            // Mostly grass, with patches of bare gravel.
            let gravel =
                (fbm(key ^ 0x77, u, v, f, &[(4.0, 1.0), (1.0, 0.4)]) * 1.5).clamp(0.0, 1.0);
            let k = 1.0 + n;
            [
                (0.15 + 0.15 * gravel) * k,
                (0.21 + 0.08 * gravel) * k,
                (0.10 + 0.13 * gravel) * k,
            ]
        }
        Material::Steel => {
            let k = 1.0 + fbm(key, u, v, f, &[(0.3, 0.04)]);
            [0.46 * k, 0.47 * k, 0.48 * k]
        }
        Material::Cable => [0.05, 0.05, 0.055],
    }
}

/// Albedo of freshly broken concrete inside a spall: lighter, with coarse
/// aggregate showing.
pub fn broken_concrete(key: u64, u: f64, v: f64, f: f64) -> [f64; 3] {
    let k = 1.0 + fbm(key ^ 0xb0, u, v, f, &[(0.04, 0.12), (0.012, 0.1)]);
    [0.63 * k, 0.59 * k, 0.53 * k]
}

/// Albedo of corroded reinforcing steel.
pub fn rusty_steel(key: u64, u: f64, v: f64, f: f64) -> [f64; 3] {
    let k = 1.0 + fbm(key ^ 0x5e, u, v, f, &[(0.01, 0.25)]);
    [0.20 * k, 0.11 * k, 0.06 * k]
}

/// Albedo at the bottom of a crack: the gap is in its own shadow.
pub const CRACK_ALBEDO: [f64; 3] = [0.05, 0.045, 0.04];
