//! Raster helpers shared by segmentation, evaluation and measurement: masks,
//! Gaussian smoothing, the exact Euclidean distance transform, connected
//! components, the straight lines among them (`lines`) and the pieces whose
//! tips face each other (`links`).

use image::GrayImage;

mod lines;
mod links;

pub use lines::{
    FRAGMENT_MIN_PX, LineFit, STRAIGHT_EXTENT_PX, STRAIGHT_RMS_PX, drop_straight, line_fits,
    merge_colinear,
};
pub use links::{Tip, link_facing_tips, tips};

/// A defect mask: one byte per pixel, 255 = defect, 0 = background.
pub type Mask = GrayImage;

/// Value of a mask pixel that is defect.
pub const ON: u8 = 255;

/// The mask's pixels as booleans, rows first.
pub fn to_bool(mask: &Mask) -> Vec<bool> {
    mask.as_raw().iter().map(|&v| v >= 128).collect()
}

/// A mask from booleans, rows first.
pub fn from_bool(on: &[bool], w: u32, h: u32) -> Mask {
    let px = on.iter().map(|&b| if b { ON } else { 0 }).collect();
    Mask::from_raw(w, h, px).expect("mask buffer has w*h pixels")
}

/// Separable Gaussian blur of a `w × h` float image, edges clamped.
pub fn gaussian(src: &[f32], w: usize, h: usize, sigma: f32) -> Vec<f32> {
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f32 = k.iter().sum();
    let k: Vec<f32> = k.iter().map(|v| v / sum).collect();
    let clamp = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            tmp[y * w + x] = (-r..=r)
                .map(|i| k[(i + r) as usize] * src[y * w + clamp(x as isize + i, w)])
                .sum();
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            out[y * w + x] = (-r..=r)
                .map(|i| k[(i + r) as usize] * tmp[clamp(y as isize + i, h) * w + x])
                .sum();
        }
    }
    out
}

/// Stands for "no seed" in the 1-D transform: larger than any squared distance
/// of an image, small enough that f64 keeps `q²` beside it exact.
const FAR: f64 = 1e12;

/// 1-D squared distance transform of `f` (Felzenszwalb & Huttenlocher's lower envelope).
fn edt_1d(f: &[f64], out: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let fq = f[q] + (q * q) as f64;
        let mut s;
        loop {
            let p = v[k];
            s = (fq - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
            if s <= z[k] {
                k -= 1;
            } else {
                break;
            }
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, o) in out.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let d = q as f64 - v[k] as f64;
        *o = (d * d + f[v[k]]).min(FAR);
    }
}

/// Squared Euclidean distance (pixels²) from every pixel to the nearest `true`
/// pixel of `seed`; infinity everywhere when `seed` has none.
pub fn distance_sq(seed: &[bool], w: usize, h: usize) -> Vec<f32> {
    let mut g: Vec<f64> = seed.iter().map(|&s| if s { 0.0 } else { FAR }).collect();
    let n = w.max(h);
    let (mut v, mut z) = (vec![0usize; n], vec![0f64; n + 1]);
    let (mut col, mut out) = (vec![0f64; n], vec![0f64; n]);
    for x in 0..w {
        for y in 0..h {
            col[y] = g[y * w + x];
        }
        edt_1d(&col[..h], &mut out[..h], &mut v, &mut z);
        for y in 0..h {
            g[y * w + x] = out[y];
        }
    }
    for y in 0..h {
        col[..w].copy_from_slice(&g[y * w..(y + 1) * w]);
        edt_1d(&col[..w], &mut out[..w], &mut v, &mut z);
        g[y * w..(y + 1) * w].copy_from_slice(&out[..w]);
    }
    g.into_iter()
        .map(|d| if d >= FAR { f32::INFINITY } else { d as f32 })
        .collect()
}

/// 8-connected components of `on`: a label per pixel (0 = background, 1.. = component)
/// and the number of components.
pub fn components(on: &[bool], w: usize, h: usize) -> (Vec<u32>, u32) {
    let mut label = vec![0u32; w * h];
    let mut next = 0;
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !on[start] || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        while let Some(p) = stack.pop() {
            let (x, y) = ((p % w) as isize, (p / w) as isize);
            for (dx, dy) in NEIGHBOURS_8 {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                    continue;
                }
                let q = ny as usize * w + nx as usize;
                if on[q] && label[q] == 0 {
                    label[q] = next;
                    stack.push(q);
                }
            }
        }
    }
    (label, next)
}

/// Components of `on` with pixels less than `gap` apart joined: a label per
/// pixel of `on` (0 elsewhere) and the number of groups.
pub fn grouped_components(on: &[bool], w: usize, h: usize, gap: f32) -> (Vec<u32>, u32) {
    let reach = 0.5 * gap;
    let grown: Vec<bool> = distance_sq(on, w, h)
        .iter()
        .map(|&d| d <= reach * reach)
        .collect();
    let (label, n) = components(&grown, w, h);
    let label = label
        .iter()
        .zip(on)
        .map(|(&l, &o)| if o { l } else { 0 })
        .collect();
    (label, n)
}

/// Disjoint sets of the labels `0..=n` (union-find); a set's root is always
/// its lowest label, so a relabelling does not depend on the order of joins.
struct LabelSets {
    parent: Vec<usize>,
}

impl LabelSets {
    fn new(n: u32) -> Self {
        LabelSets {
            parent: (0..=n as usize).collect(),
        }
    }

