//! Volume rendering of seed equation 5 in its discrete form, with early ray
//! termination and empty-space skipping, and its exact backward pass.
//!
//! With αᵢ = 1 − exp(−σᵢδ), Tᵢ = Πⱼ₍ⱼ₍ᵢ₎ (1 − αⱼ) and wᵢ = Tᵢαᵢ, a ray's value is
//! C = Σ wᵢ vᵢ + T_N · background. Its derivative is
//! ∂C/∂σᵢ = δ · (Tᵢ(1 − αᵢ)vᵢ − Sᵢ), Sᵢ the part of C after sample i, which needs
//! no division and so stays finite when a sample is opaque.

use super::background::{BG_CHANNELS, Background, BgTaps};
use super::camera::Ray;
use super::grad::GradBuf;
use super::grid::{AUX, CHANNELS, Corners, DENSITY, VoxelField, sigmoid};
use super::occupancy::Occupancy;

/// Values composited along a ray: RGB, auxiliary luminance and depth.
const VALUES: usize = 5;

/// How rays are marched.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Distance between samples, metres (about half a voxel).
    pub step: f32,
    /// Nothing closer to the camera than this is sampled, metres.
    pub near: f32,
    /// A ray stops once less than this much light gets through.
    pub min_transmittance: f32,
}

/// One sample kept for the backward pass.
#[derive(Clone, Copy, Debug)]
struct SampleRecord {
    t: f32,
    corners: Corners,
    colour: [f32; 4],
    raw_density: f32,
    alpha: f32,
    transmittance: f32,
}

/// What a ray rendered.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RayOutput {
    pub rgb: [f32; 3],
    pub aux: f32,
    /// Expected termination distance, metres (the exit distance for what
    /// reaches the background).
    pub depth: f32,
    /// 1 − the light that reaches the background.
    pub opacity: f32,
    /// Samples taken (for the cost of a pass).
    pub samples: u32,
}

/// Loss gradients with respect to a ray's outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RayGradient {
    pub rgb: [f32; 3],
    pub aux: f32,
    pub depth: f32,
    /// ∂L/∂σ added at every sample: the ‖σ‖₁ term of equation 8.
    pub sparsity: f32,
    /// ∂L/∂σ added at samples nearer the camera than `near_penalty_reach`:
    /// FreeNeRF's occlusion regulariser against fog in front of the cameras.
    pub near_penalty: f32,
    pub near_penalty_reach: f32,
    /// ∂L/∂(light stopped before `front_cutoff` metres): penalises matter in
    /// front of a known surface.
    pub front: f32,
    pub front_cutoff: f32,
    /// ∂L/∂opacity: the share of the light the ray stops before the background.
    pub opacity: f32,
    /// Weight of Mip-NeRF 360's distortion loss, Σᵢⱼ wᵢwⱼ|tᵢ − tⱼ| + ⅓Σ wᵢ²δ:
    /// it gathers a ray's weight into one short interval, a surface, where a
    /// textureless wall would otherwise be fitted by fog spread along the ray.
    pub distortion: f32,
    /// Weight of the light not stopped near a known surface at `surface_t`
    /// metres: Σ wᵢ(1 − exp(−(tᵢ − t)²/2s²)) plus what reaches the background,
    /// s = `surface_sigma`. Unlike the squared error of the expected depth,
    /// which fog before and behind the surface can meet, only an opaque
    /// surface at t makes it small.
    pub surface: f32,
    pub surface_t: f32,
    pub surface_sigma: f32,
}

/// Per-thread storage reused between rays.
#[derive(Debug, Default)]
pub struct RayScratch {
    samples: Vec<SampleRecord>,
    background: Option<(BgTaps, [f32; BG_CHANNELS], f32, f32)>,
    /// The last ray's sample spacing, metres.
    step: f32,
}

