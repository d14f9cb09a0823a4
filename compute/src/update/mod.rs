//! The local incremental update of seed §3.3 (equation 18): the change masks
//! grown into a window, the field bricks the window's rays cross near the
//! surface made trainable, and only those re-fitted to the new epoch's rays
//! while the rest of the parent stays frozen, bit for bit, so the new field
//! tree shares every untouched brick with its parent.
//!
//! ```
//! use twinvault_compute::update::dilate;
//!
//! let mut mask = vec![false; 9 * 9];
//! mask[4 * 9 + 4] = true;
//! let window = dilate(&mask, 9, 9, 2);
//! assert_eq!(window.iter().filter(|v| **v).count(), 25);
//! ```

mod evidence;
mod window;

#[cfg(test)]
mod tests;

use std::sync::atomic::AtomicBool;

pub use evidence::{EvidenceConfig, ViewEvidence, gather_evidence};
pub use window::{
    WindowMatches, WindowRays, brick_voxels, carve_free_space, dilate, touched_bricks,
};

use crate::field::{
    RefineConfig, TrainError, TrainProgress, TrainView, TrainedField, refine_region,
};

/// How far the update reaches and how it fits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateConfig {
    /// The mask is grown by this many pixels into the local window.
    pub window_margin_px: usize,
    /// Bricks within this distance of a window ray's surface become trainable, metres.
    pub band_m: f32,
    /// Brick edge in voxels: the store's, so trainable bricks are the new objects.
    pub brick_size: usize,
    /// A match's ray is emptied up to this many voxels before its surface.
    pub carve_margin_voxels: f32,
    pub refine: RefineConfig,
}

impl Default for UpdateConfig {
    fn default() -> Self {
        Self {
            window_margin_px: 6,
            band_m: 0.15,
            brick_size: twinvault_store::bricks::DEFAULT_BRICK_SIZE,
            carve_margin_voxels: 0.75,
            refine: RefineConfig::default(),
        }
    }
}

/// One image of the new epoch as the update sees it.
#[derive(Clone, Debug)]
pub struct UpdateView {
    /// Its camera (refined), colours, auxiliary luminance and new-epoch depths.
    pub view: TrainView,
    /// Change mask, row-major.
    pub mask: Vec<bool>,
    /// Per pixel, distances along its ray where a surface is expected (the
    /// parent's rendered depth and the new epoch's own match, when there is one).
    pub surface: Vec<Vec<f32>>,
}

impl UpdateView {
    /// A view of the new epoch with its evidence: the change mask, the new
    /// matches as depth anchors, and both surfaces as where bricks may change.
    pub fn from_evidence(view: &TrainView, evidence: &ViewEvidence, min_opacity: f32) -> Self {
        let r = &evidence.rendered;
        let mut surface: Vec<Vec<f32>> = r
            .depth
            .iter()
            .zip(&r.opacity)
            .map(|(&d, &a)| {
                if a >= min_opacity {
                    vec![d]
                } else {
                    Vec::new()
                }
            })
            .collect();
        for m in &evidence.matches {
            surface[m.pixel].push(m.distance);
        }
        let mut view = view.clone();
        view.depth_prior = evidence
            .matches
            .iter()
            .map(|m| (m.pixel, m.distance))
            .collect();
        Self {
            view,
            mask: evidence.change.mask.clone(),
            surface,
        }
    }
}

/// The updated field and what the update touched.
#[derive(Clone, Debug)]
pub struct LocalUpdate {
    pub trained: TrainedField,
    /// Per brick of the field (x fastest): re-fitted or frozen.
    pub trainable_bricks: Vec<bool>,
    pub brick_counts: [usize; 3],
    pub brick_size: usize,
    /// Window pixels over every view: the rays the fit draws from.
    pub window_rays: usize,
    /// Optimiser iterations run (0 when nothing changed).
    pub iterations: usize,
    /// Trainable voxels emptied before the fit because a new match looks through them.
    pub carved_voxels: usize,
}

impl LocalUpdate {
    pub fn trainable_brick_count(&self) -> usize {
        self.trainable_bricks.iter().filter(|b| **b).count()
    }

