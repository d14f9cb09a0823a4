//! Spall cues for the classical backend. A spall exposes broken concrete (and
//! sometimes rusty bars): rougher than the formed face around it, a different
//! colour (warmer) and lighter or darker (fresh fracture, its own shadow). A
//! pixel is a spall candidate where its texture over the image's typical
//! texture and its warmth or luminance departing from the image's typical
//! values hold. The cues are also read on a coarser copy of a large image,
//! where in a close-up the fracture's roughness shows (there texture alone
//! suffices when it is several times the typical, vegetation aside). The
//! candidates are closed into blobs, their holes filled, and blobs that are
//! small or line-like, or smooth inside (an edge's rough band closed around a
//! lit face), are dropped.

use image::RgbImage;

use crate::raster::{components, distance_sq, fill_holes, gaussian};

/// Tuning of the spall cues.
#[derive(Clone, Debug, PartialEq)]
pub struct SpallParams {
    /// Scale (pixels) of the local statistics.
    pub sigma: f32,
    /// Local standard deviation over the image's median that counts as rough.
    pub texture_ratio: f32,
    /// Departure of warmth ((R − B) / (R + G + B)) from the image's median.
    pub warmth: f32,
    /// Departure of the local mean luminance from the image's median, as a fraction.
    pub luminance: f32,
    /// Radius (pixels) of the morphological closing that joins candidates.
    pub close_radius: f32,
    /// Smallest blob, as a fraction of the image's pixels.
    pub min_fraction: f32,
    /// Smallest fill of a blob's bounding box (cracks fill very little of theirs).
    pub min_fill: f32,
    /// Roughness over the image's typical at which texture alone marks a
    /// candidate (broken concrete the colour of the face around it).
    pub rough_alone: f32,
    /// Coarser scales the cues are also read at (downsampling factors): in a
    /// close-up a fracture is rough at a scale of tens of pixels, not of a few.
    pub coarse_factors: Vec<usize>,
    /// Smallest share of a blob's interior (farther than 3σ from its outline)
    /// where the cues hold: an element's edge reads rough in a band, and the
    /// band closed around a lit face would otherwise make the face a spall.
    pub min_interior_share: f32,
}

impl Default for SpallParams {
    fn default() -> Self {
        Self {
            sigma: 2.5,
            texture_ratio: 2.0,
            warmth: 0.02,
            luminance: 0.06,
            close_radius: 3.0,
            min_fraction: 0.003,
            min_fill: 0.3,
            rough_alone: 4.0,
            coarse_factors: vec![4],
            min_interior_share: 0.6,
        }
    }
}

fn median(v: &[f32]) -> f32 {
    let mut s: Vec<f32> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return 0.0;
    }
    let mid = s.len() / 2;
    *s.select_nth_unstable_by(mid, f32::total_cmp).1
}

/// Pixels within `r` of a `true` pixel.
fn dilate(on: &[bool], w: usize, h: usize, r: f32) -> Vec<bool> {
    distance_sq(on, w, h).iter().map(|&d| d <= r * r).collect()
}

/// Smallest coarse image the cues are read on: below it a spall is a few pixels.
const MIN_COARSE_SIDE: u32 = 160;

/// The spall mask of `image`, booleans rows first.
pub fn spalls(image: &RgbImage, p: &SpallParams) -> Vec<bool> {
    let (w, h) = (image.width() as usize, image.height() as usize);
    let mut raw = candidates(image, p, false);
    let mut cand = closing(&raw, w, h, p.close_radius);
    for &k in p.coarse_factors.iter().filter(|&&k| k > 1) {
        let (cw, ch) = (image.width() / k as u32, image.height() / k as u32);
        if cw.min(ch) < MIN_COARSE_SIDE {
            continue;
        }
        let coarse = image::imageops::resize(image, cw, ch, image::imageops::FilterType::Triangle);
        let (cw, ch) = (cw as usize, ch as usize);
        let coarse_raw = candidates(&coarse, p, true);
        let on = closing(&coarse_raw, cw, ch, p.close_radius);
        for i in 0..w * h {
            let (x, y) = ((i % w) / k, (i / w) / k);
            if x < cw && y < ch {
                cand[i] |= on[y * cw + x];
                raw[i] |= coarse_raw[y * cw + x];
            }
        }
    }
    // Fracture that reads smooth in patches is still inside the spall, and its
    // deepest point is often there.
    spall_blobs(&fill_holes(&cand, w, h), &raw, w, h, p)
}

