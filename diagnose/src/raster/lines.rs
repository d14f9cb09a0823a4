//! Straight features among a mask's components: each component's line fit,
//! the dashed lines whose pieces lie on one line, and the mask without them.

use super::{LabelSets, components};

/// A component this long (pixels along its main axis) or longer whose pixels
/// lie within this RMS (pixels) of one line is a straight feature (a formwork
/// joint, a drip groove, an edge), not a crack: a 4-pixel band has an RMS of 1.15.
pub const STRAIGHT_EXTENT_PX: f32 = 60.0;
pub const STRAIGHT_RMS_PX: f32 = 1.2;

/// A straight component at least this long (pixels) may be a piece of a
/// dashed line; a shorter one is too round to have a direction.
pub const FRAGMENT_MIN_PX: f32 = 12.0;
/// Two pieces lie on one line when their pixels together are straight to
/// [`STRAIGHT_RMS_PX`] along a line within this sine (about 6°) of each one's
/// own direction, however far apart: a joint that the segmenter sees only in
/// pieces, where its band is too wide for the ridge filter.
const COLINEAR_SIN: f32 = 0.1;
/// The most pieces [`merge_colinear`] pairs up, longest first: a mask with
/// more straight bits than this is texture, not a few joints.
const MAX_PIECES: usize = 2000;

/// A set of pixels' moments: count and sums of x, y, x², y², xy.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Moments([f64; 6]);

impl Moments {
    pub(super) fn add(&mut self, x: f64, y: f64) {
        for (s, v) in self.0.iter_mut().zip([1.0, x, y, x * x, y * y, x * y]) {
            *s += v;
        }
    }

    fn plus(&self, other: &Moments) -> Moments {
        Moments(std::array::from_fn(|k| self.0[k] + other.0[k]))
    }

    /// The centre, the unit main axis, and the variances along and across it.
    pub(super) fn axis(&self) -> ([f64; 2], [f64; 2], f64, f64) {
        let s = &self.0;
        let c = s[0].max(1.0);
        let (mx, my) = (s[1] / c, s[2] / c);
        let (sxx, syy, sxy) = (s[3] / c - mx * mx, s[4] / c - my * my, s[5] / c - mx * my);
        // The covariance's eigenvalues, and the larger one's eigenvector.
        let (half, d) = (
            0.5 * (sxx + syy),
            (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt(),
        );
        let (along, across) = (half + d, (half - d).max(0.0));
        let dir = if sxy != 0.0 {
            [sxy, along - sxx]
        } else if sxx >= syy {
            [1.0, 0.0]
        } else {
            [0.0, 1.0]
        };
        let len = dir[0].hypot(dir[1]);
        ([mx, my], [dir[0] / len, dir[1] / len], along, across)
    }
}

/// Each label's [`Moments`] (index 0, the background, empty).
fn moments(label: &[u32], n: u32, w: usize) -> Vec<Moments> {
    let mut m = vec![Moments::default(); n as usize + 1];
    for (p, &l) in label.iter().enumerate().filter(|(_, l)| **l != 0) {
        m[l as usize].add((p % w) as f64, (p / w) as f64);
    }
    m
}

/// A component's pixels fitted by one line (their main axis): its unit
/// direction, the length along it, the RMS distance across it (pixels),
/// and the two pixels farthest along it either way (rows-first indices).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    pub dir: [f32; 2],
    pub extent: f32,
    pub across_rms: f32,
    pub ends: [usize; 2],
}

impl LineFit {
    /// At least `extent` long with its pixels within `rms` of the axis.
    pub fn is_straight(&self, extent: f32, rms: f32) -> bool {
        self.extent >= extent && self.across_rms <= rms
    }
}

/// Each component's [`LineFit`] (`label`, `n` as from [`components`]; index 0,
/// the background, is a zero fit).
pub fn line_fits(label: &[u32], n: u32, w: usize) -> Vec<LineFit> {
    fits_of(label, w, &moments(label, n, w))
}

