//! The GPU path against the CPU path on a small field: rendering, gradients,
//! Adam and a few training steps. Without a GPU these run on Mesa's lavapipe
//! (Debian `mesa-vulkan-drivers`, installed by tools/setup.sh); with no adapter
//! at all they fail, saying so.
#![cfg(feature = "gpu")]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use twinvault_compute::field::{
    Background, CHANNELS, GradBuf, Occupancy, Ray, RayOutput, RayScratch, RenderSettings,
    SparseAdam, VoxelField, render_ray,
};
use twinvault_compute::gpu::{AdamConfig, Gpu, GpuTrainer, Gradients, RayLoss, TrainRay};

const DIMS: [usize; 3] = [20, 18, 22];
const RAYS: usize = 192;
const LOSS: RayLoss = RayLoss {
    aux_weight: 0.7,
    sparsity: 1e-3,
    near_penalty: 1e-2,
    near_penalty_reach: 2.4,
};
const ADAM: AdamConfig = AdamConfig {
    lr_density: 0.5,
    lr_colour: 0.1,
    beta1: 0.9,
    beta2: 0.99,
};

fn gpu() -> Gpu {
    Gpu::new().unwrap_or_else(|e| panic!("the GPU checks need an adapter: {e}"))
}

/// A field of smooth random content over [-1, 1]³: a few density blobs (some
/// opaque enough to stop rays early) and colours varying across the box.
fn smooth_field(seed: u64) -> (VoxelField, Background) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let voxel = 2.0 / DIMS[0] as f64;
    let mut field = VoxelField::empty(DIMS, [-1.0, -0.9, -1.1], voxel, 1e-3);
    let blobs: Vec<([f32; 3], f32, f32)> = (0..6)
        .map(|_| {
            let c = [0; 3].map(|_| rng.gen_range(-0.5..0.5));
            (c, rng.gen_range(0.15..0.3), rng.gen_range(15.0..40.0))
        })
        .collect();
    let phase: [f32; 4] = [0; 4].map(|_| rng.gen_range(0.0..6.0));
    for z in 0..DIMS[2] {
        for y in 0..DIMS[1] {
            for x in 0..DIMS[0] {
                let p = field.centre(x, y, z);
                let mut density = 0.0;
                for (c, r, amp) in &blobs {
                    let d2: f32 = (0..3).map(|k| (p[k] - c[k]).powi(2)).sum();
                    density += amp * (-d2 / (r * r)).exp();
                }
                let o = field.voxel_index(x, y, z) * CHANNELS;
                field.grid.data[o] = density;
                for (c, ph) in phase.iter().enumerate() {
                    field.grid.data[o + 1 + c] =
                        1.5 * (2.0 * p[c % 3] + 1.3 * p[(c + 1) % 3] + ph).sin();
                }
            }
        }
    }
    let mut background = Background::new(32, 16);
    for v in &mut background.data {
        *v = rng.gen_range(-2.0..2.0);
    }
    (field, background)
}

fn settings(field: &VoxelField) -> RenderSettings {
    RenderSettings {
        step: 0.5 * field.voxel_size(),
        near: 0.2,
        min_transmittance: 1e-3,
    }
}

/// Rays from a sphere of radius 3 at points inside the box, a few turned away
/// so they see only the background, with their stratified offsets.
fn rays(seed: u64) -> (Vec<Ray>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut rays, mut offsets) = (Vec::new(), Vec::new());
    for i in 0..RAYS {
        let dir: [f32; 3] = [0; 3].map(|_| rng.gen_range(-1.0f32..1.0));
        let n = dir.iter().map(|d| d * d).sum::<f32>().sqrt();
        let origin = dir.map(|d| 3.0 * d / n);
        let aim = [0; 3].map(|_| rng.gen_range(-0.8f32..0.8));
        let mut d: [f32; 3] = [0, 1, 2].map(|k| aim[k] - origin[k]);
        if i % 16 == 0 {
            d = d.map(|x| -x);
        }
        let n = d.iter().map(|x| x * x).sum::<f32>().sqrt();
        rays.push(Ray {
            origin,
            dir: d.map(|x| x / n),
        });
        offsets.push(rng.gen_range(0.0..1.0));
    }
    (rays, offsets)
}