/// A blob's pixel count, box (x0, y0, x1, y1 inclusive), interior pixels and
/// interior pixels where the cues hold.
#[derive(Clone, Copy)]
struct BlobStats {
    size: usize,
    bbox: [usize; 4],
    inner: usize,
    marked: usize,
}

impl BlobStats {
    const EMPTY: BlobStats = BlobStats {
        size: 0,
        bbox: [usize::MAX, usize::MAX, 0, 0],
        inner: 0,
        marked: 0,
    };

    fn boxed(&self) -> usize {
        (self.bbox[2].saturating_sub(self.bbox[0]) + 1)
            * (self.bbox[3].saturating_sub(self.bbox[1]) + 1)
    }
}

/// The blobs of `blobs` that are spalls: large enough, filling enough of their
/// box, and with an interior (pixels farther than 3σ from outside the blob)
/// whose share marked in `cues` is at least `min_interior_share`.
fn spall_blobs(blobs: &[bool], cues: &[bool], w: usize, h: usize, p: &SpallParams) -> Vec<bool> {
    let outside: Vec<bool> = blobs.iter().map(|&b| !b).collect();
    let depth = distance_sq(&outside, w, h);
    let inset = 3.0 * p.sigma;
    let (label, n) = components(blobs, w, h);
    let mut stats = vec![BlobStats::EMPTY; n as usize + 1];
    for (i, &l) in label.iter().enumerate().filter(|(_, l)| **l != 0) {
        let (b, (x, y)) = (&mut stats[l as usize], (i % w, i / w));
        b.size += 1;
        b.bbox = [
            b.bbox[0].min(x),
            b.bbox[1].min(y),
            b.bbox[2].max(x),
            b.bbox[3].max(y),
        ];
        if depth[i] > inset * inset {
            b.inner += 1;
            b.marked += usize::from(cues[i]);
        }
    }
    let min_size = (p.min_fraction * (w * h) as f32).ceil() as usize;
    let keep: Vec<bool> = (stats.iter())
        .map(|b| {
            b.size >= min_size
                && b.size as f32 >= p.min_fill * b.boxed() as f32
                && b.inner > 0
                && b.marked as f32 >= p.min_interior_share * b.inner as f32
        })
        .collect();
    label.iter().map(|&l| l != 0 && keep[l as usize]).collect()
}

/// Grow by `r`, then shrink by `r` (grow the complement): joins candidates.
fn closing(on: &[bool], w: usize, h: usize, r: f32) -> Vec<bool> {
    let outside: Vec<bool> = dilate(on, w, h, r).iter().map(|&g| !g).collect();
    dilate(&outside, w, h, r).iter().map(|&o| !o).collect()
}