/// [`line_fits`] from the labels' moments `m` (as [`moments`] gives them).
fn fits_of(label: &[u32], w: usize, m: &[Moments]) -> Vec<LineFit> {
    let axes: Vec<_> = m.iter().map(Moments::axis).collect();
    let xy = |p: usize| ((p % w) as f64, (p / w) as f64);
    let mut ends = vec![[(f64::INFINITY, 0usize), (f64::NEG_INFINITY, 0usize)]; m.len()];
    for (p, &l) in label.iter().enumerate().filter(|(_, l)| **l != 0) {
        let ((x, y), (c, dir, ..)) = (xy(p), axes[l as usize]);
        let t = (x - c[0]) * dir[0] + (y - c[1]) * dir[1];
        let e = &mut ends[l as usize];
        if t < e[0].0 {
            e[0] = (t, p);
        }
        if t > e[1].0 {
            e[1] = (t, p);
        }
    }
    (axes.iter().zip(&ends))
        .map(|(&(_, dir, along, across), e)| LineFit {
            dir: [dir[0] as f32, dir[1] as f32],
            // A uniform segment of length L has variance L²/12 along it.
            extent: (12.0 * along).sqrt() as f32,
            across_rms: across.sqrt() as f32,
            ends: [e[0].1, e[1].1],
        })
        .collect()
}

