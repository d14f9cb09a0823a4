//! Plane-sweep stereo between posed views: for pixels on a lattice of a
//! reference view, the distance along the ray whose patch — fronto-parallel,
//! or level or plumb — agrees best (normalised cross-correlation) with the
//! other views. Only textured pixels whose best match is unique keep a depth,
//! and only those another view's matcher agrees with survive the cross-check;
//! [`planar`] then carries each matched plane across its uniform face. This is
//! the "given sparse point cloud" that anchors the field's geometry where
//! photometry alone leaves fog.

pub mod planar;

use rayon::prelude::*;

use crate::field::PinholeCamera;

/// Fine steps per coarse step in the refinement around the best hypothesis.
const REFINE: usize = 16;

/// Parameters of the sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereoConfig {
    /// The reconstruction box-blurs the images by this radius, pixels, before
    /// matching and before the planar fill segments them: concrete's texture
    /// is a few per cent at half-metre scale, under the sensor noise of one
    /// pixel. Full-size bridge, 5 views: 2 067 matches and F1@10cm 0.154
    /// unblurred with `min_std` 0.01; blurred by 3 with `min_std` 0.002, 4 876
    /// matches and 0.206 (tunnel 0.421 → 0.484); the sweep stays about 2 s of
    /// the bridge's 5-view run.
    pub blur_radius: usize,
    /// Every `lattice`-th pixel in each direction gets a depth.
    pub lattice: usize,
    /// Depth hypotheses, spaced evenly in inverse depth.
    pub hypotheses: usize,
    /// The patch is (2r+1)² taps `patch_step` pixels apart.
    pub patch_radius: isize,
    pub patch_step: isize,
    /// A depth is kept when its mean NCC over the best neighbours reaches this.
    pub min_ncc: f32,
    /// …and the reference patch's standard deviation reaches this (texture).
    pub min_std: f32,
    /// How many of the other views' NCCs are averaged (the best ones: occlusion).
    pub best_neighbours: usize,
    /// Nearest distance swept, metres.
    pub near: f32,
    /// Matches must agree with another view's within this share of their distance.
    pub cross_check: f32,
    /// Besides the fronto-parallel plane, sweep planes facing each world axis:
    /// decks, soffits, walls and the ground are level or plumb in a
    /// gravity-aligned frame, and seen obliquely a fronto-parallel patch on them
    /// spans metres of depth and matches nowhere (Gallup et al., CVPR 2007).
    pub world_axis_planes: bool,
    /// The best score must beat every hypothesis farther than `uniqueness_reach`
    /// (share of the distance) from it by `uniqueness_margin`. Off (0) by
    /// default: at 0.05 the full-size bridge's matches fall from 2 075 to 1 352
    /// at a median error of 0.1 % instead of 0.6 %, but the tunnel, filmed
    /// along its axis, loses three in four and its F1 falls from 0.42 to 0.26.
    pub uniqueness_margin: f32,
    pub uniqueness_reach: f32,
}

impl Default for StereoConfig {
    fn default() -> Self {
        Self {
            blur_radius: 3,
            lattice: 4,
            hypotheses: 128,
            patch_radius: 3,
            patch_step: 2,
            min_ncc: 0.85,
            min_std: 0.002,
            best_neighbours: 2,
            near: 0.3,
            cross_check: 0.02,
            world_axis_planes: true,
            uniqueness_margin: 0.0,
            uniqueness_reach: 0.05,
        }
    }
}

/// A grey image with its camera, for matching.
#[derive(Clone, Copy, Debug)]
pub struct StereoView<'a> {
    pub camera: &'a PinholeCamera,
    /// Row-major luminance, `camera.width × camera.height`.
    pub luma: &'a [f32],
}

/// One matched pixel: distance along its ray and its NCC score.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereoDepth {
    pub pixel: usize,
    pub distance: f32,
    pub ncc: f32,
}

/// The distances along a pixel's ray to sweep (`None` skips the pixel): the
/// scene's box, or a band around a reference surface.
pub type SweepRange<'a> = dyn Fn(usize, &crate::field::Ray) -> Option<(f32, f32)> + Sync + 'a;

