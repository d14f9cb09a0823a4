//! Crack tips followed past where hysteresis stopped: a crack thins towards its
//! tip until its ridge response falls below the low threshold, though it still
//! stands above the image's noise along the way the crack was running.

use crate::raster::{components, tips};

/// Steps from a tip within this angle of its direction may continue it.
const TURN_COS: f64 = 0.64; // about 50°
/// How much of the direction each accepted step adds (the rest is kept).
const STEER: f64 = 0.2;

/// `on` with each crack tip followed through `resp` for at most `max_steps`
/// pixels, one 8-neighbour at a time (the strongest ahead), while the response
/// stays above `floor`; a tip stops where it meets the mask again.
pub fn follow_tips(
    on: &[bool],
    resp: &[f32],
    w: usize,
    h: usize,
    floor: f32,
    max_steps: usize,
) -> Vec<bool> {
    let (label, n) = components(on, w, h);
    let mut out = on.to_vec();
    for tip in tips(&label, n, w) {
        let (mut p, mut dir) = (tip.pixel, tip.out);
        for _ in 0..max_steps {
            let Some((q, step)) = strongest_ahead(p, dir, resp, w, h) else {
                break;
            };
            if resp[q] <= floor || out[q] && label[q] as usize != tip.label {
                break;
            }
            if out[q] {
                // Its own pixels: the axis's end can lie inside the crack's width.
                p = q;
                continue;
            }
            out[q] = true;
            let d = [
                (1.0 - STEER) * dir[0] + STEER * step[0],
                (1.0 - STEER) * dir[1] + STEER * step[1],
            ];
            let len = d[0].hypot(d[1]);
            dir = [d[0] / len, d[1] / len];
            p = q;
        }
    }
    out
}

/// The 8-neighbour of pixel `p` within [`TURN_COS`] of `dir` where `resp` is
/// strongest (the first in rows order of equals), with the unit step to it.
fn strongest_ahead(
    p: usize,
    dir: [f64; 2],
    resp: &[f32],
    w: usize,
    h: usize,
) -> Option<(usize, [f64; 2])> {
    let (x, y) = ((p % w) as i64, (p / w) as i64);
    let inside = |nx: i64, ny: i64| nx >= 0 && ny >= 0 && (nx as usize) < w && (ny as usize) < h;
    (-1..=1i64)
        .flat_map(|dy| (-1..=1i64).map(move |dx| (dx, dy)))
        .filter(|&(dx, dy)| (dx, dy) != (0, 0) && inside(x + dx, y + dy))
        .map(|(dx, dy)| {
            let len = (dx as f64).hypot(dy as f64);
            let q = (y + dy) as usize * w + (x + dx) as usize;
            (q, [dx as f64 / len, dy as f64 / len])
        })
        .filter(|(_, step)| step[0] * dir[0] + step[1] * dir[1] >= TURN_COS)
        .max_by(|a, b| resp[a.0].total_cmp(&resp[b.0]).then(b.0.cmp(&a.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_faint_tip_is_followed_and_flat_noise_is_not_entered() {
        let (w, h) = (80, 20);
        // A horizontal crack strong for 40 pixels, then faint for 25, then gone.
        let resp: Vec<f32> = (0..w * h)
            .map(|p| {
                let (x, y) = (p % w, p / w);
                match (y, x) {
                    (10, 5..45) => 0.05,
                    (10, 45..70) => 0.004,
                    _ => 0.001,
                }
            })
            .collect();
        let on: Vec<bool> = resp.iter().map(|&r| r > 0.02).collect();
        let grown = follow_tips(&on, &resp, w, h, 0.002, 100);
        let row: Vec<bool> = (0..w).map(|x| grown[10 * w + x]).collect();
        assert!(row[5..70].iter().all(|&b| b), "{row:?}");
        assert!(!row[71] && !row[3], "{row:?}");
        assert_eq!(grown.iter().filter(|&&b| b).count(), 65);
    }
}