impl RayScratch {
    /// The last ray's median depth, metres: where half of its light has been
    /// stopped, the box exit when less than half is. Unlike the expected depth
    /// this is not pulled toward the exit by the light that gets through, so
    /// a pixel 60 % opaque still lands on its surface. Within the sample
    /// where half is passed it is interpolated, the sample standing for the
    /// step around it at one density (as its opacity does): the sample's own
    /// distance would be up to half a step behind a wall, and on a lattice.
    pub fn median_depth(&self) -> f32 {
        let Some((_, _, _, t_far)) = self.background else {
            return 0.0;
        };
        let Some(s) = self
            .samples
            .iter()
            .find(|s| s.transmittance * (1.0 - s.alpha) <= 0.5)
        else {
            return t_far;
        };
        // σδ of the sample; the light falls from T to ½ after ln(2T)/σ metres.
        let optical = -(-s.alpha).ln_1p();
        let into = if optical.is_finite() && optical > 0.0 {
            ((2.0 * s.transmittance).ln() / optical).clamp(0.0, 1.0)
        } else {
            0.0
        };
        s.t + self.step * (into - 0.5)
    }
}

/// Samples less opaque than this are skipped.
const MIN_ALPHA: f32 = 1e-6;

/// A raw density below which a sample's opacity over `step` is surely under
/// [`MIN_ALPHA`] (a factor e below the exact cut, against rounding).
fn negligible_raw_density(field: &VoxelField, step: f32) -> f32 {
    let sigma = -(1.0 - f64::from(MIN_ALPHA)).ln() / f64::from(step);
    (sigma.exp_m1().ln() - 1.0) as f32 - field.density_shift
}

/// Voxels per side of the blocks [`visible_matter`] marks.
const RENDER_BLOCK: usize = 4;

/// The blocks where a render of `field` marched with `settings` may meet
/// light-stopping matter. Elsewhere every sample is below the density
/// [`render_ray`] skips anyway, so a render that steps over the rest gives
/// the same image, faster by the share of the box that is empty.
pub fn visible_matter(field: &VoxelField, settings: &RenderSettings) -> Occupancy {
    Occupancy::from_raw_density(
        field,
        RENDER_BLOCK,
        negligible_raw_density(field, settings.step),
    )
}

/// Renders one ray; `offset` in [0, 1) shifts the samples (stratified jitter).
pub fn render_ray(
    field: &VoxelField,
    background: &Background,
    occupancy: Option<&Occupancy>,
    ray: &Ray,
    settings: &RenderSettings,
    offset: f32,
    scratch: &mut RayScratch,
) -> RayOutput {
    march_ray::<true>(field, background, occupancy, ray, settings, offset, scratch)
}

