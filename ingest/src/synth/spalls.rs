//! Spalls: spherical-cap cavities cut into a box face (real geometry, 30–80 mm
//! deep) that appear at a scheduled epoch, widen and deepen over six months,
//! and expose the bars behind them once they are deeper than the concrete cover.

use super::defects::Appear;
use super::geom::{Cavity, Cyl, Part, tangent_axes};
use super::math::V3;
use super::rng::{Rng, tag};

/// A spall on a box face; `bars_along_u` orients the reinforcement behind it.
#[derive(Clone, Debug)]
pub struct SpallSpec {
    pub id: u16,
    pub rebar_id: u16,
    pub part: usize,
    pub face: u8,
    pub centre: [f64; 2],
    pub bars_along_u: bool,
    pub appear: Appear,
}

#[derive(Clone, Debug)]
pub struct SpallPlan {
    pub spec: SpallSpec,
    pub month0: Option<u32>,
    pub radius0: f64,
    pub radius_max: f64,
    pub depth0: f64,
    pub depth_max: f64,
    /// Months from appearance to full size.
    pub growth_months: f64,
    pub cover: f64,
    pub bar_r: f64,
    pub bar_offsets: Vec<f64>,
}

/// Draws a spall's size, depth, cover and bar layout from `seed`.
pub fn plan_spall(seed: u64, epochs: &[u32], s: &SpallSpec) -> SpallPlan {
    let mut rng = Rng::new(&[seed, tag::SPALL, u64::from(s.id)]);
    let radius0 = rng.range(0.08, 0.11);
    let shift = rng.range(-0.015, 0.015);
    SpallPlan {
        spec: s.clone(),
        month0: s.appear.month(epochs),
        radius0,
        radius_max: radius0 + rng.range(0.03, 0.05),
        depth0: rng.range(0.030, 0.040),
        depth_max: rng.range(0.060, 0.080),
        growth_months: 6.0,
        cover: rng.range(0.042, 0.050),
        bar_r: 0.008,
        bar_offsets: vec![-0.06 + shift, 0.06 + shift],
    }
}

/// A spall as it is at one epoch, with the cavity the ray caster enters.
#[derive(Clone, Debug)]
pub struct SpallState {
    pub plan: usize,
    pub radius: f64,
    pub depth: f64,
    pub cavity: Cavity,
}

impl SpallState {
    /// Exposed length of each bar: where the cap is deeper than the cover.
    pub fn exposed_lengths(&self, plan: &SpallPlan) -> Vec<f64> {
        let r = self.cavity.sphere_r;
        let k = r - self.depth + plan.cover;
        let rho2 = r * r - k * k;
        plan.bar_offsets
            .iter()
            .map(|o| {
                if self.depth > plan.cover {
                    2.0 * (rho2 - o * o).max(0.0).sqrt()
                } else {
                    0.0
                }
            })
            .collect()
    }
}

pub fn spall_cavity(part: &Part, p: &SpallPlan, radius: f64, depth: f64) -> Cavity {
    let face = p.spec.face;
    let centre = part.face_point(face, p.spec.centre[0], p.spec.centre[1]);
    let normal = part.face_normal(face);
    let sphere_r = (radius * radius + depth * depth) / (2.0 * depth);
    let (k, _) = super::geom::box_face(face);
    let (iu, iv) = tangent_axes(k);
    let (along, across) = if p.spec.bars_along_u {
        (iu, iv)
    } else {
        (iv, iu)
    };
    let bars = p
        .bar_offsets
        .iter()
        .map(|&o| {
            let c: V3 = centre - normal * (p.cover + p.bar_r) + V3::unit(across) * o;
            let (a, b) = tangent_axes(along);
            let half = p.radius_max + 0.05;
            Cyl {
                axis: along,
                c: [c.get(a), c.get(b)],
                r: p.bar_r,
                lo: c.get(along) - half,
                hi: c.get(along) + half,
            }
        })
        .collect();
    Cavity {
        part: p.spec.part,
        face,
        centre,
        normal,
        radius,
        sphere_c: centre + normal * (sphere_r - depth),
        sphere_r,
        bars,
    }
}
