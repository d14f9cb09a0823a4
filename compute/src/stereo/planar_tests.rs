use super::*;

fn camera() -> PinholeCamera {
    crate::field::facing_y([0.0; 3], 50.0, 80, 60)
}

/// The distance along pixel `p`'s ray to the wall y = 5.
fn wall_distance(cam: &PinholeCamera, p: usize) -> f32 {
    let ray = cam.ray(p % cam.width, p / cam.width);
    5.0 / ray.dir[1]
}

/// Left of column 40 a dark face, right of it a bright one, with faint noise.
fn two_faces(cam: &PinholeCamera) -> Vec<f32> {
    (0..cam.width * cam.height)
        .map(|p| {
            let base = if p % cam.width < 40 { 0.3 } else { 0.6 };
            base + 0.002 * ((p * 7919 % 13) as f32 / 13.0 - 0.5)
        })
        .collect()
}

fn everywhere(_: usize, _: &Ray) -> Option<(f32, f32)> {
    Some((0.1, 100.0))
}

/// Matches on lattice pixels of columns `xs`, at the wall's distance plus `error(pixel)`.
fn matches_on(cam: &PinholeCamera, xs: &[usize], error: &dyn Fn(usize) -> f32) -> Vec<StereoDepth> {
    xs.iter()
        .flat_map(|&x| (2..cam.height).step_by(4).map(move |y| y * cam.width + x))
        .map(|pixel| StereoDepth {
            pixel,
            distance: wall_distance(cam, pixel) + error(pixel),
            ncc: 0.9,
        })
        .collect()
}

/// The default densification of `two_faces` on the lattice of 4.
fn densify_two_faces(cam: &PinholeCamera, matches: &[StereoDepth]) -> Vec<StereoDepth> {
    densify(
        cam,
        &two_faces(cam),
        matches,
        4,
        &everywhere,
        &PlanarConfig::default(),
    )
}

#[test]
fn the_blurred_noise_of_one_face_is_one_segment_and_a_step_splits_two() {
    let cam = camera();
    let labels = uniform_segments(
        &two_faces(&cam),
        cam.width,
        cam.height,
        &PlanarConfig::default(),
    );
    let left = labels[10 * cam.width + 5];
    let right = labels[10 * cam.width + 70];
    assert_ne!(left, right);
    assert!((0..cam.width * cam.height).all(|p| labels[p] == left
        || labels[p] == right
        || p % cam.width == 39
        || p % cam.width == 40));
}

#[test]
fn a_face_matched_on_two_edges_is_filled_between_them_with_its_plane() {
    let cam = camera();
    let matches = matches_on(&cam, &[6, 34], &|_| 0.0);
    let out = densify_two_faces(&cam, &matches);
    let fills: Vec<&StereoDepth> = out.iter().filter(|m| m.ncc == 0.0).collect();
    assert!(fills.len() > 50, "{} fills", fills.len());
    for m in &fills {
        let x = m.pixel % cam.width;
        assert!(
            (2..=38).contains(&x),
            "a fill at column {x}, outside the matches' hull"
        );
        let truth = wall_distance(&cam, m.pixel);
        assert!(
            (m.distance - truth).abs() < 1e-3 * truth,
            "{} against {truth}",
            m.distance
        );
    }
}

#[test]
fn a_face_whose_matches_disagree_is_not_filled() {
    let cam = camera();
    // Depths scattered by ±20 %: no plane holds half of them.
    let scatter = |p: usize| 2.0 * (((p * 2_654_435_761) % 1000) as f32 / 500.0 - 1.0);
    let matches = matches_on(&cam, &[6, 34], &scatter);
    let out = densify_two_faces(&cam, &matches);
    assert_eq!(out.len(), matches.len(), "only the matches come back");
}
