//! What a ray sees when it leaves the field's box: a learned environment map
//! over directions (sky, far ground), so distant scenery is not painted onto
//! the box's walls as false geometry.

use super::grid::sigmoid;

/// Channels of the background: RGB and the auxiliary luminance.
pub const BG_CHANNELS: usize = 4;

/// A latitude–longitude map of raw colours, bilinear in direction.
#[derive(Clone, Debug, PartialEq)]
pub struct Background {
    pub width: usize,
    pub height: usize,
    /// `(row * width + col) * BG_CHANNELS + c`, raw (before the sigmoid).
    pub data: Vec<f32>,
}

/// Cells and weights of one direction's bilinear lookup.
#[derive(Clone, Copy, Debug)]
pub struct BgTaps {
    pub cell: [u32; 4],
    pub weight: [f32; 4],
}

impl Background {
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0.0; width * height * BG_CHANNELS],
        }
    }

    /// Every direction starts at `rgb` (each in (0, 1)), its luminance as the
    /// auxiliary channel.
    pub fn uniform(width: usize, height: usize, rgb: [f32; 3]) -> Self {
        let luma = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2];
        let raw = [rgb[0], rgb[1], rgb[2], luma].map(|c| {
            let c = c.clamp(1e-3, 1.0 - 1e-3);
            (c / (1.0 - c)).ln()
        });
        Self {
            width,
            height,
            data: raw.repeat(width * height),
        }
    }

    /// The lookup for a unit direction (+Z up).
    pub fn taps(&self, dir: [f32; 3]) -> BgTaps {
        let lon = dir[1].atan2(dir[0]) / std::f32::consts::TAU + 0.5;
        let lat = dir[2].clamp(-1.0, 1.0).acos() / std::f32::consts::PI;
        let u = lon * self.width as f32 - 0.5;
        let v = (lat * self.height as f32 - 0.5).clamp(0.0, (self.height - 1) as f32);
        let (u0, v0) = (u.floor(), v.floor());
        let (fu, fv) = (u - u0, v - v0);
        let w = self.width as i64;
        // Longitude wraps around; latitude clamps at the poles.
        let col = |c: i64| c.rem_euclid(w) as usize;
        let (c0, c1) = (col(u0 as i64), col(u0 as i64 + 1));
        let r0 = v0 as usize;
        let r1 = (r0 + 1).min(self.height - 1);
        BgTaps {
            cell: [
                r0 * self.width + c0,
                r0 * self.width + c1,
                r1 * self.width + c0,
                r1 * self.width + c1,
            ]
            .map(|c| c as u32),
            weight: [
                (1.0 - fu) * (1.0 - fv),
                fu * (1.0 - fv),
                (1.0 - fu) * fv,
                fu * fv,
            ],
        }
    }

    /// Activated colour (RGB + auxiliary) in direction `taps`.
    pub fn colour(&self, taps: &BgTaps) -> [f32; BG_CHANNELS] {
        let mut raw = [0f32; BG_CHANNELS];
        for (cell, w) in taps.cell.iter().zip(taps.weight) {
            let o = *cell as usize * BG_CHANNELS;
            for (c, r) in raw.iter_mut().enumerate() {
                *r += w * self.data[o + c];
            }
        }
        raw.map(sigmoid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_uniform_background_is_its_colour_in_every_direction() {
        let bg = Background::uniform(8, 4, [0.98, 0.5, 0.2]);
        for dir in [[1.0, 0.0, 0.0], [0.0, -0.6, 0.8], [0.0, 0.0, -1.0]] {
            let c = bg.colour(&bg.taps(dir));
            for (got, want) in
                c.iter()
                    .zip([0.98, 0.5, 0.2, 0.299 * 0.98 + 0.587 * 0.5 + 0.114 * 0.2])
            {
                assert!((got - want).abs() < 1e-5, "{dir:?}: {c:?}");
            }
        }
    }
}
