//! Sub-pixel crack width from how much a crack darkens the pixels it crosses.
//! A crack narrower than a pixel still darkens it by the fraction of its
//! footprint that the crack covers (times the contrast between the surface and
//! the shadowed gap), so integrating the darkening over the crack's pixels, in
//! linear light and relative to the surface around them, gives the covered
//! area; over the centre-line length that is the width. The surface around is
//! estimated by a Gaussian average that leaves out the crack (normalised
//! convolution). The maximum width is read off the width profile along the
//! centre line ([`super::width_profile`]).

use image::RgbImage;

use super::camera::{V3, WorldMap};
use super::geom3::fit_plane_robust;
use super::skeleton::zhang_suen;
use super::width_profile::{max_local_linear_width, width_samples};
use crate::raster::gaussian;

/// Reflectance of a crack's gap relative to the surface around it: the gap is
/// in its own shadow (an assumption; the synthetic scenes use about 0.09).
pub const GAP_REFLECTANCE: f64 = 0.1;
/// Scale (pixels) of the surface estimate around the crack.
pub(super) const SURROUND_SIGMA: f32 = 3.0;
/// Branches of the centre line shorter than this (pixels) give no maximum.
const MIN_BRANCH_PX: usize = 8;
/// Scale of the width profile, as a fraction of its branch's length: at a
/// twentieth of a pixel's footprint (a 0.2 mm crack seen at 4 mm per pixel)
/// one pixel's darkening is mostly sensor noise, so finer profiles are noise.
const PROFILE_SCALE: f64 = 0.5;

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
    // The covered area is summed over the mask's own pixels: a crack narrower
    // than a pixel darkens only the pixels it crosses, and every pixel beyond
    // would add its noise and none of the crack.
    let crack_px: Vec<bool> = (0..w * h).map(|p| region[p] && same_surface[p]).collect();
    let keep: Vec<f32> = (0..w * h)
        .map(|p| f32::from(u8::from(same_surface[p] && !region[p])))
        .collect();
    let yk: Vec<f32> = y.iter().zip(&keep).map(|(a, k)| a * k).collect();
    let (num, den) = (
        gaussian(&yk, w, h, SURROUND_SIGMA),
        gaussian(&keep, w, h, SURROUND_SIGMA),
    );
    // Covered area per crack pixel: darkening over contrast times footprint.
    let mut covered = vec![0.0f64; w * h];
    let mut area_m2 = 0.0;
    for p in (0..w * h).filter(|&p| crack_px[p]) {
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
    let max_width_m = width_samples(&skel, &covered, map)
        .iter()
        .filter(|b| b.len() >= MIN_BRANCH_PX)
        .filter_map(|b| {
            let length = b.last()?.arc_m;
            max_local_linear_width(b, (PROFILE_SCALE * length).max(1e-6))
        })
        .fold(0.0f64, f64::max);
    Some(PhotometricWidth {
        mean_width_m: area_m2 / length_m,
        max_width_m,
        area_m2,
    })
}
