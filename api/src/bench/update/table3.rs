//! The seed's Table 3 shape: local updates confined to 5, 15 and 30 % of each
//! image of one epoch, against a full retrain on the same epoch: iterations,
//! wall time, peak memory, PSNR on the epoch's held-out views and bytes of new
//! bricks.

use std::time::Instant;

use serde::Serialize;
use twinvault_compute::field::TrainedField;
use twinvault_compute::freq::ImageF32;
use twinvault_compute::metrics::psnr;
use twinvault_compute::reconstruct::{InputView, prepare_views, reconstruct, render_view};
use twinvault_compute::update::{EvidenceConfig, UpdateView, gather_evidence, local_update};
use twinvault_store::bricks::cut_bricks;

use super::data::EpochData;
use super::{evidence_only, twin_options, update_options};
use crate::bench::{peak_mb, reset_peak};

/// Shares of each image the local window covers.
pub const RATIOS: [f64; 3] = [0.05, 0.15, 0.30];
/// The design's example brick edge: the 5 % row runs again in it, beside
/// the edge fields are stored in.
pub const DESIGN_BRICK: usize = 16;

#[derive(Debug, Serialize)]
pub struct Table3Row {
    pub ratio: f64,
    /// Brick edge, voxels, of the trainable bricks and of the byte count.
    pub brick_size: usize,
    pub iterations: usize,
    pub seconds: f64,
    pub time_ratio: f64,
    pub peak_mb: f64,
    /// On the epoch's held-out frames (every third).
    pub psnr_db: f64,
    pub full_psnr_db: f64,
    pub delta_psnr_db: f64,
    /// The same after each render's colours are fitted to its photo.
    pub psnr_colour_matched_db: f64,
    pub full_psnr_colour_matched_db: f64,
    pub delta_psnr_colour_matched_db: f64,
    pub full_iterations: usize,
    pub full_seconds: f64,
    pub full_peak_mb: f64,
    pub new_bytes: usize,
    pub field_bytes: usize,
    pub new_bytes_ratio: f64,
}

#[derive(Clone, Copy, Debug)]
pub struct NewBytes {
    pub new: usize,
    pub total: usize,
}

impl NewBytes {
    pub fn ratio(self) -> f64 {
        self.new as f64 / self.total.max(1) as f64
    }
}

/// Bytes of the `brick_size`³ bricks that differ between two fields of one geometry.
pub fn new_bytes(parent: &TrainedField, child: &TrainedField, brick_size: usize) -> NewBytes {
    let a = cut_bricks(&parent.field.grid, brick_size);
    let b = cut_bricks(&child.field.grid, brick_size);
    NewBytes {
        new: a
            .iter()
            .zip(&b)
            .filter(|(x, y)| x != y)
            .map(|(_, y)| y.values_f32_le.len())
            .sum(),
        total: b.iter().map(|y| y.values_f32_le.len()).sum(),
    }
}

/// Mean PSNR over `views`, raw and after a per-image, per-channel affine
/// colour fit of the render to the photo: the epochs' sun and exposure differ,
/// and a twin re-fitted in a window keeps its first epoch's colours elsewhere.
fn mean_psnr(t: &TrainedField, views: &[InputView]) -> (f64, f64) {
    let (mut raw, mut matched) = (0.0, 0.0);
    for v in views {
        let r = render_view(t, &v.camera).image;
        raw += psnr(&r, &v.image).min(100.0);
        matched += psnr(&colour_matched(&r, &v.image), &v.image).min(100.0);
    }
    let n = views.len().max(1) as f64;
    (raw / n, matched / n)
}

/// `render` with each channel mapped by the least-squares `a·x + b` onto `photo`.
fn colour_matched(render: &ImageF32, photo: &ImageF32) -> ImageF32 {
    let mut out = render.clone();
    let ch = render.channels;
    for c in 0..ch {
        let xs = render.data.iter().skip(c).step_by(ch);
        let ys = photo.data.iter().skip(c).step_by(ch);
        let (mut sx, mut sy, mut sxx, mut sxy, mut n) = (0f64, 0f64, 0f64, 0f64, 0f64);
        for (&x, &y) in xs.zip(ys) {
            let (x, y) = (f64::from(x), f64::from(y));
            (sx, sy, sxx, sxy, n) = (sx + x, sy + y, sxx + x * x, sxy + x * y, n + 1.0);
        }
        let var = sxx - sx * sx / n;
        let a = if var > 1e-12 {
            (sxy - sx * sy / n) / var
        } else {
            1.0
        };
        let b = (sy - a * sx) / n;
        for v in out.data.iter_mut().skip(c).step_by(ch) {
            *v = (a * f64::from(*v) + b).clamp(0.0, 1.0) as f32;
        }
    }
    out
}

