//! The backward pass against finite differences of the forward pass.

use super::*;

fn small_field() -> (VoxelField, Background) {
    let mut f = VoxelField::empty([6, 5, 7], [0.0, 0.0, 0.0], 0.2, 0.05);
    // Deterministic, varied raw values.
    for (i, v) in f.grid.data.iter_mut().enumerate() {
        *v = ((i * 7919 % 101) as f32 / 101.0 - 0.5) * 3.0;
    }
    let mut bg = Background::new(8, 4);
    for (i, v) in bg.data.iter_mut().enumerate() {
        *v = ((i * 31 % 17) as f32 / 17.0 - 0.5) * 2.0;
    }
    (f, bg)
}

/// A ray across `small_field`'s box, marched to the end (no early stop).
fn diagonal_ray() -> (Ray, RenderSettings) {
    let ray = Ray {
        origin: [-0.5, 0.3, 0.2],
        dir: normalise([1.0, 0.45, 0.6]),
    };
    let settings = RenderSettings {
        step: 0.07,
        near: 0.0,
        min_transmittance: 0.0,
    };
    (ray, settings)
}

fn loss(f: &VoxelField, bg: &Background, ray: &Ray, s: &RenderSettings, g: &RayGradient) -> f32 {
    let mut scratch = RayScratch::default();
    let o = render_ray(f, bg, None, ray, s, 0.3, &mut scratch);
    let mut l = 0.0;
    for c in 0..3 {
        l += g.rgb[c] * o.rgb[c];
    }
    l + g.aux * o.aux + g.depth * o.depth + g.opacity * o.opacity
}

#[test]
fn analytic_gradients_match_finite_differences() {
    let (field, bg) = small_field();
    let (ray, s) = diagonal_ray();
    let g = RayGradient {
        rgb: [0.7, -0.4, 0.2],
        aux: 0.5,
        depth: 0.3,
        opacity: -0.6,
        ..RayGradient::default()
    };
    let mut scratch = RayScratch::default();
    let out = render_ray(&field, &bg, None, &ray, &s, 0.3, &mut scratch);
    assert!(out.samples > 10, "the ray crosses the box");
    let mut grads = GradBuf::new(field.grid.voxel_count(), bg.width * bg.height);
    backward_ray(&field, &s, &scratch, &g, &mut grads);
    assert!(grads.touched().len() > 20);
    let mut checked = 0;
    for &v in grads.touched().iter() {
        for c in 0..CHANNELS {
            let i = v as usize * CHANNELS + c;
            let h = 1e-2;
            let (mut a, mut b) = (field.clone(), field.clone());
            a.grid.data[i] += h;
            b.grid.data[i] -= h;
            let fd = (loss(&a, &bg, &ray, &s, &g) - loss(&b, &bg, &ray, &s, &g)) / (2.0 * h);
            let an = grads.grid[i];
            assert!(
                (fd - an).abs() <= 2e-3 + 0.03 * fd.abs(),
                "voxel {v} ch {c}: fd {fd} analytic {an}"
            );
            checked += 1;
        }
    }
    for i in 0..bg.data.len() {
        let h = 1e-2;
        let (mut a, mut b) = (bg.clone(), bg.clone());
        a.data[i] += h;
        b.data[i] -= h;
        let fd = (loss(&field, &a, &ray, &s, &g) - loss(&field, &b, &ray, &s, &g)) / (2.0 * h);
        assert!(
            (fd - grads.background[i]).abs() <= 2e-3 + 0.03 * fd.abs(),
            "bg {i}"
        );
    }
    assert!(checked > 50);
}

/// The density gradients `backward_ray` gives for `g` on `diagonal_ray`,
/// each checked against central differences of `loss`; with the largest.
fn checked_density_gradients(
    field: &VoxelField,
    bg: &Background,
    g: &RayGradient,
    loss: &dyn Fn(&VoxelField) -> f32,
) -> (Vec<f32>, f32) {
    let (ray, s) = diagonal_ray();
    let mut scratch = RayScratch::default();
    render_ray(field, bg, None, &ray, &s, 0.3, &mut scratch);
    let mut grads = GradBuf::new(field.grid.voxel_count(), bg.width * bg.height);
    backward_ray(field, &s, &scratch, g, &mut grads);
    let density = |v: u32| v as usize * CHANNELS + DENSITY;
    let largest = grads
        .touched()
        .iter()
        .map(|&v| grads.grid[density(v)].abs())
        .fold(0f32, f32::max);
    assert!(largest > 1e-3, "largest gradient {largest}");
    let mut analytic = Vec::new();
    for &v in grads.touched().iter() {
        let (i, h) = (density(v), 1e-2);
        let (mut a, mut b) = (field.clone(), field.clone());
        a.grid.data[i] += h;
        b.grid.data[i] -= h;
        let fd = (loss(&a) - loss(&b)) / (2.0 * h);
        let an = grads.grid[i];
        assert!(
            (fd - an).abs() <= 0.01 * largest + 0.03 * fd.abs(),
            "voxel {v}: fd {fd} analytic {an}"
        );
        analytic.push(an);
    }
    (analytic, largest)
}

