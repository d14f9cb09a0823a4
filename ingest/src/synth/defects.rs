//! Defects and how they evolve (cracks in `cracks`, spalls and their rebar in
//! `spalls`): when each appears relative to the epoch list, and the state of
//! all of them at a month. Instance ids are fixed per scene, so the same
//! physical defect keeps its id in every epoch.

use serde::{Deserialize, Serialize};

use super::cracks::{CrackPlan, CrackSpec, CrackState, crack_state, plan_crack};
use super::geom::{Cavity, Part};
use super::spalls::{SpallPlan, SpallSpec, SpallState, plan_spall, spall_cavity};

/// A defect's class as written to `defects.json`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DefectClass {
    Crack,
    Spalling,
    ExposedRebar,
}

/// Where a defect is first present, relative to the configured epoch list, so
/// that any list of two or more epochs shows an appearance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Appear {
    /// Present from the first epoch.
    First,
    /// Appears at the second epoch.
    Second,
    /// Appears at epoch `len / 2` (month 6 of 0, 3, 6, 12).
    Middle,
}

impl Appear {
    pub fn month(self, epochs: &[u32]) -> Option<u32> {
        match self {
            Appear::First => epochs.first().copied(),
            Appear::Second => epochs.get(1).copied(),
            Appear::Middle if epochs.len() >= 2 => epochs.get(epochs.len() / 2).copied(),
            Appear::Middle => None,
        }
    }
}

/// All plans of a scene: fixed for a seed and an epoch list.
#[derive(Clone, Debug, Default)]
pub struct Plans {
    pub cracks: Vec<CrackPlan>,
    pub spalls: Vec<SpallPlan>,
}

/// The defects present at one epoch.
#[derive(Clone, Debug, Default)]
pub struct EpochDefects {
    pub month: u32,
    pub cracks: Vec<CrackState>,
    pub spalls: Vec<SpallState>,
    /// `spalls[i].cavity`, contiguous for the ray caster.
    pub cavities: Vec<Cavity>,
}

impl Plans {
    /// Draws every defect's shape and growth law from `seed`.
    pub fn new(seed: u64, epochs: &[u32], cracks: &[CrackSpec], spalls: &[SpallSpec]) -> Self {
        let cracks = cracks.iter().map(|s| plan_crack(seed, epochs, s)).collect();
        let spalls = spalls.iter().map(|s| plan_spall(seed, epochs, s)).collect();
        Plans { cracks, spalls }
    }

    /// The state of every defect present at `month`.
    pub fn at(&self, parts: &[Part], month: u32) -> EpochDefects {
        let mut out = EpochDefects {
            month,
            ..Default::default()
        };
        for p in &self.cracks {
            let Some(m0) = p.month0.filter(|&m0| m0 <= month) else {
                continue;
            };
            let dt = f64::from(month - m0);
            out.cracks.push(crack_state(
                p,
                p.length0 + p.length_rate * dt,
                // Past 3 mm a crack is a structural failure, not an ageing defect.
                (p.width0 + p.width_rate * dt).min(0.003),
            ));
        }
        for (i, p) in self.spalls.iter().enumerate() {
            let Some(m0) = p.month0.filter(|&m0| m0 <= month) else {
                continue;
            };
            let g = (f64::from(month - m0) / p.growth_months).min(1.0);
            let radius = p.radius0 + (p.radius_max - p.radius0) * g;
            let depth = p.depth0 + (p.depth_max - p.depth0) * g;
            let cavity = spall_cavity(&parts[p.spec.part], p, radius, depth);
            out.cavities.push(cavity.clone());
            out.spalls.push(SpallState {
                plan: i,
                radius,
                depth,
                cavity,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::cracks::line_coverage;
    use crate::synth::geom::{Material, cuboid};

    #[test]
    fn cracks_grow_and_spalls_appear_on_schedule() {
        let parts = vec![cuboid(
            "wall",
            [0.0, 0.0, 0.0],
            [4.0, 0.3, 3.0],
            Material::Concrete,
        )];
        let epochs = [0, 3, 6, 12];
        let crack = CrackSpec {
            id: 1,
            part: 0,
            face: 2,
            start: [0.5, 1.0],
            heading: 0.3,
            bounds: [[0.0, 3.0], [0.0, 4.0]],
            appear: Appear::First,
        };
        let spall = SpallSpec {
            id: 2,
            rebar_id: 3,
            part: 0,
            face: 2,
            centre: [1.5, 2.0],
            bars_along_u: false,
            appear: Appear::Middle,
        };
        let plans = Plans::new(9, &epochs, &[crack], &[spall]);
        let states: Vec<_> = epochs.iter().map(|&m| plans.at(&parts, m)).collect();
        for w in states.windows(2) {
            assert!(w[1].cracks[0].length > w[0].cracks[0].length);
            assert!(w[1].cracks[0].width_max > w[0].cracks[0].width_max);
        }
        assert!(states[0].spalls.is_empty() && states[1].spalls.is_empty());
        let last = &states[3].spalls[0];
        assert!((0.06..=0.08).contains(&last.depth));
        assert!(
            last.exposed_lengths(&plans.spalls[0])
                .iter()
                .all(|&l| l > 0.05)
        );
        assert!(
            states[2].spalls[0]
                .exposed_lengths(&plans.spalls[0])
                .iter()
                .all(|&l| l == 0.0)
        );
        // A crack a tenth of the footprint wide, centred on the pixel, covers a tenth.
        assert!((line_coverage(0.0, 0.1, 1.0) - 0.1).abs() < 1e-12);
        assert_eq!(line_coverage(0.8, 0.1, 1.0), 0.0);
    }
}