/// Depths for the lattice pixels of `views[reference]` inside `range(pixel, ray)`.
pub fn plane_sweep(
    views: &[StereoView<'_>],
    reference: usize,
    range: &SweepRange<'_>,
    config: &StereoConfig,
) -> Vec<StereoDepth> {
    let r = &views[reference];
    let cam = r.camera;
    let (w, h) = (cam.width, cam.height);
    let margin = (config.patch_radius * config.patch_step) as usize;
    let pixels: Vec<usize> = (margin..h.saturating_sub(margin))
        .step_by(config.lattice)
        .flat_map(|y| {
            (margin..w.saturating_sub(margin))
                .step_by(config.lattice)
                .map(move |x| y * w + x)
        })
        .collect();
    let others: Vec<&StereoView<'_>> = views
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != reference)
        .map(|(_, v)| v)
        .collect();
    if others.is_empty() {
        return Vec::new();
    }
    pixels
        .par_iter()
        .filter_map(|&pixel| {
            let (x, y) = ((pixel % w) as isize, (pixel / w) as isize);
            let taps = patch(config, x, y);
            let ref_vals: Vec<f32> = taps
                .iter()
                .map(|&(u, v)| r.luma[v as usize * w + u as usize])
                .collect();
            let (mean, std) = mean_std(&ref_vals);
            if std < config.min_std {
                return None;
            }
            let ray = cam.ray(x as usize, y as usize);
            let (t0, t1) = range(pixel, &ray)?;
            let (t0, t1) = (t0.max(config.near), t1);
            if t1 <= t0 {
                return None;
            }
            let tap_rays: Vec<crate::field::Ray> = taps
                .iter()
                .map(|&(u, v)| cam.ray(u as usize, v as usize))
                .collect();
            let mut samples = vec![0f32; taps.len()];
            let mut scores = Vec::with_capacity(others.len());
            // The mean NCC over the best views of the plane through the point at
            // distance `t` on which each tap sits at `t · factor`.
            let mut score_at = |t: f32, factors: &[f32]| -> Option<f32> {
                scores.clear();
                for o in &others {
                    let mut ok = true;
                    for ((sample, tr), f) in samples.iter_mut().zip(&tap_rays).zip(factors) {
                        let tt = t * f;
                        let p = [0, 1, 2].map(|a| f64::from(tr.origin[a] + tt * tr.dir[a]));
                        match o.camera.project(p).and_then(|(u, v, _)| bilinear(o, u, v)) {
                            Some(val) => *sample = val,
                            None => {
                                ok = false;
                                break;
                            }
                        }
                    }
                    if ok {
                        scores.push(ncc(&ref_vals, mean, std, &samples));
                    }
                }
                if scores.is_empty() {
                    return None;
                }
                scores.sort_by(|a, b| b.total_cmp(a));
                let n = scores.len().min(config.best_neighbours);
                Some(scores[..n].iter().sum::<f32>() / n as f32)
            };
            let orientations: Vec<Vec<f32>> = plane_normals(cam, config)
                .iter()
                .filter_map(|n| tap_factors(n, &ray, &tap_rays))
                .collect();
            if orientations.is_empty() {
                return None;
            }
            // Even steps in inverse distance: finer near the camera.
            let inv = |s: f32| 1.0 / (1.0 / t0 + s * (1.0 / t1 - 1.0 / t0));
            let n = config.hypotheses as f32;
            // (score, distance, sweep parameter, orientation)
            let mut best = (f32::NEG_INFINITY, 0f32, 0f32, 0usize);
            // Every coarse score, to test that the best is unique.
            let mut coarse: Vec<(f32, f32)> =
                Vec::with_capacity(config.hypotheses * orientations.len());
            for (o, factors) in orientations.iter().enumerate() {
                for k in 0..config.hypotheses {
                    let s = (k as f32 + 0.5) / n;
                    if let Some(score) = score_at(inv(s), factors) {
                        coarse.push((score, inv(s)));
                        if score > best.0 {
                            best = (score, inv(s), s, o);
                        }
                    }
                }
            }
            // An edge along the epipolar line matches equally well at many
            // distances: the best elsewhere must fall short by the margin.
            let rival = coarse
                .iter()
                .filter(|(_, t)| (t - best.1).abs() > config.uniqueness_reach * best.1)
                .map(|(score, _)| *score)
                .fold(f32::NEG_INFINITY, f32::max);
            if best.0 - rival < config.uniqueness_margin {
                return None;
            }
            // Then finer steps within one coarse step either side of the best.
            let (centre, o) = (best.2, best.3);
            for k in 0..=2 * REFINE {
                let s = centre + (k as f32 - REFINE as f32) / (REFINE as f32 * n);
                if !(0.0..=1.0).contains(&s) {
                    continue;
                }
                if let Some(score) = score_at(inv(s), &orientations[o])
                    && score > best.0
                {
                    best = (score, inv(s), s, o);
                }
            }
            (best.0 >= config.min_ncc).then_some(StereoDepth {
                pixel,
                distance: best.1,
                ncc: best.0,
            })
        })
        .collect()
}

