//! One instance measured inside a window around it. Every measure looks at
//! most a few pixels beyond the instance (the spall's reference ring reaches
//! [`RING_OUTER`](super::RING_OUTER) pixels, the crack surround's Gaussian
//! three of its σ), so a window with a wider margin gives the figures of the
//! whole frame at a cost that follows the instance's size, not the frame's: a
//! megapixel close-up with hundreds of candidate components stays cheap.

use super::camera::{PinholeCamera, WorldMap};

/// Pixels kept around an instance's box: past the spall ring and the
/// surround's Gaussian, plus the footprint's one-pixel neighbours.
pub const MARGIN: usize = 16;

const _: () = assert!(MARGIN as f32 > super::RING_OUTER + 2.0);
const _: () = assert!(MARGIN as f32 > 3.0 * super::photometric::SURROUND_SIGMA + 2.0);

/// A rectangle of a frame: its top-left pixel and size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    pub x0: usize,
    pub y0: usize,
    pub width: usize,
    pub height: usize,
}

impl Window {
    /// `pixel_box` (x0, y0, x1, y1, exclusive) grown by `MARGIN` and kept
    /// inside a `width × height` frame.
    pub fn around(pixel_box: [usize; 4], width: usize, height: usize) -> Self {
        let (x0, y0) = (
            pixel_box[0].saturating_sub(MARGIN),
            pixel_box[1].saturating_sub(MARGIN),
        );
        let (x1, y1) = (
            (pixel_box[2] + MARGIN).min(width),
            (pixel_box[3] + MARGIN).min(height),
        );
        Self {
            x0,
            y0,
            width: x1.saturating_sub(x0),
            height: y1.saturating_sub(y0),
        }
    }

    /// The window's values of a rows-first raster `full` that is `full_width` wide.
    pub fn crop<T: Copy>(&self, full: &[T], full_width: usize) -> Vec<T> {
        (self.y0..self.y0 + self.height)
            .flat_map(|y| {
                let row = y * full_width + self.x0;
                full[row..row + self.width].iter().copied()
            })
            .collect()
    }

    pub fn map(&self, map: &WorldMap) -> WorldMap {
        WorldMap {
            width: self.width,
            height: self.height,
            points: self.crop(&map.points, map.width),
            valid: self.crop(&map.valid, map.width),
        }
    }

    /// The camera of the window's pixels: the principal point moves with it.
    pub fn camera(&self, cam: &PinholeCamera) -> PinholeCamera {
        PinholeCamera {
            width: self.width as u32,
            height: self.height as u32,
            cx: cam.cx - self.x0 as f64,
            cy: cam.cy - self.y0 as f64,
            ..cam.clone()
        }
    }

    pub fn image(&self, image: &image::RgbImage) -> image::RgbImage {
        image::imageops::crop_imm(
            image,
            self.x0 as u32,
            self.y0 as u32,
            self.width as u32,
            self.height as u32,
        )
        .to_image()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_keeps_its_margin_inside_the_frame() {
        let win = Window::around([3, 40, 10, 50], 100, 60);
        assert_eq!(
            win,
            Window {
                x0: 0,
                y0: 24,
                width: 26,
                height: 36
            }
        );
        let full: Vec<usize> = (0..100 * 60).collect();
        let cut = win.crop(&full, 100);
        assert_eq!(cut.len(), 26 * 36);
        assert_eq!((cut[0], cut[27]), (24 * 100, 25 * 100 + 1));
    }
}
