//! The "dark thin line" filter: Hessian eigenvalues of the smoothed luminance at
//! a few scales, combined Frangi-style into one scale-normalised ridge response.

use crate::raster::gaussian;

/// Luminance (Rec. 601 weights) of an RGB image in `[0, 1]`.
pub fn luminance(rgb: &image::RgbImage) -> Vec<f32> {
    rgb.pixels()
        .map(|p| (0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32) / 255.0)
        .collect()
}

/// `lum` divided by its local mean (Gaussian, `background_sigma`), so that the
/// response measures relative contrast, not exposure.
pub fn normalised(lum: &[f32], w: usize, h: usize, background_sigma: f32) -> Vec<f32> {
    let mean = gaussian(lum, w, h, background_sigma);
    lum.iter()
        .zip(&mean)
        .map(|(l, m)| l / m.max(0.02))
        .collect()
}

/// The two eigenvalues of the symmetric 2×2 matrix `[[a, b], [b, c]]`, the one
/// of smaller magnitude first.
fn eigen2(a: f32, b: f32, c: f32) -> (f32, f32) {
    let m = 0.5 * (a + c);
    let d = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (l1, l2) = (m - d, m + d);
    if l1.abs() <= l2.abs() {
        (l1, l2)
    } else {
        (l2, l1)
    }
}

/// How much brighter than a line's centre its dimmer side must be, as a share
/// of its brighter side: a line is darker than both sides, while the dark side
/// of a step (an element's edge, a shadow's border) curves like one. Judged on
/// the normalised image and on the image itself: the normalised image dips
/// beside a step, a false line there alone.
const SIDE_BALANCE: f32 = 0.3;

/// Ridge response at one scale of the normalised luminance `norm`: positive
/// where it has a dark line about `2σ` wide (the across-line curvature λ₂ is
/// large and positive, the along-line λ₁ small) that is darker than both of its
/// sides there and in the luminance `lum` itself, scaled by σ² so that scales
/// compare.
pub fn ridge_at_scale(
    norm: &[f32],
    lum: &[f32],
    w: usize,
    h: usize,
    sigma: f32,
    beta: f32,
) -> Vec<f32> {
    let s = gaussian(norm, w, h, sigma);
    let raw = gaussian(lum, w, h, sigma);
    let at = |x: usize, y: usize| s[y * w + x];
    // Whether `img` at (x, y) is darker than both of its points `reach` pixels
    // away along (nx, ny), and the dimmer of them by SIDE_BALANCE of the other.
    let reach = (2.0 * sigma).max(2.0);
    let darker_than_sides = |img: &[f32], x: usize, y: usize, nx: f32, ny: f32| {
        let side = |sign: f32| {
            let px = (x as f32 + sign * reach * nx)
                .round()
                .clamp(0.0, (w - 1) as f32);
            let py = (y as f32 + sign * reach * ny)
                .round()
                .clamp(0.0, (h - 1) as f32);
            img[py as usize * w + px as usize] - img[y * w + x]
        };
        let (a, b) = (side(1.0), side(-1.0));
        a.min(b) > 0.0 && a.min(b) >= SIDE_BALANCE * a.max(b)
    };
    let mut out = vec![0.0; w * h];
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let c = at(x, y);
            let hxx = at(x + 1, y) - 2.0 * c + at(x - 1, y);
            let hyy = at(x, y + 1) - 2.0 * c + at(x, y - 1);
            let hxy =
                0.25 * (at(x + 1, y + 1) - at(x + 1, y - 1) - at(x - 1, y + 1) + at(x - 1, y - 1));
            let (l1, l2) = eigen2(hxx, hxy, hyy);
            if l2 <= 0.0 {
                continue;
            }
            // Across the line: the eigenvector of λ₂.
            let (nx, ny) = if (l2 - hxx).abs() >= (l2 - hyy).abs() {
                (hxy, l2 - hxx)
            } else {
                (l2 - hyy, hxy)
            };
            let norm = nx.hypot(ny);
            if norm > 0.0 {
                let (nx, ny) = (nx / norm, ny / norm);
                if !darker_than_sides(&s, x, y, nx, ny) || !darker_than_sides(&raw, x, y, nx, ny) {
                    continue;
                }
            }
            let rb = l1 / l2;
            out[y * w + x] = sigma * sigma * l2 * (-(rb * rb) / (2.0 * beta * beta)).exp();
        }
    }
    out
}

/// The largest response over `sigmas` ([`ridge_at_scale`]).
pub fn ridge(norm: &[f32], lum: &[f32], w: usize, h: usize, sigmas: &[f32], beta: f32) -> Vec<f32> {
    let mut best = vec![0.0f32; w * h];
    for &sigma in sigmas {
        for (b, r) in best
            .iter_mut()
            .zip(ridge_at_scale(norm, lum, w, h, sigma, beta))
        {
            *b = b.max(r);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dark_line_responds_and_a_bright_one_does_not() {
        let (w, h) = (40, 30);
        let mut dark = vec![1.0f32; w * h];
        let mut bright = vec![1.0f32; w * h];
        for y in 0..h {
            dark[y * w + 20] = 0.5;
            bright[y * w + 20] = 1.5;
        }
        let rd = ridge(&dark, &dark, w, h, &[1.0, 2.0], 0.5);
        let rb = ridge(&bright, &bright, w, h, &[1.0, 2.0], 0.5);
        let (on, off) = (rd[15 * w + 20], rd[15 * w + 5]);
        assert!(on > 0.05 && off < 1e-4, "on {on}, off {off}");
        assert!(rb[15 * w + 20] < 1e-4);
    }

    #[test]
    fn the_dark_side_of_a_step_is_not_a_line() {
        let (w, h) = (40, 30);
        let step: Vec<f32> = (0..w * h)
            .map(|p| if p % w < 20 { 0.5 } else { 1.0 })
            .collect();
        let r = ridge(&step, &step, w, h, &[1.0, 2.0], 0.5);
        let most = r.iter().copied().fold(0.0f32, f32::max);
        assert!(most < 1e-4, "a step responds {most}");
        // Normalised, the step dips on its dark side: a line, but not in the image.
        let norm = normalised(&step, w, h, 12.0);
        let dip = ridge(&norm, &norm, w, h, &[1.0, 2.0], 0.5);
        let most = dip.iter().copied().fold(0.0f32, f32::max);
        assert!(most > 1e-3, "the normalised step responds only {most}");
        let r = ridge(&norm, &step, w, h, &[1.0, 2.0], 0.5);
        let most = r.iter().copied().fold(0.0f32, f32::max);
        assert!(most < 1e-4, "a normalised step responds {most}");
    }
}