/// `label` (with `n` components) with the straight pieces ([`FRAGMENT_MIN_PX`]
/// long, straight to [`STRAIGHT_RMS_PX`]) that lie on one line under one
/// label, numbered from 1 in the order of their lowest old label. Pieces join
/// nearest first, and only while the joined pixels stay straight along a line
/// within `COLINEAR_SIN` of each part's own: two parallel dashed lines stay two.
pub fn merge_colinear(label: &[u32], n: u32, w: usize) -> (Vec<u32>, u32) {
    let mut m = moments(label, n, w);
    let fits = fits_of(label, w, &m);
    let mut pieces: Vec<usize> = (1..=n as usize)
        .filter(|&i| fits[i].is_straight(FRAGMENT_MIN_PX, STRAIGHT_RMS_PX))
        .collect();
    // Pairs cost quadratic time and memory: only the longest pieces pair up.
    pieces.sort_by(|&a, &b| fits[b].extent.total_cmp(&fits[a].extent).then(a.cmp(&b)));
    pieces.truncate(MAX_PIECES);
    pieces.sort_unstable();
    let centres: Vec<[f64; 2]> = m.iter().map(|m| m.axis().0).collect();
    let mut pairs: Vec<(f64, usize, usize)> = (pieces.iter().enumerate())
        .flat_map(|(k, &i)| pieces[k + 1..].iter().map(move |&j| (i, j)))
        .map(|(i, j)| {
            let (a, b) = (centres[i], centres[j]);
            ((b[0] - a[0]).hypot(b[1] - a[1]), i, j)
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let cross = |a: [f64; 2], b: [f64; 2]| (a[0] * b[1] - a[1] * b[0]).abs();
    let mut sets = LabelSets::new(n);
    for (_, i, j) in pairs {
        let (a, b) = (sets.root(i), sets.root(j));
        if a == b {
            continue;
        }
        // `m` holds each set's moments at its root.
        let joined = m[a].plus(&m[b]);
        let (_, dir, _, across) = joined.axis();
        let along_both = cross(dir, m[a].axis().1) <= f64::from(COLINEAR_SIN)
            && cross(dir, m[b].axis().1) <= f64::from(COLINEAR_SIN);
        if along_both && across.sqrt() <= f64::from(STRAIGHT_RMS_PX) {
            sets.join(a, b);
            m[a.min(b)] = joined;
        }
    }
    sets.relabel(label)
}

/// `on` without the straight features that `straight` holds for: each
/// component's [`LineFit`], a dashed line's pieces fitted as one
/// ([`merge_colinear`]).
pub fn drop_straight(
    on: &[bool],
    w: usize,
    h: usize,
    straight: impl Fn(&LineFit) -> bool,
) -> Vec<bool> {
    let (label, n) = components(on, w, h);
    let (label, n) = merge_colinear(&label, n, w);
    let gone: Vec<bool> = line_fits(&label, n, w).iter().map(straight).collect();
    label.iter().map(|&l| l != 0 && !gone[l as usize]).collect()
}

#[cfg(test)]
mod tests {
    use super::super::segment_mask as segments;
    use super::*;

    #[test]
    fn a_line_fit_finds_a_slanted_band_and_its_ends() {
        let (w, h) = (40, 30);
        // A band 2 pixels thick from (2, 3) to (31, 22): slope 19/29.
        let on: Vec<bool> = (0..w * h)
            .map(|p| {
                let (x, y) = ((p % w) as f64, (p / w) as f64);
                let off = (y - 3.0) - (x - 2.0) * 19.0 / 29.0;
                (2.0..=31.0).contains(&x) && (0.0..2.0).contains(&off)
            })
            .collect();
        let (label, n) = components(&on, w, h);
        assert_eq!(n, 1);
        let fit = line_fits(&label, n, w)[1];
        let length = 29.0f32.hypot(19.0);
        assert!(
            (fit.extent - length).abs() < 2.0,
            "{fit:?} against {length}"
        );
        assert!(fit.across_rms < 1.0, "{fit:?}");
        let ends: Vec<(usize, usize)> = fit.ends.iter().map(|&p| (p % w, p / w)).collect();
        assert!(
            ends.iter().any(|&(x, _)| x == 2) && ends.iter().any(|&(x, _)| x == 31),
            "{ends:?}"
        );
        assert!(fit.is_straight(30.0, 1.2) && !fit.is_straight(40.0, 1.2));
        // Bent into an L, the same pixels are no longer one line.
        let mut bent = on.clone();
        (0..w * h).for_each(|p| bent[p] |= p % w == 31 && p / w < 22);
        let (label, n) = components(&bent, w, h);
        assert!(!line_fits(&label, n, w)[1].is_straight(30.0, 1.2));
        assert!(
            drop_straight(&on, w, h, |f| f.is_straight(30.0, 1.2))
                .iter()
                .all(|&b| !b)
        );
    }

    #[test]
    fn a_dashed_line_is_one_straight_feature_and_a_zigzag_is_not() {
        let (w, h) = (260, 60);
        let long = |f: &LineFit| f.is_straight(STRAIGHT_EXTENT_PX, STRAIGHT_RMS_PX);
        // Five dashes 30 pixels long with 15-pixel gaps, on a slight slope.
        let dashes: Vec<_> = (0..5)
            .map(|k| {
                let x0 = 10.0 + 45.0 * f64::from(k);
                (x0, 20.0 + 0.05 * x0, x0 + 30.0, 20.0 + 0.05 * (x0 + 30.0))
            })
            .collect();
        let on = segments(w, h, 1.0, &dashes);
        let (label, n) = components(&on, w, h);
        assert_eq!(n, 5);
        assert!(line_fits(&label, n, w)[1..].iter().all(|f| !long(f)));
        assert_eq!(merge_colinear(&label, n, w).1, 1);
        assert!(drop_straight(&on, w, h, long).iter().all(|&b| !b));
        // The same dashes alternately 6 pixels off the line are separate pieces.
        let offset: Vec<_> = (dashes.iter().enumerate())
            .map(|(k, &(x0, y0, x1, y1))| {
                let dy = if k % 2 == 0 { 0.0 } else { 6.0 };
                (x0, y0 + dy, x1, y1 + dy)
            })
            .collect();
        let on = segments(w, h, 1.0, &offset);
        let (label, n) = components(&on, w, h);
        assert_eq!(
            merge_colinear(&label, n, w).1,
            2,
            "the upper and the lower row"
        );
        assert!(
            drop_straight(&on, w, h, long).iter().all(|&b| !b),
            "each row is a line"
        );
        // Three dashes 100 pixels apart on one line are one; the last one
        // 5 pixels off that line stays apart.
        let dash = |x: f64, y: f64| (x, y, x + 20.0, y);
        for (last_y, want) in [(10.0, 1), (15.0, 2)] {
            let on = segments(
                w,
                h,
                1.0,
                &[dash(5.0, 10.0), dash(115.0, 10.0), dash(225.0, last_y)],
            );
            let (label, n) = components(&on, w, h);
            assert_eq!(
                merge_colinear(&label, n, w).1,
                want,
                "last dash at y {last_y}"
            );
        }
        // A crack of straight pieces that turn by 20° each way is not a line.
        let mut zigzag = Vec::new();
        let (mut x, mut y) = (10.0, 30.0);
        for k in 0..8 {
            let a = if k % 2 == 0 { 0.35f64 } else { -0.35 };
            let (nx, ny) = (x + 28.0 * a.cos(), y + 28.0 * a.sin());
            zigzag.push((x, y, nx, ny));
            (x, y) = (nx + 3.0 * a.cos(), ny + 3.0 * a.sin());
        }
        let on = segments(w, h, 1.0, &zigzag);
        let (label, n) = components(&on, w, h);
        assert!(n >= 2, "the pieces are apart");
        assert_eq!(merge_colinear(&label, n, w).1, n);
        assert_eq!(drop_straight(&on, w, h, long), on);
    }
}
