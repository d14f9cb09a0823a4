//! Training the field on posed images: seed equation 8, the sum of L_rgb,
//! γ_plane·L_plane, γ_line·L_line and γ_sparse·‖σ‖₁, coarse to fine, rays drawn
//! from the equation-4 distribution, both cores through rayon.

use std::sync::atomic::AtomicBool;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::background::Background;
use super::camera::PinholeCamera;
use super::grid::VoxelField;
use super::occupancy::Occupancy;
use super::priors::GeometryPriors;
use super::render::RenderSettings;
use super::stage::Stage;
use crate::freq::RaySampler;

/// One training image: its camera, its colours, the auxiliary luminance the
/// geometry is also fitted to, and the weight of each pixel as a ray.
#[derive(Clone, Debug)]
pub struct TrainView {
    pub camera: PinholeCamera,
    /// Row-major RGB in [0, 1].
    pub rgb: Vec<[f32; 3]>,
    /// Row-major, in [0, 1]: the frequency-enhanced (or equalised) luminance.
    pub aux: Vec<f32>,
    /// Row-major ray-sampling weights (saliency, or all equal).
    pub sampling: Vec<f32>,
    /// Stereo matches: (pixel, distance along its ray, metres).
    pub depth_prior: Vec<(usize, f32)>,
}

/// One stage of coarse-to-fine training.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageConfig {
    pub voxel_size: f64,
    pub iterations: usize,
    pub rays_per_batch: usize,
    pub lr_density: f32,
    pub lr_colour: f32,
}

