//! Crack pieces joined across a gap that their tips face: a crack that crosses
//! a joint's dark band loses its pixels there, farther apart than a plain gap.

use super::lines::Moments;
use super::{LabelSets, line_fits};

/// A piece's pixels within this distance of its tip give the tip's direction.
const TIP_RADIUS_PX: f64 = 24.0;
/// A piece shorter than this (pixels) is too short for its tips to point.
const TIP_MIN_EXTENT_PX: f32 = 24.0;

/// A piece's tip: its label, its pixel (rows-first index and position) and
/// the unit direction pointing out of the piece there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tip {
    pub label: usize,
    pub pixel: usize,
    pub at: [f64; 2],
    pub out: [f64; 2],
}

/// The two tips of each piece of `label` (with `n` components) at least
/// `TIP_MIN_EXTENT_PX` long: the ends of its main axis, each pointing the
/// way the piece's pixels within `TIP_RADIUS_PX` of it run out.
pub fn tips(label: &[u32], n: u32, w: usize) -> Vec<Tip> {
    let fits = line_fits(label, n, w);
    let xy = |p: usize| [(p % w) as f64, (p / w) as f64];
    let dist = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]).hypot(b[1] - a[1]);
    let long = |l: usize| fits[l].extent >= TIP_MIN_EXTENT_PX;
    // The moments of each long piece's pixels near each of its two tips.
    let mut around = vec![[Moments::default(); 2]; n as usize + 1];
    for (p, &l) in label.iter().enumerate().filter(|(_, l)| **l != 0) {
        let (l, q) = (l as usize, xy(p));
        if !long(l) {
            continue;
        }
        for (k, &end) in fits[l].ends.iter().enumerate() {
            if dist(q, xy(end)) <= TIP_RADIUS_PX {
                around[l][k].add(q[0], q[1]);
            }
        }
    }
    (1..=n as usize)
        .filter(|&l| long(l))
        .flat_map(|l| (0..2).map(move |k| (l, k)))
        .map(|(l, k)| {
            let (centre, dir, ..) = around[l][k].axis();
            let (pixel, at) = (fits[l].ends[k], xy(fits[l].ends[k]));
            // The axis turned to point from the tip's neighbourhood out through the tip.
            let outward = (at[0] - centre[0]) * dir[0] + (at[1] - centre[1]) * dir[1] >= 0.0;
            let s = if outward { 1.0 } else { -1.0 };
            Tip {
                label: l,
                pixel,
                at,
                out: [s * dir[0], s * dir[1]],
            }
        })
        .collect()
}

/// `label` (with `n` components) with the pieces joined whose tips face each
/// other: each tip's outward direction within `max_angle_deg` of the line to
/// the other tip, and `near(a, b)` true for the two tips' pixels (the caller's
/// gap, in pixels or on the surface). Labels are renumbered from 1.
pub fn link_facing_tips(
    label: &[u32],
    n: u32,
    w: usize,
    max_angle_deg: f64,
    near: impl Fn(usize, usize) -> bool,
) -> (Vec<u32>, u32) {
    let tips = tips(label, n, w);
    let dist = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]).hypot(b[1] - a[1]);
    let min_cos = max_angle_deg.to_radians().cos();
    let mut sets = LabelSets::new(n);
    for (k, a) in tips.iter().enumerate() {
        for b in tips[k + 1..].iter().filter(|b| b.label != a.label) {
            let d = dist(a.at, b.at);
            let g = [(b.at[0] - a.at[0]) / d, (b.at[1] - a.at[1]) / d];
            let facing = a.out[0] * g[0] + a.out[1] * g[1] >= min_cos
                && -(b.out[0] * g[0] + b.out[1] * g[1]) >= min_cos;
            if d > 0.0 && facing && near(a.pixel, b.pixel) {
                sets.join(a.label, b.label);
            }
        }
    }
    sets.relabel(label)
}

#[cfg(test)]
mod tests {
    use super::super::{components, segment_mask};
    use super::*;

    /// A `w × h` mask of strokes 3 pixels wide along the segments `(x0, y0, x1, y1)`.
    fn strokes(w: usize, h: usize, segs: &[(f64, f64, f64, f64)]) -> Vec<bool> {
        segment_mask(w, h, 1.5, segs)
    }

    fn linked(on: &[bool], w: usize, h: usize, max_gap: f64) -> u32 {
        let (label, n) = components(on, w, h);
        let gap = |a: usize, b: usize| {
            let (ax, ay, bx, by) = (a % w, a / w, b % w, b / w);
            (ax as f64 - bx as f64).hypot(ay as f64 - by as f64) <= max_gap
        };
        link_facing_tips(&label, n, w, 30.0, gap).1
    }

    #[test]
    fn pieces_whose_tips_face_each_other_across_a_gap_are_one() {
        let (w, h) = (200, 120);
        // A slanted crack broken by a 30-pixel gap, as where it crosses a joint.
        let broken = strokes(
            w,
            h,
            &[(10.0, 10.0, 70.0, 50.0), (95.0, 67.0, 160.0, 110.0)],
        );
        assert_eq!(components(&broken, w, h).1, 2);
        assert_eq!(linked(&broken, w, h, 40.0), 1);
        assert_eq!(linked(&broken, w, h, 20.0), 2, "the gap is beyond reach");
        // Side by side, 30 pixels apart: their tips point past each other.
        let parallel = strokes(w, h, &[(10.0, 20.0, 90.0, 20.0), (10.0, 50.0, 90.0, 50.0)]);
        assert_eq!(linked(&parallel, w, h, 40.0), 2);
        // A piece pointing at the middle of another's side: a T, not a continuation.
        let tee = strokes(
            w,
            h,
            &[(20.0, 60.0, 180.0, 60.0), (100.0, 90.0, 100.0, 115.0)],
        );
        assert_eq!(linked(&tee, w, h, 40.0), 2);
    }
}
