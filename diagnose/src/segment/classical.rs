//! The dependency-free backend. Cracks: a multi-scale ridge filter on the
//! luminance divided by its local mean, hysteresis thresholding and removal of
//! small components, of vegetation and of straight features (formwork joints,
//! drip grooves, element edges: no crack stays within a pixel of one straight
//! line for long). Spalls: texture and colour cues (see [`super::spall`]).

use image::RgbImage;

use super::{ClassMasks, Segmenter, ridge, spall};
use crate::Result;
use crate::raster::{components, drop_straight, remove_small};

/// Tuning of the crack filter; the defaults were chosen by a small grid search
/// on the 70 CrackForest training images (pooled F1 0.76 at 2 px tolerance).
#[derive(Clone, Debug, PartialEq)]
pub struct CrackParams {
    /// Gaussian scales (pixels) of the ridge filter: a crack 2σ wide peaks at σ.
    pub sigmas: Vec<f32>,
    /// Frangi's β: how strongly blob-like (isotropic) curvature is suppressed.
    pub beta: f32,
    /// Scale (pixels) of the local mean that the luminance is divided by.
    pub background_sigma: f32,
    /// Hysteresis: seeds above `high`, grown through pixels above `low`
    /// (relative-contrast units: 0.1 ≈ a line 10 % darker than its surround).
    pub high: f32,
    pub low: f32,
    /// The thresholds rise with the image's own texture: each is at least its
    /// factor times the response's `noise_quantile` (textured asphalt needs
    /// more than smooth concrete, whose hairline cracks are faint).
    pub noise_quantile: f32,
    pub high_over_noise: f32,
    pub low_over_noise: f32,
    /// A crack's tip is followed past the hysteresis (at most `tip_steps`
    /// pixels) while its response stays above this factor times the noise.
    pub tip_over_noise: f32,
    pub tip_steps: usize,
    /// Components smaller than this (pixels) are noise.
    pub min_pixels: usize,
    /// Components whose longest bounding-box side is shorter than this are not lines.
    pub min_extent: usize,
    /// A component this long (pixels along its main axis) or longer whose
    /// pixels lie within `straight_rms` (RMS, pixels) of one line is a
    /// straight feature, not a crack (a 4-pixel band has an RMS of 1.15).
    pub straight_extent: f32,
    pub straight_rms: f32,
    /// Green over red and over blue (smoothed) by this factor is vegetation.
    pub green_ratio: f32,
}

impl Default for CrackParams {
    fn default() -> Self {
        Self {
            sigmas: vec![1.0, 1.5, 2.25],
            beta: 0.5,
            background_sigma: 12.0,
            high: 0.02,
            low: 0.006,
            noise_quantile: 0.9,
            high_over_noise: 2.0,
            low_over_noise: 1.0,
            tip_over_noise: 1.0,
            tip_steps: 80,
            min_pixels: 40,
            min_extent: 20,
            straight_extent: crate::raster::STRAIGHT_EXTENT_PX,
            straight_rms: crate::raster::STRAIGHT_RMS_PX,
            green_ratio: 1.08,
        }
    }
}

/// Classical segmentation of cracks and spalls.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ClassicalSegmenter {
    pub crack: CrackParams,
    pub spall: spall::SpallParams,
    /// Skip the spall cues (for crack-only data such as CrackForest).
    pub cracks_only: bool,
}

impl ClassicalSegmenter {
    /// The crack mask alone, as booleans rows first.
    pub fn cracks(&self, image: &RgbImage) -> Vec<bool> {
        let p = &self.crack;
        let (w, h) = (image.width() as usize, image.height() as usize);
        let lum = ridge::luminance(image);
        let norm = ridge::normalised(&lum, w, h, p.background_sigma);
        let resp = ridge::ridge(&norm, &lum, w, h, &p.sigmas, p.beta);
        let noise = quantile(&resp, p.noise_quantile);
        let (high, low) = (
            p.high.max(p.high_over_noise * noise),
            p.low.max(p.low_over_noise * noise),
        );
        let on = hysteresis(&resp, w, h, high, low);
        let on = super::tips::follow_tips(&on, &resp, w, h, p.tip_over_noise * noise, p.tip_steps);
        let green = vegetation(image, p.green_ratio);
        let on: Vec<bool> = on.iter().zip(&green).map(|(&o, &g)| o && !g).collect();
        let on = remove_small(&on, w, h, p.min_pixels);
        let on = keep_extended(&on, w, h, p.min_extent);
        drop_straight(&on, w, h, |f| {
            f.is_straight(p.straight_extent, p.straight_rms)
        })
    }
}

impl Segmenter for ClassicalSegmenter {
    fn name(&self) -> &'static str {
        "classical"
    }

    fn segment_classes(&self, image: &RgbImage) -> Result<ClassMasks> {
        Ok(spall::with_spalls(
            image,
            &self.cracks(image),
            &self.spall,
            self.cracks_only,
        ))
    }
}