fn cpu_render(
    field: &VoxelField,
    background: &Background,
    occupancy: Option<&Occupancy>,
    rays: &[Ray],
    offsets: &[f32],
) -> Vec<RayOutput> {
    let s = settings(field);
    let mut scratch = RayScratch::default();
    rays.iter()
        .zip(offsets)
        .map(|(r, &o)| render_ray(field, background, occupancy, r, &s, o, &mut scratch))
        .collect()
}

/// Training rays whose targets are what `truth` renders.
fn targets_from(truth: &VoxelField, background: &Background, seed: u64) -> Vec<TrainRay> {
    let (rays, offsets) = rays(seed);
    let out = cpu_render(truth, background, None, &rays, &offsets);
    rays.iter()
        .zip(&offsets)
        .zip(&out)
        .map(|((ray, &offset), o)| TrainRay {
            ray: *ray,
            offset,
            rgb: o.rgb,
            aux: o.aux,
        })
        .collect()
}

/// The CPU stage's gradient of the batch's loss, as `GpuTrainer` computes it.
fn cpu_gradients(
    field: &VoxelField,
    background: &Background,
    occupancy: Option<&Occupancy>,
    batch: &[TrainRay],
) -> (GradBuf, f32) {
    let s = settings(field);
    let scale = 1.0 / batch.len() as f32;
    let mut grads = GradBuf::new(
        field.grid.voxel_count(),
        background.width * background.height,
    );
    let mut scratch = RayScratch::default();
    let mut loss = 0.0f64;
    for r in batch {
        loss += f64::from(LOSS.cpu_backward(
            field,
            background,
            occupancy,
            &s,
            r,
            scale,
            &mut scratch,
            &mut grads,
        ));
    }
    (grads, (loss / batch.len() as f64) as f32)
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn max_abs(a: &[f32]) -> f32 {
    a.iter().map(|x| x.abs()).fold(0.0, f32::max)
}

/// max |GPU − CPU| / max |CPU| over the parameters `pick` selects.
fn relative_error(gpu: &[f32], cpu: &[f32], pick: impl Fn(usize) -> bool) -> (f32, f32) {
    let idx: Vec<usize> = (0..cpu.len()).filter(|&i| pick(i)).collect();
    let g: Vec<f32> = idx.iter().map(|&i| gpu[i]).collect();
    let c: Vec<f32> = idx.iter().map(|&i| cpu[i]).collect();
    (max_abs_diff(&g, &c) / max_abs(&c), max_abs(&c))
}

fn trainer(gpu: &Gpu, field: &VoxelField, bg: &Background, occ: Option<&Occupancy>) -> GpuTrainer {
    GpuTrainer::new(gpu, field, bg, occ, &settings(field), LOSS, ADAM)
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn gpu_render_matches_the_cpu_render() {
    let gpu = gpu();
    eprintln!("adapter: {} ({})", gpu.adapter_name(), gpu.backend());
    let (field, background) = smooth_field(1);
    let s = settings(&field);
    let occupancy = Occupancy::from_field(&field, 2, s.step, 1e-2);
    assert!(
        occupancy.fraction() < 0.9,
        "skipping should matter: {}",
        occupancy.fraction()
    );
    let (rays, offsets) = rays(2);
    for occ in [None, Some(&occupancy)] {
        let cpu = cpu_render(&field, &background, occ, &rays, &offsets);
        let mut t = trainer(&gpu, &field, &background, occ);
        let out = t.render(&rays, &offsets).unwrap_or_else(|e| panic!("{e}"));
        let rgb: f32 = cpu
            .iter()
            .zip(&out)
            .flat_map(|(c, g)| (0..3).map(move |k| (c.rgb[k] - g.rgb[k]).abs()))
            .fold(0.0, f32::max);
        let diff = |f: fn(&RayOutput) -> f32| {
            cpu.iter()
                .zip(&out)
                .map(|(c, g)| (f(c) - f(g)).abs())
                .fold(0.0, f32::max)
        };
        let (aux, depth, opacity) = (diff(|o| o.aux), diff(|o| o.depth), diff(|o| o.opacity));
        let samples_differ = cpu
            .iter()
            .zip(&out)
            .filter(|(c, g)| c.samples != g.samples)
            .count();
        eprintln!(
            "render (occupancy {}): max |Δrgb| {rgb:.2e}, |Δaux| {aux:.2e}, |Δdepth| {depth:.2e} m, |Δopacity| {opacity:.2e}, rays with other sample counts {samples_differ}/{RAYS}",
            occ.is_some()
        );
        // The case exercises what matters: opaque rays stopped early, thin ones, misses.
        let opaque = cpu.iter().filter(|o| o.opacity > 0.99).count();
        let thin = cpu
            .iter()
            .filter(|o| o.opacity > 0.01 && o.opacity < 0.9)
            .count();
        let missed = cpu.iter().filter(|o| o.samples == 0).count();
        assert!(
            opaque > 10 && thin > 10 && missed > 5,
            "{opaque} opaque, {thin} thin, {missed} missed"
        );
        assert!(
            rgb <= 1e-4 && aux <= 1e-4 && opacity <= 1e-4,
            "{rgb} {aux} {opacity}"
        );
        assert!(depth <= 1e-3, "{depth}");
        assert!(samples_differ <= RAYS / 100, "{samples_differ}");
    }
}

#[test]
fn gpu_gradients_match_the_cpu_backward_pass() {
    let gpu = gpu();
    let (truth, background) = smooth_field(3);
    let (field, _) = smooth_field(4);
    let batch = targets_from(&truth, &background, 5);
    let occupancy = Occupancy::from_field(&field, 2, settings(&field).step, 1e-2);
    for occ in [None, Some(&occupancy)] {
        let (cpu, cpu_loss) = cpu_gradients(&field, &background, occ, &batch);
        let mut t = trainer(&gpu, &field, &background, occ);
        let loss = t.accumulate(&batch).unwrap_or_else(|e| panic!("{e}"));
        let g: Gradients = t.gradients().unwrap_or_else(|e| panic!("{e}"));
        let mut touched = cpu.touched().to_vec();
        touched.sort_unstable();
        let (density, d_max) = relative_error(&g.grid, &cpu.grid, |i| i % CHANNELS == 0);
        let (colour, c_max) = relative_error(&g.grid, &cpu.grid, |i| i % CHANNELS != 0);
        let (bg, b_max) = relative_error(&g.background, &cpu.background, |_| true);
        let loss_err = (loss.photometric - cpu_loss).abs() / cpu_loss;
        eprintln!(
            "gradients (occupancy {}): relative max error density {density:.2e} (of {d_max:.2e}), colour {colour:.2e} (of {c_max:.2e}), background {bg:.2e} (of {b_max:.2e}); loss {} vs {cpu_loss} ({loss_err:.1e}); touched {} vs {}",
            occ.is_some(),
            loss.photometric,
            g.touched.len(),
            touched.len()
        );
        assert!(d_max > 0.0 && c_max > 0.0 && b_max > 0.0);
        assert_eq!(g.touched, touched);
        assert!(density < 1e-3 && colour < 1e-3 && bg < 1e-3);
        assert!(loss_err < 1e-5, "{loss_err}");
    }
}

#[test]
fn gpu_adam_steps_match_sparse_adam() {
    let gpu = gpu();
    let (truth, background) = smooth_field(6);
    let (start, _) = smooth_field(7);
    let mut t = trainer(&gpu, &start, &background, None);
    let (mut cpu_field, mut cpu_bg) = (start.clone(), background.clone());
    let mut adam = SparseAdam::new(
        start.grid.data.len(),
        background.data.len(),
        ADAM.lr_density,
        ADAM.lr_colour,
    );
    for step in 0..3 {
        let batch = targets_from(&truth, &background, 10 + step);
        // The GPU's own gradients into both optimisers: this checks the step alone.
        t.accumulate(&batch).unwrap_or_else(|e| panic!("{e}"));
        let g = t.gradients().unwrap_or_else(|e| panic!("{e}"));
        t.apply();
        let grads = GradBuf::with_gradients(g.grid, g.background, &g.touched);
        adam.step(&mut cpu_field, &mut cpu_bg.data, &grads);
        let (gpu_field, gpu_bg) = t.download().unwrap_or_else(|e| panic!("{e}"));
        let field_diff = max_abs_diff(&gpu_field.grid.data, &cpu_field.grid.data);
        let bg_diff = max_abs_diff(&gpu_bg.data, &cpu_bg.data);
        let moved = max_abs_diff(&gpu_field.grid.data, &start.grid.data);
        eprintln!(
            "adam step {}: max |Δfield| {field_diff:.2e}, |Δbackground| {bg_diff:.2e} (largest change {moved:.2e})",
            step + 1
        );
        assert!(moved > 0.05, "the step should move the field: {moved}");
        assert!(
            field_diff <= 1e-5 && bg_diff <= 1e-5,
            "{field_diff} {bg_diff}"
        );
    }
}

#[test]
fn gpu_training_steps_match_the_cpu_steps_and_reduce_the_loss() {
    let gpu = gpu();
    let (truth, truth_bg) = smooth_field(8);
    // Adam turns any non-zero gradient into a step of about its learning rate:
    // a ray the start already renders exactly (a miss, were the backgrounds the
    // same) has a gradient of exactly 0 on one side and rounding on the other.
    let (_, background) = smooth_field(9);
    let start = VoxelField::empty(DIMS, truth.grid.origin, truth.grid.voxel_size, 0.05);
    let mut t = trainer(&gpu, &start, &background, None);
    let (mut cpu_field, mut cpu_bg) = (start.clone(), background.clone());
    let mut adam = SparseAdam::new(
        start.grid.data.len(),
        background.data.len(),
        ADAM.lr_density,
        ADAM.lr_colour,
    );
    let mut losses = Vec::new();
    for step in 0..40u64 {
        let batch = targets_from(&truth, &truth_bg, 100 + step);
        let loss = t.step(&batch).unwrap_or_else(|e| panic!("{e}"));
        losses.push(loss.photometric);
        if step < 3 {
            // Whole steps, each side with its own gradients, from the same start.
            let (grads, cpu_loss) = cpu_gradients(&cpu_field, &cpu_bg, None, &batch);
            adam.step(&mut cpu_field, &mut cpu_bg.data, &grads);
            let (gpu_field, gpu_bg) = t.download().unwrap_or_else(|e| panic!("{e}"));
            let field_diff = max_abs_diff(&gpu_field.grid.data, &cpu_field.grid.data);
            let bg_diff = max_abs_diff(&gpu_bg.data, &cpu_bg.data);
            let off = gpu_field
                .grid
                .data
                .iter()
                .zip(&cpu_field.grid.data)
                .chain(gpu_bg.data.iter().zip(&cpu_bg.data))
                .filter(|(g, c)| (*g - *c).abs() > 1e-4)
                .count();
            let params = gpu_field.grid.data.len() + gpu_bg.data.len();
            eprintln!(
                "training step {}: loss GPU {} CPU {cpu_loss}; max |Δfield| {field_diff:.2e}, |Δbackground| {bg_diff:.2e}; {off} of {params} parameters differ by more than 1e-4",
                step + 1,
                loss.photometric
            );
            assert!((loss.photometric - cpu_loss).abs() <= 1e-5 * cpu_loss);
            if step == 0 {
                assert!(
                    field_diff <= 1e-4 && bg_diff <= 1e-4,
                    "{field_diff} {bg_diff}"
                );
            }
            // Adam divides each gradient by its own running size, so one that is
            // small only by cancellation (below 1e-4 of the largest; the GPU takes
            // a ray's remainder as its total less a prefix, the CPU sums it from
            // the back) steps with its relative error: a handful of parameters
            // drift apart by up to a few 1e-3 from the second step on.
            assert!(off * 2000 <= params, "{off} of {params}");
            assert!(
                field_diff <= 1e-2 && bg_diff <= 1e-4,
                "{field_diff} {bg_diff}"
            );
        }
    }
    let (first, last) = (losses[0], losses[losses.len() - 1]);
    eprintln!(
        "training: loss {first:.4} -> {last:.4} over {} GPU steps",
        losses.len()
    );
    assert!(last < 0.5 * first, "{losses:?}");
}