/// `render_ray` on `diagonal_ray` with the scratch it leaves.
fn diagonal_scratch(field: &VoxelField, bg: &Background) -> RayScratch {
    let (ray, s) = diagonal_ray();
    let mut scratch = RayScratch::default();
    render_ray(field, bg, None, &ray, &s, 0.3, &mut scratch);
    scratch
}

#[test]
fn distortion_gradient_matches_finite_differences() {
    let (field, bg) = small_field();
    let step = diagonal_ray().1.step;
    let weight = 100.0;
    let g = RayGradient {
        distortion: weight,
        ..RayGradient::default()
    };
    let loss =
        |f: &VoxelField| weight * super::render::distortion_loss(&diagonal_scratch(f, &bg), step);
    let (analytic, largest) = checked_density_gradients(&field, &bg, &g, &loss);
    let nonzero = analytic.iter().filter(|a| a.abs() > 0.05 * largest).count();
    assert!(nonzero > 10, "{nonzero} voxels with a gradient");
}

#[test]
fn surface_gradient_matches_finite_differences() {
    let (mut field, bg) = small_field();
    // Thinner, so light reaches t past the matter in front of it.
    for v in 0..field.grid.voxel_count() {
        field.grid.data[v * CHANNELS + DENSITY] -= 2.0;
    }
    // The ray is in the box from 0.63 to 1.94 m.
    let (weight, t, sigma) = (10.0, 1.5, 0.15);
    let g = RayGradient {
        surface: weight,
        surface_t: t,
        surface_sigma: sigma,
        ..RayGradient::default()
    };
    let loss =
        |f: &VoxelField| weight * super::render::surface_loss(&diagonal_scratch(f, &bg), t, sigma);
    let (analytic, largest) = checked_density_gradients(&field, &bg, &g, &loss);
    let nonzero = analytic.iter().filter(|a| a.abs() > 0.05 * largest).count();
    let negative = analytic.iter().filter(|a| **a < -0.05 * largest).count();
    let positive = analytic.iter().filter(|a| **a > 1e-6).count();
    // Matter near t lowers the loss; matter in front, hiding t, raises it.
    assert!(
        nonzero > 5 && negative > 0 && positive > 0,
        "{nonzero} voxels: {negative} toward t, {positive} in front"
    );
}

#[test]
fn an_empty_field_shows_the_background_and_an_opaque_one_stops_rays() {
    let (mut field, bg) = small_field();
    let ray = Ray {
        origin: [-0.5, 0.3, 0.2],
        dir: normalise([1.0, 0.45, 0.6]),
    };
    let s = RenderSettings {
        step: 0.05,
        near: 0.0,
        min_transmittance: 1e-4,
    };
    field
        .grid
        .data
        .iter_mut()
        .step_by(CHANNELS)
        .for_each(|v| *v = -40.0);
    let mut scratch = RayScratch::default();
    let empty = render_ray(&field, &bg, None, &ray, &s, 0.5, &mut scratch);
    assert!(empty.opacity < 1e-3);
    let bgc = bg.colour(&bg.taps(ray.dir));
    assert!((empty.rgb[0] - bgc[0]).abs() < 1e-3);
    field
        .grid
        .data
        .iter_mut()
        .step_by(CHANNELS)
        .for_each(|v| *v = 200.0);
    let full = render_ray(&field, &bg, None, &ray, &s, 0.5, &mut scratch);
    assert!(full.opacity > 0.999);
    assert!(
        full.samples < 5,
        "early termination after {} samples",
        full.samples
    );
}

fn normalise(v: [f32; 3]) -> [f32; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / n)
}