/// The `q`-quantile of `v` (0 for an empty slice).
fn quantile(v: &[f32], q: f32) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    let k = ((s.len() - 1) as f32 * q.clamp(0.0, 1.0)) as usize;
    *s.select_nth_unstable_by(k, f32::total_cmp).1
}

/// Pixels above `low` that are 8-connected to a pixel above `high`.
pub fn hysteresis(resp: &[f32], w: usize, h: usize, high: f32, low: f32) -> Vec<bool> {
    let weak: Vec<bool> = resp.iter().map(|&r| r > low).collect();
    let (label, n) = components(&weak, w, h);
    let mut strong = vec![false; n as usize + 1];
    for (l, &r) in label.iter().zip(resp) {
        if r > high {
            strong[*l as usize] = true;
        }
    }
    label
        .iter()
        .map(|&l| l != 0 && strong[l as usize])
        .collect()
}

/// `on` without the components whose bounding box is under `min_extent` on both sides.
fn keep_extended(on: &[bool], w: usize, h: usize, min_extent: usize) -> Vec<bool> {
    let (label, n) = components(on, w, h);
    let mut bbox = vec![[usize::MAX, usize::MAX, 0, 0]; n as usize + 1];
    for (p, &l) in label.iter().enumerate() {
        let b = &mut bbox[l as usize];
        let (x, y) = (p % w, p / w);
        *b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
    }
    let long: Vec<bool> = bbox
        .iter()
        .map(|b| b[2].saturating_sub(b[0]).max(b[3].saturating_sub(b[1])) + 1 >= min_extent)
        .collect();
    label.iter().map(|&l| l != 0 && long[l as usize]).collect()
}

/// Pixels whose surroundings are green: grass and moss, whose blades and
/// shadows are dark thin lines too.
fn vegetation(image: &RgbImage, ratio: f32) -> Vec<bool> {
    let (w, h) = (image.width() as usize, image.height() as usize);
    let channel = |c: usize| -> Vec<f32> {
        let v: Vec<f32> = image.pixels().map(|p| f32::from(p[c])).collect();
        crate::raster::gaussian(&v, w, h, 4.0)
    };
    let (r, g, b) = (channel(0), channel(1), channel(2));
    (0..w * h)
        .map(|i| g[i] > ratio * r[i] && g[i] > ratio * b[i])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hysteresis_keeps_weak_pixels_only_when_joined_to_a_strong_one() {
        let resp = [0.0, 0.5, 0.2, 0.0, 0.2, 0.2];
        let on = hysteresis(&resp, 6, 1, 0.4, 0.1);
        assert_eq!(on, [false, true, true, false, false, false]);
    }

    #[test]
    fn a_drawn_crack_is_found_and_flat_concrete_is_not() {
        let (w, h) = (96u32, 64u32);
        let mut img = RgbImage::from_pixel(w, h, image::Rgb([150, 148, 140]));
        // A crack wanders: a few pixels off any straight line.
        for x in 10..86 {
            let y = 20.0 + x as f32 / 4.0 + 4.0 * (x as f32 / 9.0).sin();
            img.put_pixel(x, y.round() as u32, image::Rgb([60, 60, 58]));
        }
        let seg = ClassicalSegmenter {
            cracks_only: true,
            ..Default::default()
        };
        let m = seg.segment(&img).unwrap();
        let y48 = (20.0 + 12.0 + 4.0 * (48.0f32 / 9.0).sin()).round() as u32;
        assert!(m.get_pixel(48, y48)[0] == 255, "crack pixel missed");
        let flat = RgbImage::from_pixel(w, h, image::Rgb([150, 148, 140]));
        assert!(seg.segment(&flat).unwrap().pixels().all(|p| p[0] == 0));
    }

    #[test]
    fn a_formwork_joint_and_grass_are_not_cracks() {
        let (w, h) = (96u32, 120u32);
        let mut img = RgbImage::from_pixel(w, h, image::Rgb([150, 148, 140]));
        // A joint: one straight dark line across the whole face.
        for y in 0..100 {
            img.put_pixel(40, y, image::Rgb([90, 90, 88]));
        }
        // Grass: green, with dark blades.
        for y in 100..h {
            for x in 0..w {
                let blade = (x % 7 == 0) as u8 * 40;
                img.put_pixel(x, y, image::Rgb([90 - blade, 140 - blade, 70 - blade / 2]));
            }
        }
        let seg = ClassicalSegmenter {
            cracks_only: true,
            ..Default::default()
        };
        let m = seg.segment(&img).unwrap();
        let marked = |x0: u32, x1: u32, y0: u32, y1: u32| {
            (y0..y1)
                .flat_map(|y| (x0..x1).map(move |x| (x, y)))
                .filter(|&(x, y)| m.get_pixel(x, y)[0] == 255)
                .count()
        };
        assert_eq!(marked(0, w, 0, 96), 0, "the joint was marked");
        assert_eq!(marked(0, w, 96, h), 0, "the grass was marked");
    }
}