/// Everything training depends on; the same config and views give the same field.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainConfig {
    /// World box reconstructed, metres: (min corner, max corner).
    pub bounds: [[f64; 3]; 2],
    pub coarse: StageConfig,
    pub fine: StageConfig,
    /// Weight of the auxiliary-luminance term inside L_rgb.
    pub aux_weight: f32,
    /// γ_plane of equation 8 (0 switches the plane prior off).
    pub gamma_plane: f32,
    /// γ_line of equation 8 (0 switches the line prior off).
    pub gamma_line: f32,
    /// γ_sparse of equation 8: the ‖σ‖₁ weight per sample.
    pub gamma_sparse: f32,
    /// Total-variation weight on the touched voxels' density (per metre).
    pub tv_density: f32,
    /// Total-variation weight on the touched voxels' raw colours (RGB and
    /// the auxiliary luminance; 0 switches it off).
    pub tv_colour: f32,
    /// Weight of Mip-NeRF 360's distortion loss on every ray, distances in
    /// metres (see `RayGradient::distortion`; 0 switches it off).
    pub gamma_distortion: f32,
    /// Weight of the density penalty on samples within `near_penalty_reach`
    /// metres of the camera (0 switches it off).
    pub near_penalty: f32,
    pub near_penalty_reach: f32,
    /// Weight of the depth smoothness of `patches_per_batch` rendered pixel
    /// patches of `patch_size²` pixels (see `smooth`; 0 switches it off); a
    /// term falls by a factor e per `patch_edge_sigma` of luminance change
    /// across it (an image edge may be a depth edge).
    pub patch_smoothness: f32,
    pub patches_per_batch: usize,
    pub patch_size: usize,
    pub patch_edge_sigma: f32,
    /// Weight of the same smoothness on `virtual_patches_per_batch` patches
    /// seen from virtual cameras between two training views that look the
    /// same way, forward axes within 60° (RegNeRF's unobserved viewpoints;
    /// their edges from the rendered luminance): fog that every training
    /// view sees through shows there (0 switches it off).
    pub virtual_patch_smoothness: f32,
    pub virtual_patches_per_batch: usize,
    /// Rays with a stereo depth added to every batch.
    pub depth_rays_per_batch: usize,
    /// Weight of (rendered depth − stereo depth)² on those rays.
    pub depth_weight: f32,
    /// Weight of the light stopped more than `front_margin` metres before the
    /// stereo depth: the free space in front of a matched surface.
    pub free_space_weight: f32,
    pub front_margin: f32,
    /// Weight of the light a stereo ray does not stop within about
    /// `surface_sigma` metres of its depth (see `RayGradient::surface`; 0
    /// switches it off).
    pub surface_weight: f32,
    pub surface_sigma: f32,
    /// Lattice step, pixels, of the stereo depths (for the plane fits).
    pub depth_lattice: usize,
    /// Matter is fitted only where this many views (or all, when fewer) see it.
    pub min_covisible_views: usize,
    /// Opacity of one voxel of the initial field.
    pub alpha_init: f32,
    /// The colour every direction of the background starts at (`None`: mid
    /// grey). Images composited on a known colour (Blender's white) give it
    /// here, or directions no training view saw stay grey in novel views.
    pub background_init: Option<[f32; 3]>,
    /// The background stays at `background_init`: for images composited on
    /// a known colour, where a learned background paints the object's own
    /// colours into the directions seen past it.
    pub background_fixed: bool,
    /// With a fixed background, weight of opacity² on the rays whose pixel is
    /// that background's colour (every channel within
    /// `background_match`): they saw nothing, so the field must be empty
    /// along them, which carves the space around the object as a visual
    /// hull does (0 switches it off).
    pub background_carve: f32,
    pub background_match: f32,
    pub near: f32,
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            bounds: [[-1.0; 3], [1.0; 3]],
            coarse: StageConfig {
                voxel_size: 0.2,
                // 400 + 600 over 600 + 900 on the full-size 5-view scenes: F1@10cm
                // 0.159 -> 0.158 (bridge), 0.427 -> 0.421 (tunnel), PSNR within
                // 0.05 dB, in two thirds of the time (the 120 s goal).
                iterations: 400,
                rays_per_batch: 4096,
                // Opaque at 0.2 m takes about 30 raw units above the initial
                // shift: at 0.1 a voxel needs 300 steps, more than the
                // quick budget gives, and the fit settles in fog.
                lr_density: 0.5,
                lr_colour: 0.1,
            },
            // 0.15 over 0.1 on the quick 5-view scenes: F1@10cm 0.069 -> 0.091
            // (bridge), 0.161 -> 0.206 (tunnel), in about half the time.
            fine: StageConfig {
                voxel_size: 0.15,
                iterations: 600,
                rays_per_batch: 4096,
                lr_density: 0.4,
                lr_colour: 0.08,
            },
            aux_weight: 1.0,
            gamma_plane: 0.02,
            gamma_line: 0.02,
            gamma_sparse: 1e-4,
            tv_density: 1e-6,
            // Off: full-size 5 views at 0.3, the bridge gains (F1@10cm 0.204 ->
            // 0.231, PSNR 18.93 -> 19.05 dB) but the tunnel's textured lining
            // loses (F1 0.479 -> 0.456, PSNR 29.64 -> 26.56 dB); coarse stage
            // only, still -0.8 dB there. The real lego (8 views) gains: 16.84 ->
            // 18.10 dB. `bench reconstruct --methods full,colour-tv` shows both.
            tv_colour: 0.0,
            // Best F1 and depth of 0.001, 0.01, 0.03 and 0.1 on the quick bridge.
            gamma_distortion: 0.03,
            near_penalty: 1e-2,
            near_penalty_reach: 1.0,
            // Quick 5-view bridge: held-out PSNR +0.6 to +1.6 dB per view at 1
            // (F1 unchanged); 10 over-smooths (F1 0.097 -> 0.054).
            patch_smoothness: 1.0,
            patches_per_batch: 64,
            patch_size: 4,
            patch_edge_sigma: 0.05,
            // Full-size 5-view bridge: held-out PSNR 18.25 -> 18.93 dB at 1 (F1
            // 0.206 -> 0.204). Pairing any two views, which on the bridge are
            // the same pairs, seeds 0/1/2 gave 18.25/18.39/18.32 ->
            // 18.92/18.83/18.77; weights 3 and 10 no better; nearest views
            // only, no gain.
            virtual_patch_smoothness: 1.0,
            virtual_patches_per_batch: 64,
            depth_rays_per_batch: 1024,
            // 0.05 and 0.5 before the stereo matched the raw photographs; full-size
            // 5-view bridge now: F1@10cm 0.125 -> 0.130, PSNR unchanged.
            depth_weight: 0.5,
            free_space_weight: 1.0,
            front_margin: 0.15,
            // Off: full-size 5 views at 1, tunnel F1@10cm 0.479 -> 0.505,
            // held-out PSNR 29.64 -> 30.04 dB, depth error 5.6 -> 3.9 %; bridge
            // F1 0.204 -> 0.203, PSNR 18.93 -> 19.40 dB (at 3 the tunnel is no
            // better: 0.507, 30.09 dB); but the demo's quick twin then
            // registers 1 of 4 images of its later epochs, too few to update.
            surface_weight: 0.0,
            surface_sigma: 0.15,
            depth_lattice: 4,
            // Quick 5-view bridge: F1@10cm 0.091 -> 0.099, held-out PSNR +0.4 dB
            // per view, half the time (fewer blocks sampled).
            min_covisible_views: 2,
            alpha_init: 1e-4,
            background_init: None,
            background_fixed: false,
            // Full-size lego, 8 views: validation PSNR 15.19 -> 16.77 dB at 1.
            background_carve: 1.0,
            background_match: 0.02,
            near: 0.2,
            seed: 0,
        }
    }
}