/// [`render_ray`] when `COLOUR`; without colours otherwise (`rgb` and `aux`
/// are 0; depth, opacity and [`RayScratch::median_depth`] are the same), for
/// a view whose colours come from elsewhere, at a third of the exponentials
/// and a sixth of the voxel reads per sample. Not for [`backward_ray`].
pub fn march_ray<const COLOUR: bool>(
    field: &VoxelField,
    background: &Background,
    occupancy: Option<&Occupancy>,
    ray: &Ray,
    settings: &RenderSettings,
    offset: f32,
    scratch: &mut RayScratch,
) -> RayOutput {
    scratch.samples.clear();
    scratch.step = settings.step;
    let mut out = RayOutput::default();
    let mut transmittance = 1.0f32;
    let mut acc = [0f32; VALUES];
    let (t_enter, t_exit) = field
        .ray_box(ray.origin, ray.dir)
        .map_or((0.0, 0.0), |(a, b)| (a.max(settings.near), b));
    let raw_cut = negligible_raw_density(field, settings.step);
    // Sample k sits at first + k · step, counted rather than summed so that a
    // jump over an empty block lands on the very samples a march would take.
    let first = t_enter + offset * settings.step;
    let mut k = 0u32;
    while transmittance > settings.min_transmittance {
        let ts = first + k as f32 * settings.step;
        if ts >= t_exit {
            break;
        }
        let p = point(ray, ts);
        k += 1;
        if let Some(run) = occupancy.and_then(|o| o.empty_run(p, ray.dir)) {
            // The rest of an empty block at once.
            k = k.saturating_add((run / settings.step) as u32);
            continue;
        }
        let Some(corners) = field.corners(p) else {
            continue;
        };
        out.samples += 1;
        // Most samples of an occupied block are empty: their density decides
        // that before the colours are read and any exp or log is taken.
        let density = field.interpolate_density(&corners);
        if density < raw_cut {
            continue;
        }
        let sigma = field.sigma(density);
        let alpha = 1.0 - (-sigma * settings.step).exp();
        if alpha < MIN_ALPHA {
            continue;
        }
        let colour = if COLOUR {
            let raw = field.interpolate(&corners);
            [
                sigmoid(raw[1]),
                sigmoid(raw[2]),
                sigmoid(raw[3]),
                sigmoid(raw[AUX]),
            ]
        } else {
            [0.0; 4]
        };
        let w = transmittance * alpha;
        for c in 0..4 {
            acc[c] += w * colour[c];
        }
        acc[4] += w * ts;
        scratch.samples.push(SampleRecord {
            t: ts,
            corners,
            colour,
            raw_density: density,
            alpha,
            transmittance,
        });
        transmittance *= 1.0 - alpha;
    }
    let taps = background.taps(ray.dir);
    let bg = if COLOUR {
        background.colour(&taps)
    } else {
        [0.0; BG_CHANNELS]
    };
    let t_far = t_exit.max(t_enter);
    for c in 0..4 {
        acc[c] += transmittance * bg[c];
    }
    acc[4] += transmittance * t_far;
    scratch.background = Some((taps, bg, transmittance, t_far));
    out.rgb = [acc[0], acc[1], acc[2]];
    out.aux = acc[3];
    out.depth = acc[4];
    out.opacity = 1.0 - transmittance;
    out
}

/// Adds the gradient of the last ray `render_ray` drew with `scratch` to `grads`.
pub fn backward_ray(
    field: &VoxelField,
    settings: &RenderSettings,
    scratch: &RayScratch,
    grad: &RayGradient,
    grads: &mut GradBuf,
) {
    let g = [grad.rgb[0], grad.rgb[1], grad.rgb[2], grad.aux, grad.depth];
    let (taps, bg, t_final, t_far) = scratch.background.expect("render_ray ran first");
    // The background's share of the ray and its own gradient.
    let mut suffix = [0f32; VALUES];
    for c in 0..4 {
        suffix[c] = t_final * bg[c];
        let d = g[c] * t_final * bg[c] * (1.0 - bg[c]);
        grads.add_background(&taps, c, d);
    }
    suffix[4] = t_final * t_far;
    let delta = settings.step;
    let distortion = distortion_values(scratch, delta, grad.distortion);
    let mut distortion_suffix = 0f32;
    // The free-space term's value is 1 per sample before the cutoff, 0 after
    // and 0 for the background, so its suffix starts at zero.
    let mut front_suffix = 0f32;
    // Opacity composites 1 per sample and 0 for the background.
    let mut opacity_suffix = 0f32;
    // What reaches the background counts fully as missing the surface.
    let mut surface_suffix = t_final;
    for (k, s) in scratch.samples.iter().enumerate().rev() {
        let values = [s.colour[0], s.colour[1], s.colour[2], s.colour[3], s.t];
        let keep = s.transmittance * (1.0 - s.alpha);
        let mut d_sigma = grad.sparsity;
        if s.t < grad.near_penalty_reach {
            d_sigma += grad.near_penalty;
        }
        let in_front = if s.t < grad.front_cutoff { 1.0 } else { 0.0 };
        if grad.front != 0.0 {
            d_sigma += delta * grad.front * (keep * in_front - front_suffix);
        }
        if grad.opacity != 0.0 {
            d_sigma += delta * grad.opacity * (keep - opacity_suffix);
        }
        if grad.surface != 0.0 {
            let miss = surface_miss(s.t, grad.surface_t, grad.surface_sigma);
            d_sigma += delta * grad.surface * (keep * miss - surface_suffix);
            surface_suffix += s.transmittance * s.alpha * miss;
        }
        for c in 0..VALUES {
            d_sigma += delta * g[c] * (keep * values[c] - suffix[c]);
        }
        let w = s.transmittance * s.alpha;
        if let Some(d) = distortion.as_ref().and_then(|d| d.get(k)) {
            d_sigma += delta * grad.distortion * (keep * d - distortion_suffix);
            distortion_suffix += w * d;
        }
        let mut d_raw = [0f32; CHANNELS];
        d_raw[DENSITY] = d_sigma * sigmoid(s.raw_density + field.density_shift);
        for c in 0..4 {
            d_raw[1 + c] = g[c] * w * s.colour[c] * (1.0 - s.colour[c]);
            suffix[c] += w * values[c];
        }
        suffix[4] += w * s.t;
        front_suffix += w * in_front;
        opacity_suffix += w;
        grads.add_corners(&s.corners, &d_raw);
    }
}