    /// World boxes (min, max) of the trainable bricks: where fusion works.
    pub fn trainable_boxes(&self) -> Vec<[[f64; 3]; 2]> {
        let g = &self.trained.field.grid;
        let nb = self.brick_counts;
        let edge = g.voxel_size * self.brick_size as f64;
        let mut out = Vec::new();
        for (i, _) in self
            .trainable_bricks
            .iter()
            .enumerate()
            .filter(|(_, b)| **b)
        {
            let b = [i % nb[0], (i / nb[0]) % nb[1], i / (nb[0] * nb[1])];
            let lo: [f64; 3] = [0, 1, 2].map(|k| g.origin[k] + b[k] as f64 * edge);
            let hi: [f64; 3] = [0, 1, 2]
                .map(|k| (lo[k] + edge).min(g.origin[k] + g.dims[k] as f64 * g.voxel_size));
            out.push([lo, hi]);
        }
        out
    }
}

/// Re-fits `parent` where `views`' masks say the structure changed; with no
/// change anywhere it returns the parent untouched.
pub fn local_update(
    parent: &TrainedField,
    views: &[UpdateView],
    config: &UpdateConfig,
    cancel: Option<&AtomicBool>,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<LocalUpdate, TrainError> {
    let mut windows: Vec<Vec<bool>> = Vec::with_capacity(views.len());
    for (i, v) in views.iter().enumerate() {
        let c = &v.view.camera;
        let n = c.width * c.height;
        if v.mask.len() != n || v.surface.len() != n {
            return Err(TrainError::BadView(
                i,
                format!(
                    "{n} pixels but {} mask flags and {} surface lists",
                    v.mask.len(),
                    v.surface.len()
                ),
            ));
        }
        windows.push(dilate(&v.mask, c.width, c.height, config.window_margin_px));
    }
    let window_rays: usize = windows.iter().flatten().filter(|w| **w).count();
    let rays: Vec<WindowRays<'_>> = views
        .iter()
        .zip(&windows)
        .map(|(v, w)| WindowRays {
            camera: &v.view.camera,
            window: w,
            surface: &v.surface,
        })
        .collect();
    let (bricks, counts) = touched_bricks(&parent.field, &rays, config.band_m, config.brick_size);
    let unchanged = |trainable_bricks: Vec<bool>| LocalUpdate {
        trained: parent.clone(),
        trainable_bricks,
        brick_counts: counts,
        brick_size: config.brick_size,
        window_rays,
        iterations: 0,
        carved_voxels: 0,
    };
    if !bricks.iter().any(|b| *b) {
        return Ok(unchanged(bricks));
    }
    // Only window rays are drawn, and only the window's depths anchor the fit.
    let fit_views: Vec<TrainView> = views
        .iter()
        .zip(&windows)
        .filter(|(_, w)| w.iter().any(|p| *p))
        .map(|(v, w)| {
            let mut t = v.view.clone();
            t.sampling = w.iter().map(|&p| if p { 1.0 } else { 0.0 }).collect();
            t.depth_prior.retain(|&(p, _)| w[p]);
            t
        })
        .collect();
    let trainable = brick_voxels(parent.field.dims(), &bricks, config.brick_size);
    // The fit starts from the parent with the new epoch's free space carved.
    let mut start = parent.clone();
    let matched: Vec<_> = views
        .iter()
        .zip(&windows)
        .map(|(v, w)| WindowMatches {
            camera: &v.view.camera,
            window: w,
            matches: &v.view.depth_prior,
        })
        .collect();
    let carved_voxels = carve_free_space(
        &mut start.field,
        &matched,
        &trainable,
        parent.settings.near,
        config.carve_margin_voxels * parent.field.voxel_size(),
    );
    let trained = refine_region(
        &start,
        &fit_views,
        &trainable,
        &config.refine,
        cancel,
        progress,
    )?;
    Ok(LocalUpdate {
        trained,
        trainable_bricks: bricks,
        brick_counts: counts,
        brick_size: config.brick_size,
        window_rays,
        iterations: config.refine.stage.iterations,
        carved_voxels,
    })
}
