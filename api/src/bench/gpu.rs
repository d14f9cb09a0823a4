//! `twinvault bench gpu`: the field's render and training step on the GPU
//! (compute's `gpu` feature) against the CPU path (rayon, every core) on the
//! same field and rays, medians of repeated runs, with their agreement.

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde_json::json;

use twinvault_compute::field::{
    Background, CHANNELS, GradBuf, Occupancy, Ray, RayOutput, RayScratch, RenderSettings,
    SparseAdam, TrainConfig, VoxelField, render_ray,
};
use twinvault_compute::gpu::{AdamConfig, Gpu, GpuTrainer, RayLoss, TrainRay};

use super::median;
use crate::output::Output;

/// The fine stage's learning rates and loss weights, as training uses them.
fn fine_stage() -> (f32, f32, RayLoss) {
    let t = TrainConfig::default();
    let loss = RayLoss {
        aux_weight: t.aux_weight,
        sparsity: t.gamma_sparse,
        near_penalty: t.near_penalty,
        near_penalty_reach: t.near_penalty_reach,
    };
    (t.fine.lr_density, t.fine.lr_colour, loss)
}

pub fn run(size: usize, rays: usize, reps: usize, out: Output) -> anyhow::Result<()> {
    anyhow::ensure!(
        size >= 2 && rays > 0 && reps > 0,
        "--size ≥ 2, --rays and --reps ≥ 1"
    );
    let gpu = Gpu::new()?;
    let (field, background) = scene(size);
    let settings = RenderSettings {
        step: 0.5 * field.voxel_size(),
        near: 0.2,
        min_transmittance: 1e-3,
    };
    // As the fine stage marches: empty space skipped in blocks of 4 voxels.
    let occupancy = Occupancy::from_field(&field, 4, field.voxel_size(), 1e-4);
    let batch = batch(rays);
    let (ray_list, offsets): (Vec<Ray>, Vec<f32>) = batch.iter().map(|r| (r.ray, r.offset)).unzip();

    let t = Instant::now();
    let (lr_density, lr_colour, objective) = fine_stage();
    let adam = AdamConfig::new(lr_density, lr_colour);
    let mut trainer = GpuTrainer::new(
        &gpu,
        &field,
        &background,
        Some(&occupancy),
        &settings,
        objective,
        adam,
    )?;
    let upload_ms = ms(t.elapsed());

    let mut cpu_out = Vec::new();
    let cpu_render = time(reps, || {
        cpu_out = cpu_render_batch(&field, &background, &occupancy, &settings, &batch);
    });
    let mut gpu_out = Vec::new();
    let gpu_render = time_fallible(reps, || {
        gpu_out = trainer.render(&ray_list, &offsets)?;
        Ok(())
    })?;
    let rgb_diff = cpu_out
        .iter()
        .zip(&gpu_out)
        .flat_map(|(c, g)| (0..3).map(move |k| (c.rgb[k] - g.rgb[k]).abs()))
        .fold(0f32, f32::max);
    let samples: u64 = cpu_out.iter().map(|o| u64::from(o.samples)).sum();

    // Each side steps its own copy of the field from the same start.
    let mut cpu_field = field.clone();
    let mut cpu_bg = background.clone();
    let mut cpu_adam = SparseAdam::new(
        field.grid.data.len(),
        background.data.len(),
        lr_density,
        lr_colour,
    );
    let threads = rayon::current_num_threads().max(1);
    let mut bufs: Vec<GradBuf> = (0..threads)
        .map(|_| {
            GradBuf::new(
                field.grid.voxel_count(),
                background.width * background.height,
            )
        })
        .collect();
    let mut cpu_loss = Vec::new();
    let cpu_step = time(reps, || {
        let loss = cpu_train_step(
            &mut cpu_field,
            &mut cpu_bg,
            &occupancy,
            &settings,
            &batch,
            &mut bufs,
            &mut cpu_adam,
        );
        cpu_loss.push(loss);
    });
    let mut gpu_loss = Vec::new();
    let gpu_step = time_fallible(reps, || {
        gpu_loss.push(trainer.step(&batch)?.photometric);
        Ok(())
    })?;

    let ratio = |cpu: f64, gpu: f64| cpu / gpu;
    let report = json!({
        "adapter": gpu.adapter_name(),
        "backend": gpu.backend(),
        "adapter_is_cpu": gpu.is_cpu(),
        "field_voxels": [size, size, size],
        "rays": rays,
        "samples_per_pass": samples,
        "occupied_fraction": occupancy.fraction(),
        "repetitions": reps,
        "cpu_threads": threads,
        "upload_ms": upload_ms,
        "render": {
            "cpu_ms_median": cpu_render,
            "gpu_ms_median": gpu_render,
            "speedup": ratio(cpu_render, gpu_render),
            "max_abs_rgb_diff": rgb_diff,
        },
        "train_step": {
            "cpu_ms_median": cpu_step,
            "gpu_ms_median": gpu_step,
            "speedup": ratio(cpu_step, gpu_step),
            "cpu_loss": cpu_loss,
            "gpu_loss": gpu_loss,
        },
        "timed": "render: rays up, march, results back; step: batch up, forward + backward + Adam, per-ray losses back",
    });
    out.emit(&report, |r| {
        let line = |name: &str, v: &serde_json::Value| {
            format!(
                "  {name:<11} CPU {:9.1} ms   GPU {:9.1} ms   speedup ×{:.2}\n",
                v["cpu_ms_median"].as_f64().unwrap_or(f64::NAN),
                v["gpu_ms_median"].as_f64().unwrap_or(f64::NAN),
                v["speedup"].as_f64().unwrap_or(f64::NAN),
            )
        };
        format!(
            "GPU path on {} ({}{}): {size}³ field, {rays} rays, median of {reps}, CPU on {threads} threads\n",
            gpu.adapter_name(),
            gpu.backend(),
            if gpu.is_cpu() { ", a CPU driver" } else { "" },
        ) + &line("render", &r["render"])
            + &line("train step", &r["train_step"])
            + &format!(
                "  render agreement: max |Δrgb| {rgb_diff:.2e}; upload {upload_ms:.0} ms; {samples} samples per pass"
            )
    })
}

