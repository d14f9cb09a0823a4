use super::*;

/// A camera at `(x, 0, 2)` looking along +y, pitched 30° down at the ground.
fn camera_at(x: f64) -> PinholeCamera {
    let (s, c) = 30f64.to_radians().sin_cos();
    let (right, down, forward) = ([1.0, 0.0, 0.0], [0.0, -s, -c], [0.0, c, -s]);
    let mut c2w = [[0.0; 4]; 4];
    for k in 0..3 {
        c2w[k] = [right[k], down[k], forward[k], [x, 0.0, 2.0][k]];
    }
    c2w[3][3] = 1.0;
    PinholeCamera {
        fx: 60.0,
        fy: 60.0,
        cx: 40.0,
        cy: 30.0,
        width: 80,
        height: 60,
        c2w,
    }
}

/// The ground z = 0 painted by `texture(x, y)`, and the true distance of each
/// pixel's ray to it (0 above the horizon).
fn render(cam: &PinholeCamera, texture: &dyn Fn(f32, f32) -> f32) -> (Vec<f32>, Vec<f32>) {
    (0..cam.width * cam.height)
        .map(|p| {
            let ray = cam.ray(p % cam.width, p / cam.width);
            let t = -ray.origin[2] / ray.dir[2];
            if ray.dir[2] >= 0.0 {
                return (0.8, 0.0);
            }
            let q = crate::field::point(&ray, t);
            (texture(q[0], q[1]), t)
        })
        .unzip()
}

/// Matches of the middle view, and how many lie within 1 % of the truth.
fn sweep(texture: &dyn Fn(f32, f32) -> f32, config: &StereoConfig) -> (usize, usize) {
    let cams = [camera_at(-0.4), camera_at(0.0), camera_at(0.4)];
    let renders: Vec<(Vec<f32>, Vec<f32>)> = cams.iter().map(|c| render(c, texture)).collect();
    let views: Vec<StereoView<'_>> = cams
        .iter()
        .zip(&renders)
        .map(|(camera, (luma, _))| StereoView { camera, luma })
        .collect();
    let range = |_: usize, _: &crate::field::Ray| Some((0.5f32, 30.0f32));
    let matches = plane_sweep(&views, 1, &range, config);
    let truth = &renders[1].1;
    let good = matches
        .iter()
        .filter(|m| {
            truth[m.pixel] > 0.0 && (m.distance - truth[m.pixel]).abs() < 0.01 * truth[m.pixel]
        })
        .count();
    (matches.len(), good)
}

fn speckle(x: f32, y: f32) -> f32 {
    0.5 + 0.04 * ((7.3 * x).sin() * (5.1 * y).sin())
        + 0.03 * (13.7 * x + 2.0 * y).sin()
        + 0.03 * (3.1 * x - 11.3 * y).sin()
}

#[test]
fn level_planes_match_an_oblique_ground_that_fronto_parallel_patches_miss() {
    let fronto = StereoConfig {
        world_axis_planes: false,
        ..StereoConfig::default()
    };
    let (_, good_fronto) = sweep(&speckle, &fronto);
    let level = StereoConfig {
        world_axis_planes: true,
        ..StereoConfig::default()
    };
    let (all, good_level) = sweep(&speckle, &level);
    assert!(
        good_level > good_fronto + good_fronto / 2 && good_level * 10 > all * 8,
        "within 1 %: {good_level} of {all} with level planes, {good_fronto} fronto-parallel only"
    );
}

#[test]
fn texture_along_the_epipolar_line_alone_is_not_matched_when_the_best_must_be_unique() {
    // Stripes of constant world y: along the baseline (x) nothing changes.
    let stripes = |_: f32, y: f32| 0.5 + 0.1 * (9.0 * y).sin();
    let anything = StereoConfig {
        uniqueness_margin: 0.0,
        ..StereoConfig::default()
    };
    let unique_only = StereoConfig {
        uniqueness_margin: 0.05,
        ..StereoConfig::default()
    };
    let (ambiguous, _) = sweep(&stripes, &anything);
    let (unique, _) = sweep(&stripes, &unique_only);
    assert!(
        ambiguous > 20 && unique * 10 < ambiguous,
        "{unique} unique matches of {ambiguous}"
    );
}

/// Half-metre texture of about 1 % of the luminance, under per-pixel noise
/// of about 0.6 % (uniform ±1 %): concrete as the synthetic scenes render it.
fn faint(x: f32, y: f32) -> f32 {
    0.45 + 0.006 * ((12.6 * x).sin() * (12.6 * y).sin()) + 0.006 * (9.0 * x + 5.0 * y).sin()
}

/// Good matches (within 1 %) of the middle view on `faint` with sensor noise,
/// the images blurred by `blur_radius` first, as the reconstruction does.
fn good_matches_under_noise(blur_radius: usize) -> usize {
    let cams = [camera_at(-0.4), camera_at(0.0), camera_at(0.4)];
    let renders: Vec<(Vec<f32>, Vec<f32>)> = cams.iter().map(|c| render(c, &faint)).collect();
    let lumas: Vec<Vec<f32>> = renders
        .iter()
        .enumerate()
        .map(|(i, (l, _))| {
            let noisy: Vec<f32> = l
                .iter()
                .enumerate()
                .map(|(p, v)| v + 0.02 * (((p + 977 * i) * 7919 % 101) as f32 / 101.0 - 0.5))
                .collect();
            box_blur(&noisy, cams[i].width, cams[i].height, blur_radius)
        })
        .collect();
    let views: Vec<StereoView<'_>> = cams
        .iter()
        .zip(&lumas)
        .map(|(camera, luma)| StereoView { camera, luma })
        .collect();
    let range = |_: usize, _: &crate::field::Ray| Some((0.5f32, 30.0f32));
    let truth = &renders[1].1;
    plane_sweep(&views, 1, &range, &StereoConfig::default())
        .iter()
        .filter(|m| {
            truth[m.pixel] > 0.0 && (m.distance - truth[m.pixel]).abs() < 0.01 * truth[m.pixel]
        })
        .count()
}

#[test]
fn blurring_before_the_sweep_matches_faint_texture_under_sensor_noise() {
    let raw = good_matches_under_noise(0);
    let blurred = good_matches_under_noise(StereoConfig::default().blur_radius);
    assert!(
        blurred > raw + raw / 2 + 10,
        "good matches: {blurred} blurred, {raw} unblurred"
    );
}
