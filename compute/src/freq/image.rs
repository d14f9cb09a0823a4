//! The in-memory float image the frequency-domain algorithms and metrics work on.

/// Rec. 601 luma weights of red, green and blue.
pub const LUMA_WEIGHTS: [f32; 3] = [0.299, 0.587, 0.114];

/// A row-major image with interleaved channels, values in `[0, 1]`: pixel `(x, y)`
/// channel `c` is at `(y * width + x) * channels + c`.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageF32 {
    pub width: usize,
    pub height: usize,
    /// 1 (grey) or 3 (RGB); other counts are treated channel by channel where that
    /// makes sense and their luminance is the plain mean.
    pub channels: usize,
    pub data: Vec<f32>,
}

impl ImageF32 {
    /// An image of `value` everywhere.
    pub fn filled(width: usize, height: usize, channels: usize, value: f32) -> Self {
        Self {
            width,
            height,
            channels,
            data: vec![value; width * height * channels],
        }
    }

    /// A one-channel image from per-pixel values. Panics when the length is not
    /// `width * height`.
    pub fn from_grey(width: usize, height: usize, data: Vec<f32>) -> Self {
        assert_eq!(data.len(), width * height, "grey image data length");
        Self {
            width,
            height,
            channels: 1,
            data,
        }
    }

    /// A one-channel image whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn_grey(width: usize, height: usize, f: impl Fn(usize, usize) -> f32) -> Self {
        let data = (0..height)
            .flat_map(|y| (0..width).map(move |x| (x, y)))
            .map(|(x, y)| f(x, y));
        Self::from_grey(width, height, data.collect())
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width * self.height
    }

    /// Index of pixel `(x, y)` channel `c` in `data`.
    pub fn index(&self, x: usize, y: usize, c: usize) -> usize {
        (y * self.width + x) * self.channels + c
    }

    /// Per-pixel luminance: Rec. 601 luma for three channels, the value itself for one,
    /// the channel mean otherwise.
    pub fn luminance(&self) -> Vec<f32> {
        self.data
            .chunks_exact(self.channels.max(1))
            .map(|px| match px.len() {
                3 => px[0] * LUMA_WEIGHTS[0] + px[1] * LUMA_WEIGHTS[1] + px[2] * LUMA_WEIGHTS[2],
                n => px.iter().sum::<f32>() / n as f32,
            })
            .collect()
    }

    /// Channel `c` of every pixel, in pixel order.
    pub fn channel(&self, c: usize) -> Vec<f32> {
        assert!(
            c < self.channels,
            "channel {c} of a {}-channel image",
            self.channels
        );
        self.data
            .iter()
            .skip(c)
            .step_by(self.channels)
            .copied()
            .collect()
    }

    /// Overwrites channel `c` of every pixel from `values` (pixel order).
    pub fn set_channel(&mut self, c: usize, values: &[f32]) {
        assert!(
            c < self.channels,
            "channel {c} of a {}-channel image",
            self.channels
        );
        assert_eq!(values.len(), self.pixel_count(), "channel length");
        for (px, &v) in self.data.chunks_exact_mut(self.channels).zip(values) {
            px[c] = v;
        }
    }

    /// Mean of channel `c`.
    pub fn channel_mean(&self, c: usize) -> f64 {
        let n = self.pixel_count().max(1) as f64;
        self.channel(c).iter().map(|&v| f64::from(v)).sum::<f64>() / n
    }
}
