//! Planar densification (after ACMP's planar prior, here per image segment):
//! concrete faces under even light are near-uniform, so the sweep matches
//! only along their edges. Each uniform segment of the image whose matches
//! agree on one plane — spread across it, or a level or plumb plane through
//! one edge line — takes that plane's depth at the lattice pixels it covers
//! within the matches' convex hull.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{StereoDepth, box_blur};
use crate::field::{PinholeCamera, Ray};
use crate::mesh::{find, union};

/// Parameters of the densification.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarConfig {
    /// Box blur radius before segmenting, pixels (sensor noise is per pixel).
    pub smooth_radius: usize,
    /// Neighbouring blurred pixels closer than this in luminance join one segment.
    pub segment_tolerance: f32,
    /// Segments smaller than this many pixels are left alone.
    pub min_segment_pixels: usize,
    /// Matches on the plane's inlier set needed before a segment is filled.
    pub min_inliers: usize,
    /// …and the share of the segment's matches they must be.
    pub min_inlier_share: f32,
    /// A match is an inlier when the plane's distance along its ray is within
    /// this share of its own.
    pub inlier_tolerance: f32,
    /// The inliers' spread across their main image direction, pixels (a
    /// plane through one edge line is undetermined).
    pub min_spread_px: f32,
    pub ransac_iterations: usize,
    /// Segments whose matches fit only along a line may take a level or
    /// plumb plane through them (infrastructure in a gravity-aligned frame)…
    pub axis_planes: bool,
    /// …when the next best axis has fewer than this share of its inliers.
    pub axis_margin: f32,
    /// Fills reach this far outside the convex hull of the plane's inliers, pixels.
    pub hull_margin_px: f32,
    /// A match counts for every segment within this many pixels of it.
    pub match_reach: usize,
    /// The plane must face the camera at least this much (|cos| of the angle
    /// between its normal and the ray): grazing planes are unreliable.
    pub min_facing: f32,
}

impl Default for PlanarConfig {
    fn default() -> Self {
        Self {
            smooth_radius: 1,
            segment_tolerance: 0.01,
            min_segment_pixels: 150,
            min_inliers: 6,
            min_inlier_share: 0.5,
            inlier_tolerance: 0.01,
            min_spread_px: 6.0,
            ransac_iterations: 200,
            match_reach: 3,
            hull_margin_px: 4.0,
            axis_planes: true,
            axis_margin: 0.7,
            min_facing: 0.15,
        }
    }
}

/// Segment label of every pixel of `luma` (`w × h`), from 0: 4-connected
/// components of the blurred image whose neighbours differ by less than the
/// tolerance.
pub fn uniform_segments(luma: &[f32], w: usize, h: usize, config: &PlanarConfig) -> Vec<u32> {
    let blurred = box_blur(luma, w, h, config.smooth_radius);
    let mut parent: Vec<u32> = (0..(w * h) as u32).collect();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if x + 1 < w && (blurred[i] - blurred[i + 1]).abs() < config.segment_tolerance {
                union(&mut parent, i as u32, (i + 1) as u32);
            }
            if y + 1 < h && (blurred[i] - blurred[i + w]).abs() < config.segment_tolerance {
                union(&mut parent, i as u32, (i + w) as u32);
            }
        }
    }
    let mut label = vec![u32::MAX; w * h];
    let mut next = 0u32;
    (0..w * h)
        .map(|i| {
            let root = find(&mut parent, i as u32) as usize;
            if label[root] == u32::MAX {
                label[root] = next;
                next += 1;
            }
            label[root]
        })
        .collect()
}