/// The distortion loss of the last ray `render_ray` drew with `scratch`.
#[cfg(test)]
pub(super) fn distortion_loss(scratch: &RayScratch, delta: f32) -> f32 {
    let s = &scratch.samples;
    let w: Vec<f32> = s.iter().map(|s| s.transmittance * s.alpha).collect();
    let mut l = 0.0;
    for i in 0..s.len() {
        for j in 0..s.len() {
            l += w[i] * w[j] * (s[i].t - s[j].t).abs();
        }
        l += w[i] * w[i] * delta / 3.0;
    }
    l
}

/// The surface loss of the last ray `render_ray` drew with `scratch` (see
/// `RayGradient::surface`, weight 1).
#[cfg(test)]
pub(super) fn surface_loss(scratch: &RayScratch, t: f32, sigma: f32) -> f32 {
    let (_, _, t_final, _) = scratch.background.expect("render_ray ran first");
    let missed: f32 = scratch
        .samples
        .iter()
        .map(|s| s.transmittance * s.alpha * surface_miss(s.t, t, sigma))
        .sum();
    missed + t_final
}

/// How far a sample at `t` misses a surface at `surface_t`: 0 on it, toward 1
/// beyond a few `sigma`.
fn surface_miss(t: f32, surface_t: f32, sigma: f32) -> f32 {
    let d = (t - surface_t) / sigma;
    1.0 - (-0.5 * d * d).exp()
}

/// ∂L_dist/∂wᵢ per sample (`None` when the loss is off): the distortion loss
/// is a function of the weights, so its σ gradient is that of compositing
/// these values, which the backward loop already does for colours.
fn distortion_values(scratch: &RayScratch, delta: f32, weight: f32) -> Option<Vec<f32>> {
    if weight == 0.0 {
        return None;
    }
    let w: Vec<f32> = scratch
        .samples
        .iter()
        .map(|s| s.transmittance * s.alpha)
        .collect();
    let (total_w, total_wt) = scratch
        .samples
        .iter()
        .zip(&w)
        .fold((0f32, 0f32), |(a, b), (s, &wi)| (a + wi, b + wi * s.t));
    let (mut before_w, mut before_wt) = (0f32, 0f32);
    let mut out = Vec::with_capacity(w.len());
    for (s, &wi) in scratch.samples.iter().zip(&w) {
        let (after_w, after_wt) = (total_w - before_w - wi, total_wt - before_wt - wi * s.t);
        // Σⱼ wⱼ|tᵢ − tⱼ| from prefix and suffix sums.
        let spread = s.t * before_w - before_wt + after_wt - s.t * after_w;
        out.push(2.0 * spread + 2.0 / 3.0 * wi * delta);
        before_w += wi;
        before_wt += wi * s.t;
    }
    Some(out)
}

pub fn point(ray: &Ray, t: f32) -> [f32; 3] {
    [
        ray.origin[0] + t * ray.dir[0],
        ray.origin[1] + t * ray.dir[1],
        ray.origin[2] + t * ray.dir[2],
    ]
}