/// A field of `size`³ voxels over [-1, 1]³: a few opaque blobs in empty space
/// (so rays stop early and skipping pays, as in a trained scene) with varying colour.
fn scene(size: usize) -> (VoxelField, Background) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let voxel = 2.0 / size as f64;
    let mut field = VoxelField::empty([size; 3], [-1.0; 3], voxel, 1e-4);
    let blobs: Vec<([f32; 3], f32)> = (0..6)
        .map(|_| {
            (
                [0; 3].map(|_| rng.gen_range(-0.5..0.5)),
                rng.gen_range(0.15..0.3),
            )
        })
        .collect();
    let d = field.dims();
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                let p = field.centre(x, y, z);
                // Raw density 10 below the empty field's, away from the blobs: empty
                // space as training leaves it, so occupancy skips it.
                let density: f32 = blobs
                    .iter()
                    .map(|(c, r)| {
                        let d2: f32 = (0..3).map(|k| (p[k] - c[k]).powi(2)).sum();
                        30.0 * (-d2 / (r * r)).exp()
                    })
                    .sum::<f32>()
                    - 10.0;
                let o = field.voxel_index(x, y, z) * CHANNELS;
                field.grid.data[o] = density;
                for c in 0..4 {
                    field.grid.data[o + 1 + c] = (3.0 * p[c % 3] + c as f32).sin();
                }
            }
        }
    }
    (field, Background::new(32, 16))
}

/// `rays` rays from four cameras around the box, with grey-gradient targets.
fn batch(rays: usize) -> Vec<TrainRay> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    (0..rays)
        .map(|i| {
            let angle = (i % 4) as f32 * std::f32::consts::FRAC_PI_2 + 0.3;
            let origin = [3.0 * angle.cos(), 3.0 * angle.sin(), 0.8];
            let aim = [0; 3].map(|_| rng.gen_range(-0.9f32..0.9));
            let d: [f32; 3] = [0, 1, 2].map(|k| aim[k] - origin[k]);
            let n = d.iter().map(|x| x * x).sum::<f32>().sqrt();
            let grey = 0.5 + 0.4 * aim[2];
            TrainRay {
                ray: Ray {
                    origin,
                    dir: d.map(|x| x / n),
                },
                offset: rng.gen_range(0.0..1.0),
                rgb: [grey, 0.8 * grey, 0.6],
                aux: grey,
            }
        })
        .collect()
}

fn cpu_render_batch(
    field: &VoxelField,
    background: &Background,
    occupancy: &Occupancy,
    settings: &RenderSettings,
    batch: &[TrainRay],
) -> Vec<RayOutput> {
    batch
        .par_iter()
        .map_init(RayScratch::default, |scratch, r| {
            render_ray(
                field,
                background,
                Some(occupancy),
                &r.ray,
                settings,
                r.offset,
                scratch,
            )
        })
        .collect()
}

/// One step as the CPU training stage takes it: rays split over the threads,
/// each into its own gradient buffer, merged in order, then sparse Adam.
fn cpu_train_step(
    field: &mut VoxelField,
    background: &mut Background,
    occupancy: &Occupancy,
    settings: &RenderSettings,
    batch: &[TrainRay],
    bufs: &mut [GradBuf],
    adam: &mut SparseAdam,
) -> f32 {
    let (_, _, objective) = fine_stage();
    let scale = 1.0 / batch.len() as f32;
    let chunk = batch.len().div_ceil(bufs.len());
    let (f, bg) = (&*field, &*background);
    let losses: Vec<f64> = bufs
        .par_iter_mut()
        .zip(batch.par_chunks(chunk))
        .map(|(buf, rays)| {
            let mut scratch = RayScratch::default();
            let mut loss = 0f64;
            for r in rays {
                let ray_loss = objective.cpu_backward(
                    f,
                    bg,
                    Some(occupancy),
                    settings,
                    r,
                    scale,
                    &mut scratch,
                    buf,
                );
                loss += f64::from(ray_loss);
            }
            loss
        })
        .collect();
    let (first, rest) = bufs.split_first_mut().expect("at least one buffer");
    for b in rest {
        first.absorb(b);
    }
    adam.step(field, &mut background.data, first);
    first.clear();
    (losses.iter().sum::<f64>() / batch.len() as f64) as f32
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Median milliseconds of `reps` runs of `f`.
fn time(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut samples: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            ms(t.elapsed())
        })
        .collect();
    median(&mut samples)
}

fn time_fallible(reps: usize, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<f64> {
    let mut samples = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        f()?;
        samples.push(ms(t.elapsed()));
    }
    Ok(median(&mut samples))
}