/// Reported every few iterations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainProgress {
    /// "coarse" or "fine".
    pub stage: &'static str,
    pub iteration: usize,
    pub iterations: usize,
    /// Mean squared RGB error of the last batch.
    pub mse: f32,
}

/// What training produced.
#[derive(Clone, Debug)]
pub struct TrainedField {
    pub field: VoxelField,
    pub background: Background,
    pub settings: RenderSettings,
    /// Mean squared RGB error of the last batch of each stage.
    pub final_mse: f32,
    /// Plane and line prior points used by the fine stage.
    pub plane_points: usize,
    pub line_points: usize,
    /// Share of the fine grid's blocks the coarse stage left for rays to sample.
    pub occupied_fraction: f64,
}

/// Errors training can meet; the caller names the epoch.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TrainError {
    #[error("no training view")]
    NoViews,
    #[error("view {0}: {1}")]
    BadView(usize, String),
    #[error("bounds {0:?} are empty or not finite")]
    BadBounds([[f64; 3]; 2]),
    #[error("no training ray crosses the reconstruction bounds: the cameras do not see them")]
    NoRayHitsBounds,
    #[error("training diverged: the field holds non-finite values")]
    NonFinite,
    #[error("training was cancelled")]
    Cancelled,
}

/// Trains a field on `views`, coarse then fine; `cancel`, once set, stops it
/// before the next iteration with [`TrainError::Cancelled`].
pub fn train(
    views: &[TrainView],
    config: &TrainConfig,
    cancel: Option<&AtomicBool>,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<TrainedField, TrainError> {
    check_inputs(views, config)?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let pool = RayPool::new(views);
    let [lo, hi] = config.bounds;
    let c = config.coarse.voxel_size;
    let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / c).ceil() as usize).max(2));
    let mut field = VoxelField::empty(dims, lo, c, config.alpha_init);
    let mut background = match config.background_init {
        Some(rgb) => Background::uniform(32, 16, rgb),
        None => Background::new(32, 16),
    };
    let mut stage = pool.stage(views, config, cancel, None);
    let coarse_settings = settings_for(&field, config);
    if !any_ray_hits(views, &field, &coarse_settings) {
        return Err(TrainError::NoRayHitsBounds);
    }
    let cameras: Vec<PinholeCamera> = views.iter().map(|v| v.camera).collect();
    let min_views = config.min_covisible_views.min(views.len());
    let near = f64::from(config.near);
    let coarse_visible = Occupancy::covisible(&field, &cameras, 2, min_views, near);
    let mse_coarse = stage.run(
        "coarse",
        &config.coarse,
        &mut field,
        &mut background,
        Some(&coarse_visible),
        None,
        &mut rng,
        progress,
    )?;

    let has_stereo = views.iter().any(|v| !v.depth_prior.is_empty());
    let priors = if !(config.gamma_plane > 0.0 || config.gamma_line > 0.0) {
        GeometryPriors::default()
    } else if has_stereo {
        // Matched points are better evidence than the coarse field's guess.
        GeometryPriors::from_depth_priors(
            views,
            config.depth_lattice,
            3.0 * config.coarse.voxel_size as f32,
        )
    } else {
        GeometryPriors::from_coarse(&field, &background, views, &coarse_settings)
    };
    let mut fine = field.resample(config.fine.voxel_size);
    let fine_settings = settings_for(&fine, config);
    let mut occupancy = Occupancy::from_field(&fine, 4, fine.voxel_size(), 1e-4);
    occupancy.intersect(&Occupancy::covisible(&fine, &cameras, 4, min_views, near));
    let mse_fine = stage.run(
        "fine",
        &config.fine,
        &mut fine,
        &mut background,
        Some(&occupancy),
        Some(&priors),
        &mut rng,
        progress,
    )?;
    if fine
        .grid
        .data
        .iter()
        .chain(&background.data)
        .any(|v| !v.is_finite())
    {
        return Err(TrainError::NonFinite);
    }
    Ok(TrainedField {
        field: fine,
        background,
        settings: fine_settings,
        final_mse: if config.fine.iterations > 0 {
            mse_fine
        } else {
            mse_coarse
        },
        plane_points: priors.plane.len(),
        line_points: priors.line.len(),
        occupied_fraction: occupancy.fraction(),
    })
}

