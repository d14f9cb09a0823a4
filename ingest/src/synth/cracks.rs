//! Cracks: centrelines drawn in a box face's `(u, v)` coordinates, generated as a
//! damped random walk of 2 cm steps, that lengthen from their origin and widen
//! with time. They are surface markings (no modelled depth) shaded by coverage:
//! the fraction of a pixel's footprint the crack's width covers.

use super::defects::Appear;
use super::rng::{Rng, tag};

/// What a scene asks for: a crack on a box face, its start and heading in `(u, v)`.
#[derive(Clone, Debug)]
pub struct CrackSpec {
    pub id: u16,
    pub part: usize,
    pub face: u8,
    pub start: [f64; 2],
    pub heading: f64,
    /// The `(u, v)` box the crack may grow in (it stops at the box's edge).
    pub bounds: [[f64; 2]; 2],
    pub appear: Appear,
}

/// A crack's whole life: its full-grown centreline and growth law.
#[derive(Clone, Debug)]
pub struct CrackPlan {
    pub spec: CrackSpec,
    pub month0: Option<u32>,
    /// Centreline in `(u, v)`, metres; the crack grows from `path[0]`.
    pub path: Vec<[f64; 2]>,
    pub length0: f64,
    pub length_rate: f64,
    pub width0: f64,
    pub width_rate: f64,
}

/// One straight piece of a crack's visible centreline.
#[derive(Clone, Copy, Debug)]
pub struct Seg {
    pub a: [f64; 2],
    pub b: [f64; 2],
    /// Arc length at `a`.
    pub s0: f64,
}

/// A crack as it is at one epoch.
#[derive(Clone, Debug)]
pub struct CrackState {
    pub id: u16,
    pub part: usize,
    pub face: u8,
    pub length: f64,
    pub width_max: f64,
    pub segs: Vec<Seg>,
    bbox: [[f64; 2]; 2],
}

/// Width tapers linearly from the origin to a fifth of it at the tip.
const TIP_WIDTH: f64 = 0.2;

impl CrackState {
    pub fn width_at(&self, s: f64) -> f64 {
        self.width_max * (1.0 - (1.0 - TIP_WIDTH) * (s / self.length).clamp(0.0, 1.0))
    }

    /// The centreline point at arc length `s` (clamped to the visible crack).
    pub fn point_at(&self, s: f64) -> [f64; 2] {
        let Some(seg) = self
            .segs
            .iter()
            .rev()
            .find(|g| g.s0 <= s)
            .or(self.segs.first())
        else {
            return [0.0; 2];
        };
        let (dx, dy) = (seg.b[0] - seg.a[0], seg.b[1] - seg.a[1]);
        let t = ((s - seg.s0) / (dx * dx + dy * dy).sqrt().max(1e-12)).clamp(0.0, 1.0);
        [seg.a[0] + t * dx, seg.a[1] + t * dy]
    }

    pub fn mean_width(&self) -> f64 {
        self.width_max * (1.0 + TIP_WIDTH) / 2.0
    }

    /// Fraction of a pixel footprint of size `f` (metres on the surface) at
    /// `(u, v)` that the crack covers: the 1-D overlap of the crack's width with
    /// the footprint across the crack, so a crack a tenth of a pixel wide darkens
    /// the pixel by a tenth of the contrast.
    pub fn coverage(&self, u: f64, v: f64, f: f64) -> f64 {
        let m = f + self.width_max;
        if u < self.bbox[0][0] - m
            || u > self.bbox[0][1] + m
            || v < self.bbox[1][0] - m
            || v > self.bbox[1][1] + m
        {
            return 0.0;
        }
        let (mut best_d, mut best_s) = (f64::INFINITY, 0.0);
        for seg in &self.segs {
            let (dx, dy) = (seg.b[0] - seg.a[0], seg.b[1] - seg.a[1]);
            let len2 = dx * dx + dy * dy;
            let t = (((u - seg.a[0]) * dx + (v - seg.a[1]) * dy) / len2.max(1e-18)).clamp(0.0, 1.0);
            let (px, py) = (seg.a[0] + t * dx - u, seg.a[1] + t * dy - v);
            let d = (px * px + py * py).sqrt();
            if d < best_d {
                best_d = d;
                best_s = seg.s0 + t * len2.sqrt();
            }
        }
        line_coverage(best_d, self.width_at(best_s), f)
    }
}

/// Overlap of a line of width `w` whose centre is `d` from the pixel centre with
/// a box footprint of size `f`, as a fraction of the footprint.
pub fn line_coverage(d: f64, w: f64, f: f64) -> f64 {
    let lo = (d - w / 2.0).max(-f / 2.0);
    let hi = (d + w / 2.0).min(f / 2.0);
    ((hi - lo) / f).clamp(0.0, 1.0)
}

pub fn plan_crack(seed: u64, epochs: &[u32], s: &CrackSpec) -> CrackPlan {
    let mut rng = Rng::new(&[seed, tag::CRACK, u64::from(s.id)]);
    let length0 = rng.range(0.30, 0.45);
    let length_rate = rng.range(0.020, 0.035);
    let width0 = rng.range(0.00015, 0.00025);
    let width_rate = rng.range(0.000020, 0.000035);
    // Long enough to keep growing for two years; drawn in 2 cm steps whose
    // heading wanders (a damped random walk) the way real cracks meander.
    let full = length0 + 24.0 * length_rate;
    let step = 0.02;
    let (mut p, mut dev) = (s.start, 0.0f64);
    let mut path = vec![p];
    for _ in 0..(full / step).ceil() as usize {
        dev = 0.75 * dev + 0.22 * rng.normal();
        let h = s.heading + dev;
        let next = [p[0] + step * h.cos(), p[1] + step * h.sin()];
        if (0..2).any(|k| next[k] < s.bounds[k][0] || next[k] > s.bounds[k][1]) {
            break;
        }
        p = next;
        path.push(p);
    }
    CrackPlan {
        spec: s.clone(),
        month0: s.appear.month(epochs),
        path,
        length0,
        length_rate,
        width0,
        width_rate,
    }
}

pub fn crack_state(p: &CrackPlan, length: f64, width_max: f64) -> CrackState {
    let mut segs = Vec::new();
    let mut s = 0.0;
    for w in p.path.windows(2) {
        let seg_len = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        if s >= length {
            break;
        }
        let t = ((length - s) / seg_len).min(1.0);
        let b = [
            w[0][0] + t * (w[1][0] - w[0][0]),
            w[0][1] + t * (w[1][1] - w[0][1]),
        ];
        segs.push(Seg { a: w[0], b, s0: s });
        s += seg_len * t;
    }
    let mut bbox = [[f64::INFINITY, f64::NEG_INFINITY]; 2];
    for seg in &segs {
        for q in [seg.a, seg.b] {
            for k in 0..2 {
                bbox[k] = [bbox[k][0].min(q[k]), bbox[k][1].max(q[k])];
            }
        }
    }
    CrackState {
        id: p.spec.id,
        part: p.spec.part,
        face: p.spec.face,
        length: s,
        width_max,
        segs,
        bbox,
    }
}