/// The plane normals swept for `cam`: its optical axis (fronto-parallel), then
/// the world axes when asked for.
fn plane_normals(cam: &PinholeCamera, config: &StereoConfig) -> Vec<[f32; 3]> {
    let mut normals = vec![cam.forward().map(|x| x as f32)];
    if config.world_axis_planes {
        normals.extend([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    }
    normals
}

/// For the plane with normal `n` through a point on `ray`, the distance along
/// each tap ray as a multiple of the distance along `ray` (rays share their
/// origin). `None` where the plane is seen edge-on (within about 11°) by the
/// centre ray or any tap: there a step along the ray sweeps the patch over
/// metres.
fn tap_factors(
    n: &[f32; 3],
    ray: &crate::field::Ray,
    taps: &[crate::field::Ray],
) -> Option<Vec<f32>> {
    let dot = |a: &[f32; 3], b: &[f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let centre = dot(n, &ray.dir);
    if centre.abs() < 0.2 {
        return None;
    }
    taps.iter()
        .map(|tr| {
            let d = dot(n, &tr.dir);
            (d * centre > 0.0 && d.abs() >= 0.2).then(|| centre / d)
        })
        .collect()
}

fn patch(config: &StereoConfig, x: isize, y: isize) -> Vec<(isize, isize)> {
    let (r, s) = (config.patch_radius, config.patch_step);
    (-r..=r)
        .flat_map(|dy| (-r..=r).map(move |dx| (x + dx * s, y + dy * s)))
        .collect()
}

fn mean_std(v: &[f32]) -> (f32, f32) {
    let n = v.len() as f32;
    let mean = v.iter().sum::<f32>() / n;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / n;
    (mean, var.sqrt())
}

fn ncc(a: &[f32], mean_a: f32, std_a: f32, b: &[f32]) -> f32 {
    let (mean_b, std_b) = mean_std(b);
    if std_b < 1e-6 {
        return -1.0;
    }
    let n = a.len() as f32;
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - mean_a) * (y - mean_b))
        .sum::<f32>()
        / (n * std_a * std_b)
}

/// `luma` (`w × h`) averaged over the (2r+1)² box around each pixel, clipped
/// at the image's edges.
pub fn box_blur(luma: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    if r == 0 {
        return luma.to_vec();
    }
    let mut out = vec![0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let (y0, y1) = (y.saturating_sub(r), (y + r).min(h - 1));
            let (x0, x1) = (x.saturating_sub(r), (x + r).min(w - 1));
            let mut sum = 0.0;
            for yy in y0..=y1 {
                sum += luma[yy * w + x0..=yy * w + x1].iter().sum::<f32>();
            }
            out[y * w + x] = sum / ((y1 - y0 + 1) * (x1 - x0 + 1)) as f32;
        }
    }
    out
}

/// The luminance at image point `(u, v)` (pixel centres at +0.5), if inside.
fn bilinear(view: &StereoView<'_>, u: f64, v: f64) -> Option<f32> {
    let (w, h) = (view.camera.width, view.camera.height);
    let (x, y) = (u - 0.5, v - 0.5);
    if x < 0.0 || y < 0.0 || x > (w - 1) as f64 || y > (h - 1) as f64 {
        return None;
    }
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let l = view.luma;
    let top = l[y0 * w + x0] * (1.0 - fx) + l[y0 * w + x1] * fx;
    let bottom = l[y1 * w + x0] * (1.0 - fx) + l[y1 * w + x1] * fx;
    Some(top * (1.0 - fy) + bottom * fy)
}

/// Keeps the matches whose 3-D point another view's matcher found too: its
/// own match at the pixel the point projects to (within one lattice cell)
/// lands within `tolerance` (relative to the distance). Wrong matches on weak
/// texture rarely agree across views; right ones do.
pub fn cross_check(
    cameras: &[PinholeCamera],
    depths: &[Vec<StereoDepth>],
    lattice: usize,
    tolerance: f32,
) -> Vec<Vec<StereoDepth>> {
    let maps: Vec<std::collections::HashMap<(usize, usize), [f32; 3]>> = cameras
        .iter()
        .zip(depths)
        .map(|(c, ds)| {
            ds.iter()
                .map(|m| {
                    let (x, y) = (m.pixel % c.width, m.pixel / c.width);
                    let ray = c.ray(x, y);
                    (
                        (x / lattice, y / lattice),
                        crate::field::point(&ray, m.distance),
                    )
                })
                .collect()
        })
        .collect();
    cameras
        .iter()
        .zip(depths)
        .enumerate()
        .map(|(r, (c, ds))| {
            ds.iter()
                .copied()
                .filter(|m| {
                    let ray = c.ray(m.pixel % c.width, m.pixel / c.width);
                    let p = crate::field::point(&ray, m.distance);
                    let p64 = p.map(f64::from);
                    (0..cameras.len()).filter(|&o| o != r).any(|o| {
                        let Some((u, v, _)) = cameras[o].project(p64) else {
                            return false;
                        };
                        if u < 0.0 || v < 0.0 {
                            return false;
                        }
                        let (cx, cy) = ((u as usize) / lattice, (v as usize) / lattice);
                        (cy.saturating_sub(1)..=cy + 1).any(|yy| {
                            (cx.saturating_sub(1)..=cx + 1).any(|xx| {
                                maps[o].get(&(xx, yy)).is_some_and(|q| {
                                    let d = [0, 1, 2].map(|k| p[k] - q[k]);
                                    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
                                        < tolerance * m.distance
                                })
                            })
                        })
                    })
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests;