/// The matches of `camera`'s image plus, in each uniform segment whose
/// matches fit one plane, that plane's distance at every `lattice` pixel of
/// the segment not matched already (NCC 0 marks them). Deterministic.
pub fn densify(
    camera: &PinholeCamera,
    luma: &[f32],
    matches: &[StereoDepth],
    lattice: usize,
    range: &super::SweepRange<'_>,
    config: &PlanarConfig,
) -> Vec<StereoDepth> {
    let (w, h) = (camera.width, camera.height);
    let labels = uniform_segments(luma, w, h, config);
    let segments = labels.iter().max().map_or(0, |&m| m as usize + 1);
    let mut size = vec![0usize; segments];
    for &l in &labels {
        size[l as usize] += 1;
    }
    // A match joins every segment within `reach` pixels: the sweep matches on
    // edges, which the blur gives thin segments of their own.
    let reach = config.match_reach as isize;
    let mut members: Vec<Vec<&StereoDepth>> = vec![Vec::new(); segments];
    for m in matches {
        let (x, y) = ((m.pixel % w) as isize, (m.pixel / w) as isize);
        let mut near: Vec<u32> = Vec::new();
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let (xx, yy) = (x + dx, y + dy);
                if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
                    near.push(labels[yy as usize * w + xx as usize]);
                }
            }
        }
        near.sort_unstable();
        near.dedup();
        for l in near {
            members[l as usize].push(m);
        }
    }
    let planes: Vec<Option<(Plane, Vec<[f32; 2]>)>> = members
        .iter()
        .enumerate()
        .map(|(s, ms)| {
            (size[s] >= config.min_segment_pixels)
                .then(|| fit_plane(camera, ms, s as u64, config))
                .flatten()
        })
        .collect();
    let matched: std::collections::HashSet<usize> = matches.iter().map(|m| m.pixel).collect();
    let mut out = matches.to_vec();
    let start = lattice / 2;
    for y in (start..h).step_by(lattice) {
        for x in (start..w).step_by(lattice) {
            let pixel = y * w + x;
            if matched.contains(&pixel) {
                continue;
            }
            // Interpolate between the inliers, never extrapolate: a segment
            // that leaked into a neighbouring face keeps its plane to its part.
            let Some((plane, hull)) = &planes[labels[pixel] as usize] else {
                continue;
            };
            if !near_hull(hull, [x as f32, y as f32], config.hull_margin_px) {
                continue;
            }
            let ray = camera.ray(x, y);
            let Some(t) = plane.distance_along(&ray, config.min_facing) else {
                continue;
            };
            if range(pixel, &ray).is_some_and(|(t0, t1)| t >= t0 && t <= t1) {
                out.push(StereoDepth {
                    pixel,
                    distance: t,
                    ncc: 0.0,
                });
            }
        }
    }
    out
}

/// n · X = d in world coordinates, n unit.
#[derive(Clone, Copy, Debug)]
struct Plane {
    n: [f32; 3],
    d: f32,
}

