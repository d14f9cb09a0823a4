//! Sub-pixel crack width from how much a crack darkens the pixels it crosses.
//! A crack narrower than a pixel still darkens it by the fraction of its
//! footprint that the crack covers (times the contrast between the surface and
//! the shadowed gap), so integrating the darkening across the crack, in linear
//! light and relative to the surface around it, gives the covered area; over
//! the centre-line length that is the width. The surface around is estimated
//! by a Gaussian average that leaves out the crack's band (normalised convolution).

use image::RgbImage;

use super::camera::{V3, WorldMap};
use super::geom3::fit_plane_robust;
use super::skeleton::zhang_suen;
use crate::raster::{distance_sq, gaussian};

/// Reflectance of a crack's gap relative to the surface around it: the gap is
/// in its own shadow (an assumption; the synthetic scenes use about 0.09).
pub const GAP_REFLECTANCE: f64 = 0.1;
/// Pixels beyond the mask that still count as the crack's band.
const BAND_PX: f32 = 2.0;
/// Scale (pixels) of the surface estimate around the band.
const SURROUND_SIGMA: f32 = 3.0;
/// Radius (pixels) along the crack over which a local width is averaged.
const LOCAL_PX: f32 = 6.0;

/// The percentile of the local widths reported as the maximum width.
const MAX_PERCENTILE: f64 = 0.9;

/// Widths from photometry, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhotometricWidth {
    pub mean_width_m: f64,
    pub max_width_m: f64,
    pub area_m2: f64,
}

fn linear(c: u8) -> f64 {
    let s = f64::from(c) / 255.0;
    if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

/// The widths of the crack `region` of `image` whose centre line is `length_m`
/// long; `None` without a valid surround or length.
pub fn photometric_width(
    image: &RgbImage,
    region: &[bool],
    map: &WorldMap,
    length_m: f64,
) -> Option<PhotometricWidth> {
    let (w, h) = (map.width, map.height);
    if length_m <= 0.0 || image.width() as usize != w || image.height() as usize != h {
        return None;
    }
    let y: Vec<f32> = image
        .pixels()
        .map(|p| (0.2126 * linear(p[0]) + 0.7152 * linear(p[1]) + 0.0722 * linear(p[2])) as f32)
        .collect();
    // Only the crack's own surface counts: an edge of the part next to the
    // crack shows another, differently lit face.
    let pts: Vec<V3> = (0..w * h)
        .filter(|&p| region[p] && map.valid[p])
        .map(|p| map.points[p])
        .collect();
    let plane = fit_plane_robust(&pts)?;
    let same_surface: Vec<bool> = (0..w * h)
        .map(|p| {
            map.valid[p]
                && map.footprint(p % w, p / w).is_some_and(|(_, size)| {
                    plane.signed_distance(map.points[p]).abs() <= (2.0 * size).max(0.005)
                })
        })
        .collect();
    let to_region = distance_sq(region, w, h);
    let band: Vec<bool> = (0..w * h)
        .map(|p| to_region[p] <= BAND_PX * BAND_PX && same_surface[p])
        .collect();
    let keep: Vec<f32> = (0..w * h)
        .map(|p| {
            if same_surface[p] && to_region[p] > BAND_PX * BAND_PX {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let yk: Vec<f32> = y.iter().zip(&keep).map(|(a, k)| a * k).collect();
    let (num, den) = (
        gaussian(&yk, w, h, SURROUND_SIGMA),
        gaussian(&keep, w, h, SURROUND_SIGMA),
    );
    // Covered area per band pixel: darkening over contrast times footprint.
    let mut covered = vec![0.0f64; w * h];
    let mut area_m2 = 0.0;
    for p in (0..w * h).filter(|&p| band[p] && map.valid[p]) {
        if den[p] < 0.05 {
            return None;
        }
        let surround = f64::from(num[p] / den[p]);
        let Some((foot, _)) = map.footprint(p % w, p / w) else {
            continue;
        };
        let dark = (1.0 - f64::from(y[p]) / surround.max(1e-4)).min(1.0) / (1.0 - GAP_REFLECTANCE);
        covered[p] = dark * foot;
        area_m2 += covered[p];
    }
    let skel = zhang_suen(region, w, h);
    let skel_px: Vec<usize> = (0..w * h).filter(|&p| skel[p]).collect();
    let per_pixel = length_m / skel_px.len().max(1) as f64;
    let near_skel = distance_sq(&skel, w, h);
    let mut local = Vec::with_capacity(skel_px.len());
    let r = LOCAL_PX as isize;
    for &s in &skel_px {
        let (sx, sy) = ((s % w) as isize, (s / w) as isize);
        let (mut a, mut n) = (0.0, 0usize);
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, yy) = (sx + dx, sy + dy);
                if x < 0
                    || yy < 0
                    || x >= w as isize
                    || yy >= h as isize
                    || dx * dx + dy * dy > r * r
                {
                    continue;
                }
                let q = yy as usize * w + x as usize;
                // Band pixels count where this stretch of centre line is the nearest.
                if band[q] && near_skel[q] <= BAND_PX * BAND_PX * 4.0 {
                    a += covered[q];
                }
                n += usize::from(skel[q]);
            }
        }
        if n >= (LOCAL_PX as usize) {
            local.push(a / (n as f64 * per_pixel));
        }
    }
    // A high percentile, not the maximum: the maximum of noisy local sums is
    // biased up by the surface texture under the band.
    local.sort_by(f64::total_cmp);
    let max_width_m = local
        .get((local.len() as f64 * MAX_PERCENTILE) as usize)
        .or(local.last())
        .copied()
        .unwrap_or(0.0);
    Some(PhotometricWidth {
        mean_width_m: area_m2 / length_m,
        max_width_m,
        area_m2,
    })
}
