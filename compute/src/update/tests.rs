//! The local update on an analytic wall whose middle was pushed back 20 cm and
//! darkened: the dent is fitted, and everything outside the trainable bricks
//! keeps its parent's bits.

use super::*;
use crate::field::{
    Background, CHANNELS, DENSITY, PinholeCamera, StageConfig, TrainConfig, VoxelField,
    settings_for,
};
use crate::metrics::psnr;
use crate::reconstruct::{RenderedView, render_view};

const BRICK: usize = 8;

/// A wall facing −z with a checker texture; inside the dent's square the
/// face sits `dent` metres further back and is darker.
fn wall(dent: f32) -> TrainedField {
    let mut field = VoxelField::empty([40, 40, 24], [0.0, 0.0, 0.0], 0.1, 1e-4);
    let logit = |c: f32| (c / (1.0 - c)).ln();
    for z in 0..24 {
        for y in 0..40 {
            for x in 0..40 {
                let p = field.centre(x, y, z);
                let in_dent = (1.6..2.4).contains(&p[0]) && (1.6..2.4).contains(&p[1]);
                let face = if in_dent { 1.5 + dent } else { 1.5 };
                let solid = p[2] >= face && p[2] <= face + 0.4;
                // The dent's broken face is darker, with a finer texture.
                let cell = if in_dent && dent > 0.0 { 0.1 } else { 0.3 };
                let checker = ((p[0] / cell).floor() + (p[1] / cell).floor()) as i32 % 2 == 0;
                let grey = match (in_dent && dent > 0.0, checker) {
                    (true, true) => 0.3,
                    (true, false) => 0.1,
                    (false, true) => 0.8,
                    (false, false) => 0.35,
                };
                let o = field.voxel_index(x, y, z) * CHANNELS;
                // σ ≈ 50 per metre inside: opaque within a voxel.
                field.grid.data[o + DENSITY] = if solid { 57.0 } else { -8.0 };
                for c in 1..CHANNELS {
                    field.grid.data[o + c] = logit(grey);
                }
            }
        }
    }
    let settings = settings_for(&field, &TrainConfig::default());
    TrainedField {
        field,
        background: Background::new(8, 4),
        settings,
        final_mse: 0.0,
        plane_points: 0,
        line_points: 0,
        occupied_fraction: 1.0,
    }
}

fn camera(x: f64) -> PinholeCamera {
    PinholeCamera {
        fx: 60.0,
        fy: 60.0,
        cx: 32.0,
        cy: 24.0,
        width: 64,
        height: 48,
        c2w: [
            [1.0, 0.0, 0.0, x],
            [0.0, 1.0, 0.0, 2.0],
            [0.0, 0.0, 1.0, -1.5],
            [0.0, 0.0, 0.0, 1.0],
        ],
    }
}

fn update_view(parent: &RenderedView, truth: &RenderedView, cam: PinholeCamera) -> UpdateView {
    let rgb: Vec<[f32; 3]> = truth
        .image
        .data
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    let mask = parent
        .depth
        .iter()
        .zip(&truth.depth)
        .map(|(a, b)| (a - b).abs() > 0.05)
        .collect();
    let surface = parent
        .depth
        .iter()
        .zip(&truth.depth)
        .map(|(&a, &b)| vec![a, b])
        .collect();
    UpdateView {
        view: TrainView {
            camera: cam,
            aux: truth.image.luminance(),
            sampling: vec![1.0; rgb.len()],
            rgb,
            // The new epoch's own matches, as plane-sweep stereo gives them.
            depth_prior: (0..truth.depth.len())
                .filter(|p| p % 4 == 0 && (p / 64) % 4 == 0)
                .map(|p| (p, truth.depth[p]))
                .collect(),
        },
        mask,
        surface,
    }
}

fn config() -> UpdateConfig {
    UpdateConfig {
        window_margin_px: 2,
        band_m: 0.3,
        brick_size: BRICK,
        carve_margin_voxels: 0.75,
        refine: RefineConfig {
            stage: StageConfig {
                voxel_size: 0.1,
                iterations: 150,
                rays_per_batch: 1024,
                lr_density: 0.1,
                lr_colour: 0.1,
            },
            ..RefineConfig::default()
        },
    }
}