    fn root(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }

    fn join(&mut self, i: usize, j: usize) {
        let (a, b) = (self.root(i), self.root(j));
        self.parent[a.max(b)] = a.min(b);
    }

    /// `label` with each set under one label, numbered from 1 in the order of
    /// the sets' lowest labels; and how many there are.
    fn relabel(mut self, label: &[u32]) -> (Vec<u32>, u32) {
        let n = self.parent.len() - 1;
        let mut renumber = vec![0u32; n + 1];
        let mut next = 0;
        for i in 1..=n {
            let r = self.root(i);
            renumber[i] = if r == i {
                next += 1;
                next
            } else {
                renumber[r]
            };
        }
        (label.iter().map(|&l| renumber[l as usize]).collect(), next)
    }
}

/// `on` with its holes filled: background regions that do not reach the
/// image's edge (4-connected, so a diagonal gap in a ring does not open it).
pub fn fill_holes(on: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut outside = vec![false; w * h];
    let mut stack: Vec<usize> = (0..w * h)
        .filter(|&p| {
            let (x, y) = (p % w, p / w);
            !on[p] && (x == 0 || y == 0 || x + 1 == w || y + 1 == h)
        })
        .collect();
    for &p in &stack {
        outside[p] = true;
    }
    while let Some(p) = stack.pop() {
        let (x, y) = (p % w, p / w);
        let next = [
            (x > 0).then(|| p - 1),
            (x + 1 < w).then(|| p + 1),
            (y > 0).then(|| p - w),
            (y + 1 < h).then(|| p + w),
        ];
        for q in next.into_iter().flatten() {
            if !on[q] && !outside[q] {
                outside[q] = true;
                stack.push(q);
            }
        }
    }
    outside.iter().map(|&o| !o).collect()
}

/// The 8 neighbour offsets `(dx, dy)`.
pub const NEIGHBOURS_8: [(isize, isize); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// `on` without its 8-connected components smaller than `min_pixels`.
pub fn remove_small(on: &[bool], w: usize, h: usize, min_pixels: usize) -> Vec<bool> {
    let (label, n) = components(on, w, h);
    let mut size = vec![0usize; n as usize + 1];
    for &l in &label {
        size[l as usize] += 1;
    }
    label
        .iter()
        .map(|&l| l != 0 && size[l as usize] >= min_pixels)
        .collect()
}

/// A `w × h` mask of the pixels within `half` of the segments `(x0, y0, x1, y1)`.
#[cfg(test)]
fn segment_mask(w: usize, h: usize, half: f64, segs: &[(f64, f64, f64, f64)]) -> Vec<bool> {
    (0..w * h)
        .map(|p| {
            let (x, y) = ((p % w) as f64, (p / w) as f64);
            segs.iter().any(|&(x0, y0, x1, y1)| {
                let (dx, dy) = (x1 - x0, y1 - y0);
                let t = (((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
                (x - x0 - t * dx).hypot(y - y0 - t * dy) <= half
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_transform_is_exact_on_a_small_grid() {
        let (w, h) = (7, 5);
        let mut seed = vec![false; w * h];
        seed[2 * w + 1] = true;
        seed[4 * w + 6] = true;
        let d = distance_sq(&seed, w, h);
        for y in 0..h {
            for x in 0..w {
                let brute = [(1, 2), (6, 4)]
                    .iter()
                    .map(|&(sx, sy): &(i32, i32)| {
                        ((x as i32 - sx).pow(2) + (y as i32 - sy).pow(2)) as f32
                    })
                    .fold(f32::INFINITY, f32::min);
                assert_eq!(d[y * w + x], brute, "pixel ({x}, {y})");
            }
        }
        assert!(
            distance_sq(&[false; 4], 2, 2)
                .iter()
                .all(|v| v.is_infinite())
        );
    }

    #[test]
    fn small_components_go_and_large_ones_stay() {
        let (w, h) = (6, 3);
        let mut on = vec![false; w * h];
        on[0] = true; // a single pixel
        for x in 2..6 {
            on[w + x] = true; // four in a row
        }
        let kept = remove_small(&on, w, h, 3);
        assert!(!kept[0]);
        assert_eq!(kept.iter().filter(|&&b| b).count(), 4);
        assert_eq!(components(&on, w, h).1, 2);
        let (label, n) = grouped_components(&on, w, h, 100.0);
        assert_eq!(n, 1);
        assert!(label.iter().zip(&on).all(|(&l, &o)| (l == 1) == o));
    }

    #[test]
    fn a_ring_is_filled_and_a_bay_open_to_the_edge_is_not() {
        let (w, h) = (7, 5);
        // A ring around (2, 2), and a C open to the right edge around (5, 2).
        let on: Vec<bool> = (0..w * h)
            .map(|p| {
                let (x, y) = (p % w, p / w);
                let ring = (1..=3).contains(&x) && (1..=3).contains(&y) && (x, y) != (2, 2);
                let bay = (4..=6).contains(&x) && (y == 1 || y == 3) || (x == 4 && y == 2);
                ring || bay
            })
            .collect();
        let filled = fill_holes(&on, w, h);
        assert!(filled[2 * w + 2], "the ring's hole");
        assert!(!filled[2 * w + 5] && !filled[2 * w + 6], "the bay");
        assert_eq!(
            filled.iter().filter(|&&b| b).count(),
            on.iter().filter(|&&b| b).count() + 1
        );
    }
}