/// Every pixel of every view as one ray index, with its sampling weight, and
/// the pixels with a stereo depth.
pub(super) struct RayPool {
    sampler: RaySampler,
    offsets: Vec<usize>,
    depth_rays: Vec<(usize, f32)>,
}

impl RayPool {
    pub fn new(views: &[TrainView]) -> Self {
        let weights: Vec<f32> = views
            .iter()
            .flat_map(|v| v.sampling.iter().copied())
            .collect();
        let offsets: Vec<usize> = views
            .iter()
            .scan(0, |acc, v| {
                let o = *acc;
                *acc += v.rgb.len();
                Some(o)
            })
            .collect();
        let depth_rays = views
            .iter()
            .zip(&offsets)
            .flat_map(|(v, &o)| v.depth_prior.iter().map(move |&(p, t)| (o + p, t)))
            .collect();
        Self {
            sampler: RaySampler::new(&weights),
            offsets,
            depth_rays,
        }
    }

    pub fn stage<'a>(
        &'a self,
        views: &'a [TrainView],
        config: &'a TrainConfig,
        cancel: Option<&'a AtomicBool>,
        trainable: Option<&'a [bool]>,
    ) -> Stage<'a> {
        Stage {
            views,
            sampler: &self.sampler,
            offsets: &self.offsets,
            config,
            depth_rays: &self.depth_rays,
            cancel,
            trainable,
        }
    }
}

/// Half-voxel steps, as DVGO and Plenoxels march.
pub fn settings_for(field: &VoxelField, config: &TrainConfig) -> RenderSettings {
    RenderSettings {
        step: 0.5 * field.voxel_size(),
        near: config.near,
        min_transmittance: 1e-3,
    }
}

pub(super) fn check_inputs(views: &[TrainView], config: &TrainConfig) -> Result<(), TrainError> {
    if views.is_empty() {
        return Err(TrainError::NoViews);
    }
    let [lo, hi] = config.bounds;
    if (0..3).any(|k| !(lo[k].is_finite() && hi[k].is_finite() && hi[k] > lo[k])) {
        return Err(TrainError::BadBounds(config.bounds));
    }
    for (i, v) in views.iter().enumerate() {
        let n = v.camera.width * v.camera.height;
        if n == 0 || v.rgb.len() != n || v.aux.len() != n || v.sampling.len() != n {
            return Err(TrainError::BadView(
                i,
                format!(
                    "{n} pixels but {} colours, {} aux, {} weights",
                    v.rgb.len(),
                    v.aux.len(),
                    v.sampling.len()
                ),
            ));
        }
        if v.rgb
            .iter()
            .flatten()
            .chain(&v.aux)
            .chain(&v.sampling)
            .any(|x| !x.is_finite())
        {
            return Err(TrainError::BadView(i, "holds non-finite values".into()));
        }
        if v.sampling.iter().all(|w| *w <= 0.0) {
            return Err(TrainError::BadView(
                i,
                "every sampling weight is zero".into(),
            ));
        }
    }
    Ok(())
}

/// Whether some pixel ray of some view (on a coarse lattice) meets the box.
fn any_ray_hits(views: &[TrainView], field: &VoxelField, settings: &RenderSettings) -> bool {
    views.iter().any(|v| {
        let c = &v.camera;
        (0..c.height).step_by(4).any(|j| {
            (0..c.width).step_by(4).any(|i| {
                let r = c.ray(i, j);
                field
                    .ray_box(r.origin, r.dir)
                    .is_some_and(|(a, b)| b > a.max(settings.near))
            })
        })
    })
}
