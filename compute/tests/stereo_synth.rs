//! Plane-sweep stereo on the synthetic bridge against its ground-truth depth.

use twinvault_compute::field::{PinholeCamera, Ray};
use twinvault_compute::freq::{EnhanceConfig, enhance};
use twinvault_compute::inputs::{camera, decode_rgb};
use twinvault_compute::stereo::{StereoConfig, StereoView, cross_check, plane_sweep};
use twinvault_ingest::synth::{Scene, SynthConfig, read_npy_f32, write_scene};

#[test]
fn cross_checked_stereo_depths_on_the_synthetic_bridge_are_within_a_few_percent() {
    let dir = tempfile::tempdir().unwrap();
    let config = SynthConfig {
        scene: Scene::Bridge,
        views: 5,
        closeups: 0,
        epochs: vec![0],
        ..SynthConfig::default()
    };
    let summary = write_scene(&config, dir.path(), &mut |_| {}).unwrap();
    let epoch = dir.path().join(&summary.epochs[0].dir);
    let set = twinvault_ingest::cameras::transforms::read(&epoch.join("transforms.json")).unwrap();
    let (mut cams, mut lumas, mut depths): (Vec<PinholeCamera>, Vec<Vec<f32>>, Vec<Vec<f32>>) =
        Default::default();
    for f in &set.frames {
        let img = decode_rgb(&std::fs::read(&f.image_path).unwrap()).unwrap();
        let mut k = f.intrinsics;
        (k.width, k.height) = (img.width as u32, img.height as u32);
        cams.push(camera(&k, &f.reference_pose.unwrap_or(f.pose)).unwrap());
        lumas.push(enhance(&img, &EnhanceConfig::default()).luminance());
        let stem = f.file_name.trim_end_matches(".png");
        let npy = std::fs::read(epoch.join("gt/depth").join(format!("{stem}.npy"))).unwrap();
        depths.push(read_npy_f32(&npy).unwrap().2);
    }
    let views: Vec<StereoView<'_>> = cams
        .iter()
        .zip(&lumas)
        .map(|(c, l)| StereoView { camera: c, luma: l })
        .collect();
    let range = |_: usize, _: &Ray| Some((1.0f32, 40.0f32));
    let sc = StereoConfig::default();
    let raw: Vec<_> = (0..views.len())
        .map(|r| plane_sweep(&views, r, &range, &sc))
        .collect();
    let checked = cross_check(&cams, &raw, sc.lattice, sc.cross_check);
    let errors = |matches: &[Vec<twinvault_compute::stereo::StereoDepth>]| {
        let mut e = Vec::new();
        for (r, ms) in matches.iter().enumerate() {
            let cam = &cams[r];
            for m in ms {
                let ray = cam.ray(m.pixel % cam.width, m.pixel / cam.width);
                let cos = cam.depth_cosine(&ray);
                let gt = f64::from(depths[r][m.pixel]);
                if gt > 0.0 {
                    e.push((f64::from(m.distance) * cos - gt).abs() / gt);
                }
            }
        }
        e.sort_by(f64::total_cmp);
        e
    };
    let (before, after) = (errors(&raw), errors(&checked));
    let median = |e: &[f64]| e[e.len() / 2];
    println!(
        "stereo: {} matches, median relative depth error {:.4}; cross-checked {} matches, {:.4}",
        before.len(),
        median(&before),
        after.len(),
        median(&after)
    );
    assert!(after.len() > 500, "{} cross-checked matches", after.len());
    assert!(median(&after) < 0.04, "median error {}", median(&after));
    assert!(
        median(&after) < median(&before),
        "the cross-check removes wrong matches"
    );
}