impl Plane {
    fn through(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> Option<Self> {
        let u = sub(b, a);
        let v = sub(c, a);
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let len = dot(n, n).sqrt();
        (len > 1e-9).then(|| {
            let n = n.map(|x| x / len);
            Self { n, d: dot(n, a) }
        })
    }

    /// Where `ray` meets the plane, if ahead and not at a grazing angle.
    fn distance_along(&self, ray: &Ray, min_facing: f32) -> Option<f32> {
        let facing = dot(self.n, ray.dir);
        if facing.abs() < min_facing {
            return None;
        }
        let t = (self.d - dot(self.n, ray.origin)) / facing;
        (t > 0.0).then_some(t)
    }
}

/// RANSAC over the segment's matches; the plane with the most inliers if they
/// are enough, the bulk of the segment's matches, and spread in the image.
fn fit_plane(
    camera: &PinholeCamera,
    matches: &[&StereoDepth],
    seed: u64,
    config: &PlanarConfig,
) -> Option<(Plane, Vec<[f32; 2]>)> {
    if matches.len() < config.min_inliers.max(3) {
        return None;
    }
    let rays: Vec<Ray> = matches
        .iter()
        .map(|m| camera.ray(m.pixel % camera.width, m.pixel / camera.width))
        .collect();
    let points: Vec<[f32; 3]> = rays
        .iter()
        .zip(matches)
        .map(|(r, m)| crate::field::point(r, m.distance))
        .collect();
    let inliers = |p: &Plane| -> Vec<usize> {
        (0..matches.len())
            .filter(|&i| {
                p.distance_along(&rays[i], config.min_facing)
                    .is_some_and(|t| {
                        (t - matches[i].distance).abs()
                            < config.inlier_tolerance * matches[i].distance
                    })
            })
            .collect()
    };
    // A fixed sequence per segment keeps the fill deterministic.
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pick = || rng.gen_range(0..matches.len());
    let mut best: Option<(Plane, Vec<usize>)> = None;
    for _ in 0..config.ransac_iterations {
        let (a, b, c) = (pick(), pick(), pick());
        let Some(plane) = Plane::through(points[a], points[b], points[c]) else {
            continue;
        };
        let ins = inliers(&plane);
        if best.as_ref().is_none_or(|(_, bi)| ins.len() > bi.len()) {
            best = Some((plane, ins));
        }
    }
    let enough = |ins: &[usize]| {
        ins.len() >= config.min_inliers
            && ins.len() as f32 >= config.min_inlier_share * matches.len() as f32
    };
    let general = best.filter(|(_, ins)| {
        enough(ins) && image_spread(camera, matches, ins) >= config.min_spread_px
    });
    if general.is_some() || !config.axis_planes {
        return general.map(|(p, ins)| (p, inlier_hull(camera, matches, &ins)));
    }
    // Matches along one edge line leave a general plane free to turn about it;
    // a level or plumb plane through them is fixed, unless two axes fit alike
    // (the edge where two faces meet).
    let per_axis: Vec<(Plane, Vec<usize>)> = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        .into_iter()
        .filter_map(|n: [f32; 3]| {
            points
                .iter()
                .map(|p| {
                    let plane = Plane { n, d: dot(n, *p) };
                    let ins = inliers(&plane);
                    (plane, ins)
                })
                .max_by_key(|(_, ins)| ins.len())
        })
        .collect();
    let mut ranked: Vec<&(Plane, Vec<usize>)> = per_axis.iter().collect();
    ranked.sort_by_key(|(_, ins)| std::cmp::Reverse(ins.len()));
    let (top, runner_up) = (ranked[0], ranked[1].1.len());
    (enough(&top.1) && (runner_up as f32) < config.axis_margin * top.1.len() as f32)
        .then(|| (top.0, inlier_hull(camera, matches, &top.1)))
}

/// The convex hull (counter-clockwise in image axes) of the inliers' pixels.
fn inlier_hull(
    camera: &PinholeCamera,
    matches: &[&StereoDepth],
    inliers: &[usize],
) -> Vec<[f32; 2]> {
    let mut pts: Vec<[f32; 2]> = inliers
        .iter()
        .map(|&i| {
            let p = matches[i].pixel;
            [(p % camera.width) as f32, (p / camera.width) as f32]
        })
        .collect();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: [f32; 2], a: [f32; 2], b: [f32; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // Andrew's monotone chain: lower then upper half.
    let mut hull: Vec<[f32; 2]> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &[f32; 2]>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in ordered {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Whether `p` lies inside `hull` or within `margin` of its boundary.
fn near_hull(hull: &[[f32; 2]], p: [f32; 2], margin: f32) -> bool {
    let segment_distance = |a: [f32; 2], b: [f32; 2]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 {
            (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
    };
    let n = hull.len();
    if n == 0 {
        return false;
    }
    let edges = (0..n).map(|i| (hull[i], hull[(i + 1) % n]));
    let inside = n >= 3
        && edges
            .clone()
            .all(|(a, b)| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0);
    inside
        || edges
            .map(|(a, b)| segment_distance(a, b))
            .fold(f32::INFINITY, f32::min)
            <= margin
}

/// The standard deviation of the inliers' pixels across their main direction.
fn image_spread(camera: &PinholeCamera, matches: &[&StereoDepth], inliers: &[usize]) -> f32 {
    let xy: Vec<[f64; 2]> = inliers
        .iter()
        .map(|&i| {
            let p = matches[i].pixel;
            [(p % camera.width) as f64, (p / camera.width) as f64]
        })
        .collect();
    let n = xy.len() as f64;
    let mean = [0, 1].map(|k| xy.iter().map(|p| p[k]).sum::<f64>() / n);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in &xy {
        let (dx, dy) = (p[0] - mean[0], p[1] - mean[1]);
        sxx += dx * dx / n;
        syy += dy * dy / n;
        sxy += dx * dy / n;
    }
    // The smaller eigenvalue of the 2×2 covariance.
    let half_trace = (sxx + syy) / 2.0;
    let det = sxx * syy - sxy * sxy;
    let small = half_trace - (half_trace * half_trace - det).max(0.0).sqrt();
    small.max(0.0).sqrt() as f32
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
#[path = "planar_tests.rs"]
mod tests;