/// Pixels where the cues hold: rough and off in colour or brightness, or (at
/// a coarse scale, `coarse`) very rough and not vegetation.
fn candidates(image: &RgbImage, p: &SpallParams, coarse: bool) -> Vec<bool> {
    let (w, h) = (image.width() as usize, image.height() as usize);
    let px: Vec<[f32; 3]> = image
        .pixels()
        .map(|q| [q[0] as f32, q[1] as f32, q[2] as f32].map(|c| c / 255.0))
        .collect();
    let lum: Vec<f32> = px
        .iter()
        .map(|c| 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2])
        .collect();
    let warm: Vec<f32> = px
        .iter()
        .map(|c| (c[0] - c[2]) / (c[0] + c[1] + c[2]).max(1e-3))
        .collect();
    let sq: Vec<f32> = lum.iter().map(|l| l * l).collect();
    let (m, m2) = (gaussian(&lum, w, h, p.sigma), gaussian(&sq, w, h, p.sigma));
    let warm = gaussian(&warm, w, h, p.sigma);
    let std: Vec<f32> = m
        .iter()
        .zip(&m2)
        .map(|(a, b)| (b - a * a).max(0.0).sqrt())
        .collect();
    let (std0, lum0, warm0) = (median(&std).max(1e-3), median(&m).max(1e-3), median(&warm));
    (0..w * h)
        .map(|i| {
            let rough = std[i] / std0;
            let colour =
                (warm[i] - warm0).abs() > p.warmth || (m[i] / lum0 - 1.0).abs() > p.luminance;
            let green = px[i][1] > 1.05 * px[i][0] && px[i][1] > 1.05 * px[i][2];
            (rough > p.texture_ratio && colour) || (coarse && rough > p.rough_alone && !green)
        })
        .collect()
}

/// The class masks of `image` from its crack pixels: spalls found by the
/// detector (none when `cracks_only`), and crack pixels inside a spall given
/// to the spall, whose broken rim is itself a dark edge.
pub(super) fn with_spalls(
    image: &image::RgbImage,
    crack: &[bool],
    params: &SpallParams,
    cracks_only: bool,
) -> super::ClassMasks {
    let (w, h) = image.dimensions();
    let spalling = if cracks_only {
        vec![false; (w * h) as usize]
    } else {
        spalls(image, params)
    };
    let crack: Vec<bool> = crack
        .iter()
        .zip(&spalling)
        .map(|(&c, &s)| c && !s)
        .collect();
    super::ClassMasks {
        crack: crate::raster::from_bool(&crack, w, h),
        spalling: crate::raster::from_bool(&spalling, w, h),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rough_warm_patch_is_a_spall_and_smooth_concrete_is_not() {
        let (w, h) = (80u32, 60u32);
        let mut img = RgbImage::new(w, h);
        for (x, y, px) in img.enumerate_pixels_mut() {
            // Faint, smooth texture everywhere; coarse warm speckle in a disc.
            let base = 140.0 + 3.0 * ((x as f32 * 0.7).sin() + (y as f32 * 0.5).cos());
            let (dx, dy) = (x as f32 - 40.0, y as f32 - 30.0);
            *px = if dx * dx + dy * dy < 144.0 {
                let s = if (x / 2 + y / 2) % 2 == 0 {
                    40.0
                } else {
                    -40.0
                };
                image::Rgb([
                    (base + 25.0 + s) as u8,
                    (base + s) as u8,
                    (base - 25.0 + s) as u8,
                ])
            } else {
                image::Rgb([base as u8, base as u8, (base - 5.0) as u8])
            };
        }
        let m = spalls(&img, &SpallParams::default());
        assert!(m[30 * w as usize + 40], "centre of the patch missed");
        assert!(!m[5 * w as usize + 5], "smooth concrete marked");
    }

    #[test]
    fn a_lit_smooth_face_is_not_a_spall_though_its_outline_is_rough() {
        let (w, h) = (80u32, 60u32);
        let mut img = RgbImage::new(w, h);
        for (x, y, px) in img.enumerate_pixels_mut() {
            let base = 120.0 + 3.0 * ((x as f32 * 0.7).sin() + (y as f32 * 0.5).cos());
            // A face in sunlight: brighter, as smooth as the rest.
            let lit = (20..60).contains(&x) && (12..48).contains(&y);
            let v = if lit { base + 70.0 } else { base } as u8;
            *px = image::Rgb([v, v, v]);
        }
        let m = spalls(&img, &SpallParams::default());
        assert!(!m.iter().any(|&s| s), "the lit face or its outline marked");
        // The same image with the interior test off marks the face: the test decides.
        let loose = SpallParams {
            min_interior_share: 0.0,
            ..SpallParams::default()
        };
        assert!(spalls(&img, &loose)[30 * w as usize + 40]);
    }
}