/// A centred rectangle of `ratio` of a `w × h` image, the image's aspect.
fn centred_window(w: usize, h: usize, ratio: f64) -> Vec<bool> {
    let s = ratio.sqrt();
    let (ww, hh) = (
        (w as f64 * s).round() as usize,
        (h as f64 * s).round() as usize,
    );
    let (x0, y0) = ((w - ww) / 2, (h - hh) / 2);
    (0..w * h)
        .map(|p| {
            let (x, y) = (p % w, p / w);
            (x0..x0 + ww).contains(&x) && (y0..y0 + hh).contains(&y)
        })
        .collect()
}

pub fn table3(
    parent: &TrainedField,
    epoch: &EpochData,
    roi: [[f64; 3]; 2],
    quick: bool,
) -> anyhow::Result<Vec<Table3Row>> {
    let options = twin_options(roi, quick);
    // Every third frame is held out: both fits are scored on views neither saw.
    let pick = |held: bool| -> Vec<InputView> {
        let views = epoch.views.iter().enumerate();
        views
            .filter(|(i, _)| (i % 3 == 2) == held)
            .map(|(_, v)| v.clone())
            .collect()
    };
    let (held_out, train) = (pick(true), pick(false));
    reset_peak();
    let start = Instant::now();
    let full = reconstruct(&train, &options, None, &mut |_| {})?.trained;
    let full_seconds = start.elapsed().as_secs_f64();
    let full_peak_mb = peak_mb();
    let full_iterations = options.train.coarse.iterations + options.train.fine.iterations;
    let (full_psnr_db, full_matched_db) = mean_psnr(&full, &held_out);
    let views = prepare_views(&train, &evidence_only());
    let cfg = EvidenceConfig::default();
    let evidence = gather_evidence(parent, &views, &cfg);
    let mut rows = Vec::new();
    let stored = update_options(quick, parent).brick_size;
    let cases = RATIOS.iter().map(|&r| (r, stored));
    for (ratio, brick_size) in cases.chain([(RATIOS[0], DESIGN_BRICK)]) {
        let update_views: Vec<UpdateView> = views
            .iter()
            .zip(&evidence)
            .map(|(v, e)| {
                let mut u = UpdateView::from_evidence(v, e, cfg.min_opacity);
                u.mask = centred_window(v.camera.width, v.camera.height, ratio);
                u
            })
            .collect();
        let mut update = update_options(quick, parent);
        update.brick_size = brick_size;
        // The window is the rectangle itself, so its share of the rays is `ratio`.
        update.window_margin_px = 0;
        reset_peak();
        let start = Instant::now();
        let fit = local_update(parent, &update_views, &update, None, &mut |_| {})?;
        let seconds = start.elapsed().as_secs_f64();
        let peak = peak_mb();
        let (psnr_db, matched_db) = mean_psnr(&fit.trained, &held_out);
        let bytes = new_bytes(parent, &fit.trained, brick_size);
        rows.push(Table3Row {
            ratio,
            brick_size,
            iterations: fit.iterations,
            seconds,
            time_ratio: seconds / full_seconds.max(1e-9),
            peak_mb: peak,
            psnr_db,
            full_psnr_db,
            delta_psnr_db: psnr_db - full_psnr_db,
            psnr_colour_matched_db: matched_db,
            full_psnr_colour_matched_db: full_matched_db,
            delta_psnr_colour_matched_db: matched_db - full_matched_db,
            full_iterations,
            full_seconds,
            full_peak_mb,
            new_bytes: bytes.new,
            field_bytes: bytes.total,
            new_bytes_ratio: bytes.ratio(),
        });
    }
    Ok(rows)
}
