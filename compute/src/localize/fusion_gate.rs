//! Gated fusion of the two branches per pyramid level (seed equations 10–11):
//! `F_fused = g · F_spatial + (1 − g) · F_frequency`, g from global-average-pooled
//! statistics of both branches of the new image and of the render.
//!
//! No trained weights exist for `MLP^(l)` of equation 11, so it is replaced by a
//! fixed function of the same pooled inputs, compared between the new image and
//! the render: how far apart, as `|ln(new / render)|`, the pooled brightness
//! `GAP(I)` and the pooled local contrast `GAP(σ_local)` of each branch are. A
//! branch whose statistics disagree is the one the illumination change reached.
//! With `d_s` the spatial branch's brightness and contrast disagreements summed
//! and `d_f` the frequency branch's contrast disagreement (its brightness is
//! zero by construction), `g = sigmoid(bias + slope · (d_f − d_s))`. Under
//! stable illumination (`d_s ≈ d_f ≈ 0`) the positive bias favours the spatial
//! branch, as the seed describes; a gain, a gamma or low light moves the weight
//! to the frequency branch, whose standardised spectrum is gain-invariant.

use super::frequency::illumination_robust;
use super::spatial::{NormalisedLevel, Plane, contrast_normalise, pyramid, smooth};
use super::{Branch, LocalizeConfig};

/// The contrast-normalised pyramids of one image; a branch the configuration
/// does not use is left empty.
#[derive(Clone, Debug, PartialEq)]
pub struct BranchFeatures {
    pub spatial: Vec<NormalisedLevel>,
    pub frequency: Vec<NormalisedLevel>,
}

impl BranchFeatures {
    /// Both branches of a luminance plane, each `cfg.levels` deep.
    pub fn of(luminance: &Plane, cfg: &LocalizeConfig) -> Self {
        let levels = |base: Plane| -> Vec<NormalisedLevel> {
            pyramid(smooth(&base), cfg.levels)
                .iter()
                .map(|p| contrast_normalise(p, cfg.contrast_radius))
                .collect()
        };
        let spatial = match cfg.branch {
            Branch::Frequency => Vec::new(),
            Branch::Spatial | Branch::Fused => levels(luminance.clone()),
        };
        let frequency = match cfg.branch {
            Branch::Spatial => Vec::new(),
            Branch::Frequency | Branch::Fused => {
                levels(illumination_robust(luminance, cfg.patch, cfg.stride))
            }
        };
        Self { spatial, frequency }
    }
}

/// `g^(l)` per level for the new image's and the render's features: 1 for the
/// spatial branch alone, 0 for the frequency branch alone.
pub fn gates(new: &BranchFeatures, reference: &BranchFeatures, cfg: &LocalizeConfig) -> Vec<f32> {
    match cfg.branch {
        Branch::Spatial => vec![1.0; cfg.levels],
        Branch::Frequency => vec![0.0; cfg.levels],
        Branch::Fused => (0..cfg.levels)
            .map(|l| {
                let (new_s, ref_s) = (&new.spatial[l], &reference.spatial[l]);
                let d_spatial = log_ratio(new_s.mean, ref_s.mean)
                    + log_ratio(new_s.local_std.mean(), ref_s.local_std.mean());
                let d_frequency = log_ratio(
                    new.frequency[l].local_std.mean(),
                    reference.frequency[l].local_std.mean(),
                );
                let z = cfg.gate_bias + cfg.gate_slope * (d_frequency - d_spatial);
                1.0 / (1.0 + (-z).exp())
            })
            .collect(),
    }
}

/// `|ln(a / b)|` of two pooled statistics: 0 when they agree.
fn log_ratio(a: f64, b: f64) -> f32 {
    ((a.abs() + 1e-9) / (b.abs() + 1e-9)).ln().abs() as f32
}

/// Equation 10 per level with the gate `g[l]`.
pub fn fuse(features: &BranchFeatures, gates: &[f32]) -> Vec<Plane> {
    let levels = features.spatial.len().max(features.frequency.len());
    (0..levels)
        .map(
            |l| match (features.spatial.get(l), features.frequency.get(l)) {
                (Some(s), Some(f)) => {
                    let g = gates[l];
                    let data = s
                        .feature
                        .data
                        .iter()
                        .zip(&f.feature.data)
                        .map(|(&a, &b)| g * a + (1.0 - g) * b)
                        .collect();
                    Plane {
                        width: s.feature.width,
                        height: s.feature.height,
                        data,
                    }
                }
                (Some(only), None) | (None, Some(only)) => only.feature.clone(),
                (None, None) => unreachable!("levels counts the longer branch"),
            },
        )
        .collect()
}