/// A camera at `centre` looking along +x (OpenCV axes: right = −y... any
/// right-handed frame with forward +x).
fn camera_looking_along_x(centre: [f64; 3], size: usize) -> PinholeCamera {
    let c2w = [
        [0.0, 0.0, 1.0, centre[0]],
        [-1.0, 0.0, 0.0, centre[1]],
        [0.0, -1.0, 0.0, centre[2]],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let f = size as f64;
    PinholeCamera {
        fx: f,
        fy: f,
        cx: f / 2.0,
        cy: f / 2.0,
        width: size,
        height: size,
        c2w,
    }
}

/// Three views of a striped wall at x = 0, one metre ahead.
fn striped_wall_views(size: usize) -> Vec<TrainView> {
    let stripe = |y: f32, z: f32| {
        if ((y * 4.0).floor() as i32 + (z * 4.0).floor() as i32) % 2 == 0 {
            [0.9, 0.2, 0.1]
        } else {
            [0.1, 0.3, 0.9]
        }
    };
    [[-1.0, 0.0, 0.0], [-1.0, 0.3, 0.1], [-1.0, -0.3, -0.1]]
        .iter()
        .map(|&c| {
            let camera = camera_looking_along_x(c, size);
            let rgb: Vec<[f32; 3]> = (0..size * size)
                .map(|k| {
                    let r = camera.ray(k % size, k / size);
                    let t = -r.origin[0] / r.dir[0];
                    stripe(r.origin[1] + t * r.dir[1], r.origin[2] + t * r.dir[2])
                })
                .collect();
            let aux = rgb
                .iter()
                .map(|c| c[0] * 0.3 + c[1] * 0.6 + c[2] * 0.1)
                .collect();
            TrainView {
                camera,
                rgb,
                aux,
                sampling: vec![1.0; size * size],
                depth_prior: Vec::new(),
            }
        })
        .collect()
}

/// Only a surface at the wall explains all three views (a background map
/// cannot, as each view sees a stripe in a different direction).
#[test]
fn training_grows_density_where_the_views_agree_on_a_surface() {
    let size = 24;
    let views = striped_wall_views(size);
    let mut config = TrainConfig {
        bounds: [[-0.5, -1.0, -1.0], [0.6, 1.0, 1.0]],
        ..TrainConfig::default()
    };
    config.coarse = StageConfig {
        voxel_size: 0.1,
        iterations: 300,
        rays_per_batch: 512,
        ..config.coarse
    };
    config.fine = StageConfig {
        voxel_size: 0.05,
        iterations: 100,
        rays_per_batch: 512,
        ..config.fine
    };
    let mut last = None;
    let trained = train(&views, &config, None, &mut |p| last = Some(p)).unwrap();
    assert!(trained.final_mse < 5e-3, "mse {}", trained.final_mse);
    let p = last.unwrap();
    assert_eq!((p.stage, p.iteration), ("fine", 100));
    let mut scratch = RayScratch::default();
    let centre = views[0].camera.ray(size / 2, size / 2);
    let out = render_ray(
        &trained.field,
        &trained.background,
        None,
        &centre,
        &trained.settings,
        0.5,
        &mut scratch,
    );
    assert!(out.opacity > 0.8, "opacity {}", out.opacity);
    assert!((out.depth - 1.0).abs() < 0.15, "depth {}", out.depth);
}

/// A known background colour (Blender's white) stays as given when fixed;
/// learned, it drifts towards the colours seen past the field.
#[test]
fn a_fixed_background_keeps_its_colour_and_a_learned_one_drifts() {
    let views = striped_wall_views(16);
    let mut config = TrainConfig {
        bounds: [[-0.5, -1.0, -1.0], [0.6, 1.0, 1.0]],
        background_init: Some([0.99, 0.99, 0.99]),
        background_fixed: true,
        ..TrainConfig::default()
    };
    for stage in [&mut config.coarse, &mut config.fine] {
        *stage = StageConfig {
            voxel_size: 0.1,
            iterations: 10,
            rays_per_batch: 256,
            ..*stage
        };
    }
    let start = Background::uniform(32, 16, [0.99, 0.99, 0.99]);
    let fixed = train(&views, &config, None, &mut |_| {}).unwrap();
    assert_eq!(fixed.background, start);
    config.background_fixed = false;
    let learned = train(&views, &config, None, &mut |_| {}).unwrap();
    let drift = learned
        .background
        .data
        .iter()
        .zip(&start.data)
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    assert!(drift > 0.1, "the learned background moved {drift}");
}

#[test]
fn the_fast_paths_give_the_exact_values() {
    // softplus skips the logarithm far below zero: the same bits.
    for k in 0..2000 {
        let x = -20.0 - k as f32 * 0.01;
        assert_eq!(softplus(x).to_bits(), x.exp().ln_1p().to_bits(), "{x}");
    }
    // The density read alone is the full interpolation's first channel.
    let (field, _) = small_field();
    let c = field.corners([0.53, 0.41, 0.77]).expect("inside");
    assert_eq!(
        field.interpolate_density(&c),
        field.interpolate(&c)[DENSITY]
    );
}

/// Only rays whose pixel is the fixed background's colour are carved.
#[test]
fn carving_applies_to_background_pixels_of_a_fixed_background_only() {
    let white = [0.99f32; 3];
    let config = TrainConfig {
        background_init: Some(white),
        background_fixed: true,
        ..TrainConfig::default()
    };
    let weight = |c: &TrainConfig, rgb| super::stage::carve_weight(c, rgb);
    assert_eq!(
        weight(&config, [0.98, 0.99, 0.975]),
        config.background_carve
    );
    assert_eq!(
        weight(&config, [0.99, 0.99, 0.9]),
        0.0,
        "a pale object pixel"
    );
    let learned = TrainConfig {
        background_fixed: false,
        ..config.clone()
    };
    assert_eq!(weight(&learned, white), 0.0, "a learned background");
    let off = TrainConfig {
        background_carve: 0.0,
        ..config
    };
    assert_eq!(weight(&off, white), 0.0);
}

/// Virtual cameras go between views that look the same way.
#[test]
fn views_pair_with_those_that_look_the_same_way() {
    let view = |camera| TrainView {
        camera,
        rgb: vec![[0.5; 3]; 16],
        aux: vec![0.5; 16],
        sampling: vec![1.0; 16],
        depth_prior: Vec::new(),
    };
    let mut opposite = camera_looking_along_x([3.0, 0.0, 0.0], 4);
    for row in opposite.c2w.iter_mut().take(3) {
        row[0] = -row[0];
        row[2] = -row[2];
    }
    let views = vec![
        view(camera_looking_along_x([0.0, 0.0, 0.0], 4)),
        view(camera_looking_along_x([0.0, 1.0, 0.0], 4)),
        view(opposite),
    ];
    assert_eq!(
        super::stage::partner_views(&views),
        vec![vec![1], vec![0], vec![]]
    );
}

/// Colour TV evens out neighbouring voxels' colours that a short fit of a
/// striped wall leaves uneven.
#[test]
fn colour_total_variation_evens_out_neighbouring_colours() {
    let views = striped_wall_views(16);
    let mut config = TrainConfig {
        bounds: [[-0.5, -1.0, -1.0], [0.6, 1.0, 1.0]],
        ..TrainConfig::default()
    };
    for stage in [&mut config.coarse, &mut config.fine] {
        *stage = StageConfig {
            voxel_size: 0.1,
            iterations: 40,
            rays_per_batch: 256,
            ..*stage
        };
    }
    // Mean squared raw-RGB step between +x neighbours the fit moved.
    let roughness = |t: &TrainedField| {
        let (g, d) = (&t.field.grid, t.field.dims());
        let rgb = |i: usize| &g.data[i * CHANNELS + 1..i * CHANNELS + 4];
        let (mut sum, mut n) = (0.0, 0);
        for i in 0..g.voxel_count() {
            if i % d[0] + 1 < d[0] && rgb(i).iter().chain(rgb(i + 1)).all(|c| *c != 0.0) {
                sum += rgb(i)
                    .iter()
                    .zip(rgb(i + 1))
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f32>();
                n += 1;
            }
        }
        assert!(n > 50, "{n} neighbour pairs moved");
        sum / n as f32
    };
    let plain = roughness(&train(&views, &config, None, &mut |_| {}).unwrap());
    config.tv_colour = 10.0;
    let smoothed = roughness(&train(&views, &config, None, &mut |_| {}).unwrap());
    assert!(smoothed < 0.1 * plain, "roughness {plain} -> {smoothed}");
}

/// A column of voxels along z whose slab `z_lo..z_hi` has raw density `raw`.
fn slab_ray_field(slabs: &[(usize, usize, f32)]) -> VoxelField {
    let mut f = VoxelField::empty([3, 3, 40], [-0.15, -0.15, 0.0], 0.1, 0.01);
    f.grid
        .data
        .iter_mut()
        .step_by(CHANNELS)
        .for_each(|d| *d = -30.0);
    for &(lo, hi, raw) in slabs {
        for z in lo..hi {
            for y in 0..3 {
                for x in 0..3 {
                    let i = f.voxel_index(x, y, z) * CHANNELS + DENSITY;
                    f.grid.data[i] = raw;
                }
            }
        }
    }
    f
}

#[test]
fn median_depth_lands_on_a_part_opaque_surface_where_the_expectation_does_not() {
    let ray = Ray {
        origin: [0.0, 0.0, -1.0],
        dir: [0.0, 0.0, 1.0],
    };
    let s = RenderSettings {
        step: 0.02,
        near: 0.0,
        min_transmittance: 1e-3,
    };
    let bg = Background::new(8, 4);
    let mut scratch = RayScratch::default();
    // A thin sheet at z ≈ 1.0–1.2 m that stops about two thirds of the light.
    let sheet = slab_ray_field(&[(10, 12, 12.0)]);
    let out = render_ray(&sheet, &bg, None, &ray, &s, 0.5, &mut scratch);
    assert!(out.opacity > 0.55 && out.opacity < 0.9, "{}", out.opacity);
    let median = scratch.median_depth() - 1.0;
    assert!((1.0..=1.25).contains(&median), "median at z {median}");
    // The expectation gives the third that gets through the box exit (the
    // last voxel centre, z = 3.95).
    assert!(
        out.depth - 1.0 > 1.6,
        "expected depth at z {}",
        out.depth - 1.0
    );
    // Less than half stopped: the exit, as the expectation's limit.
    let faint = slab_ray_field(&[(10, 12, -2.0)]);
    let out = render_ray(&faint, &bg, None, &ray, &s, 0.5, &mut scratch);
    assert!(out.opacity < 0.5, "{}", out.opacity);
    assert!((scratch.median_depth() - 4.95).abs() < 1e-4);
}

/// In a medium of one density σ the light is half stopped ln 2 / σ past the
/// sampled box's face (the first voxel centre, z = 0.05); the median depth
/// finds that point between samples at any step, where the sample nearest it
/// is 4 cm off at the first step.
#[test]
fn median_depth_is_interpolated_between_samples() {
    let ray = Ray {
        origin: [0.0, 0.0, -1.0],
        dir: [0.0, 0.0, 1.0],
    };
    let sigma = 3.3f32;
    let mut f = slab_ray_field(&[]);
    let raw = sigma.exp_m1().ln() - f.density_shift;
    f.grid
        .data
        .iter_mut()
        .step_by(CHANNELS)
        .for_each(|d| *d = raw);
    let bg = Background::new(8, 4);
    let mut scratch = RayScratch::default();
    for step in [0.1, 0.05, 0.15] {
        let s = RenderSettings {
            step,
            near: 0.0,
            min_transmittance: 1e-3,
        };
        render_ray(&f, &bg, None, &ray, &s, 0.5, &mut scratch);
        let z = scratch.median_depth() - 1.0;
        let truth = 0.05 + std::f32::consts::LN_2 / sigma;
        assert!(
            (z - truth).abs() < 1e-4,
            "step {step}: median at z {z}, truth {truth}"
        );
    }
}

/// Stepping over the blocks `visible_matter` leaves out changes no rendered
/// value, and skips the samples of the empty blocks (half of them here).
#[test]
fn skipping_empty_blocks_renders_the_same_rays() {
    let (_, bg) = small_field();
    let mut field = VoxelField::empty([48, 20, 28], [0.0; 3], 0.05, 0.01);
    for z in 0..28 {
        for y in 0..20 {
            for x in 0..48 {
                let i = field.voxel_index(x, y, z);
                let o = i * CHANNELS;
                let lump = (20..24).contains(&x) && (6..14).contains(&y) && (10..18).contains(&z);
                field.grid.data[o + DENSITY] = if lump || x == 40 {
                    ((i * 7919 % 101) as f32 / 101.0 - 0.3) * 12.0
                } else {
                    -40.0
                };
                field.grid.data[o + 1] = (i % 13) as f32 / 6.0 - 1.0;
            }
        }
    }
    let s = RenderSettings {
        step: 0.025,
        near: 0.0,
        min_transmittance: 1e-3,
    };
    let matter = visible_matter(&field, &s);
    assert!(matter.fraction() < 0.5, "{}", matter.fraction());
    let mut scratch = RayScratch::default();
    let (mut all, mut skipped) = (0, 0);
    for n in 0..60 {
        let ray = Ray {
            origin: [-0.3, 0.1 + 0.013 * n as f32, 0.2],
            dir: normalise([1.0, 0.2 - 0.007 * n as f32, 0.05 + 0.005 * n as f32]),
        };
        let a = render_ray(&field, &bg, None, &ray, &s, 0.5, &mut scratch);
        let b = render_ray(&field, &bg, Some(&matter), &ray, &s, 0.5, &mut scratch);
        // The same samples either way: the same values to the bit.
        assert_eq!(
            (a.rgb, a.aux, a.depth, a.opacity),
            (b.rgb, b.aux, b.depth, b.opacity),
            "ray {n}"
        );
        all += a.samples;
        skipped += b.samples;
    }
    assert!(
        all > 0 && skipped * 5 < all * 3,
        "{skipped} of {all} samples taken"
    );
}