fn window_psnr(a: &RenderedView, b: &RenderedView, window: &[bool]) -> f64 {
    let mse: f64 = window
        .iter()
        .enumerate()
        .filter(|(_, w)| **w)
        .map(|(i, _)| {
            (0..3)
                .map(|c| f64::from(a.image.data[i * 3 + c] - b.image.data[i * 3 + c]).powi(2))
                .sum::<f64>()
                / 3.0
        })
        .sum::<f64>()
        / window.iter().filter(|w| **w).count().max(1) as f64;
    -10.0 * mse.max(1e-12).log10()
}

#[test]
fn the_dent_is_refitted_and_the_rest_keeps_its_bits() {
    let parent = wall(0.0);
    let truth = wall(0.2);
    let cams = [camera(1.6), camera(2.0), camera(2.4)];
    let views: Vec<UpdateView> = cams
        .iter()
        .map(|c| update_view(&render_view(&parent, c), &render_view(&truth, c), *c))
        .collect();
    assert!(
        views.iter().all(|v| v.mask.iter().any(|m| *m)),
        "every view sees the dent"
    );

    let up = local_update(&parent, &views, &config(), None, &mut |_| {}).unwrap();
    let total = up.trainable_bricks.len();
    let trainable = up.trainable_brick_count();
    eprintln!(
        "trainable bricks {trainable} of {total}, window rays {}, carved voxels {}",
        up.window_rays, up.carved_voxels
    );
    assert!(
        trainable > 0 && trainable * 4 < total,
        "{trainable} of {total}"
    );

    let keep = brick_voxels(parent.field.dims(), &up.trainable_bricks, BRICK);
    let frozen_same = keep.iter().enumerate().filter(|(_, k)| !**k).all(|(v, _)| {
        let o = v * CHANNELS;
        up.trained.field.grid.data[o..o + CHANNELS] == parent.field.grid.data[o..o + CHANNELS]
    });
    assert!(frozen_same, "a frozen voxel changed");
    assert_eq!(up.trained.background, parent.background);

    let cam = camera(2.0);
    let (before, after, goal) = (
        render_view(&parent, &cam),
        render_view(&up.trained, &cam),
        render_view(&truth, &cam),
    );
    let window = &views[1].mask;
    let (p0, p1) = (
        window_psnr(&before, &goal, window),
        window_psnr(&after, &goal, window),
    );
    let centre = 24 * 64 + 32;
    eprintln!(
        "window PSNR {p0:.1} → {p1:.1} dB; centre depth {:.3} → {:.3} (truth {:.3}); whole {:.1} dB",
        before.depth[centre],
        after.depth[centre],
        goal.depth[centre],
        psnr(&after.image, &goal.image)
    );
    assert!(p1 > p0 + 6.0, "window PSNR {p0:.1} → {p1:.1} dB");
    assert!((after.depth[centre] - goal.depth[centre]).abs() < 0.06);
}

#[test]
fn no_change_returns_the_parent_and_trains_nothing() {
    let parent = wall(0.0);
    let cam = camera(2.0);
    let r = render_view(&parent, &cam);
    let v = update_view(&r, &r, cam);
    let up = local_update(&parent, &[v], &config(), None, &mut |_| {}).unwrap();
    assert_eq!(up.iterations, 0);
    assert_eq!(up.trainable_brick_count(), 0);
    assert_eq!(up.trained.field, parent.field);
}

#[test]
fn dilation_grows_a_square_window_and_stops_at_the_border() {
    let (w, h) = (7, 5);
    let mut mask = vec![false; w * h];
    mask[0] = true;
    let out = dilate(&mask, w, h, 1);
    let set: Vec<usize> = (0..w * h).filter(|&i| out[i]).collect();
    assert_eq!(set, vec![0, 1, w, w + 1]);
}
