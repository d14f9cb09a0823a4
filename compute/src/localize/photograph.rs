//! The twin seen through a reference photograph: the twin's geometry at the
//! camera asked for, coloured by the photograph taken nearest it, re-projected
//! through the twin's depth (image-based rendering). A later epoch looks far
//! more like an earlier photograph of the same station than like a render of
//! a field that is still fog where one view saw it; and for a camera a few
//! decimetres from the photograph's, an error in the twin's depth moves the
//! re-projected pixel by only about f · baseline · error / depth², a fraction
//! of a pixel at 260 px, 0.2 m, 0.6 m and 8 m.

use super::ReferenceView;
use crate::field::PinholeCamera;
use crate::freq::ImageF32;
use crate::reconstruct::RenderedView;
use crate::update::dilate;
use crate::vec3::{dot, length};

/// A photograph of an earlier epoch with its known camera.
#[derive(Clone, Copy, Debug)]
pub struct Photograph<'a> {
    pub camera: &'a PinholeCamera,
    /// RGB or grey, 0–1, the camera's size.
    pub image: &'a ImageF32,
}

/// Which photographs stand in for the twin's colours, and how near they must be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhotographChoice {
    /// Farthest camera centre from the one asked for, metres.
    pub max_distance_m: f64,
    /// Largest angle between the two forward axes, degrees.
    pub max_angle_deg: f64,
    /// Pixels this near the part the photograph does not reach keep no world
    /// point: a patch across that edge pairs half a render with a whole
    /// photograph, and its peak leans to one side (the analytic wall of the
    /// update tests, 7 cm between station and camera: 16 → 7 mm off).
    pub edge_margin_px: usize,
}

impl Default for PhotographChoice {
    fn default() -> Self {
        // Re-flown stations sit centimetres apart; a neighbouring station of the
        // synthetic bridge is 2.4 m off, where parallax outgrows the search.
        Self {
            max_distance_m: 1.5,
            max_angle_deg: 20.0,
            edge_margin_px: 8,
        }
    }
}

/// Index of the photograph whose camera is nearest `camera` among those within
/// `choice`'s distance and angle, `None` when none is.
pub fn nearest_photograph(
    cameras: &[PinholeCamera],
    camera: &PinholeCamera,
    choice: &PhotographChoice,
) -> Option<usize> {
    let (centre, forward) = (camera.centre(), camera.forward());
    let min_cos = choice.max_angle_deg.to_radians().cos();
    cameras
        .iter()
        .enumerate()
        .filter(|(_, c)| dot(c.forward(), forward) >= min_cos)
        .map(|(i, c)| {
            (
                i,
                length(std::array::from_fn(|k| c.centre()[k] - centre[k])),
            )
        })
        .filter(|&(_, d)| d <= choice.max_distance_m)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

impl Photograph<'_> {
    /// Per pixel of `camera`, whose rendered expected `depth` places what it
    /// shows: whether this photograph does not see that point, so that the
    /// render's own colour stands there in [`ReferenceView::through_photograph`].
    pub fn unreached(&self, camera: &PinholeCamera, depth: &[f32]) -> Vec<bool> {
        let mut sample = vec![0.0f32; self.image.channels];
        (0..depth.len())
            .map(|p| !self.colour_at(camera, p, depth[p], &mut sample))
            .collect()
    }

    /// This photograph's colour, into `out`, of what pixel `p` of `camera`
    /// shows at `t` metres along its ray; false where it does not see there.
    fn colour_at(&self, camera: &PinholeCamera, p: usize, t: f32, out: &mut [f32]) -> bool {
        let ray = camera.ray(p % camera.width, p / camera.width);
        // No depth (nothing in the box): the direction alone, as for the sky.
        let t = if t.is_finite() && t > 0.0 { t } else { 1e6 };
        let world = std::array::from_fn(|k| f64::from(ray.origin[k] + t * ray.dir[k]));
        self.camera
            .project(world)
            .is_some_and(|(u, v, _)| bilinear(self.image, u - 0.5, v - 0.5, out))
    }
}

impl ReferenceView {
    /// The twin at `camera` (`rendered` there by [`crate::reconstruct::render_view`],
    /// or by [`crate::reconstruct::render_geometry`] with its colours filled in
    /// where [`Photograph::unreached`] says) with each pixel's colour taken from
    /// `photo` where the pixel's rendered depth projects into it; the render's
    /// own colour elsewhere. World points
    /// are [`ReferenceView::from_rendered`]'s, but none within `edge_margin_px`
    /// of where the photograph does not reach.
    pub fn through_photograph(
        camera: &PinholeCamera,
        rendered: RenderedView,
        photo: Photograph<'_>,
        min_opacity: f32,
        edge_margin_px: usize,
    ) -> Self {
        let mut view = Self::from_rendered(camera, rendered, min_opacity);
        let channels = view.image.channels;
        let depth = view
            .colour_depth
            .as_deref()
            .expect("a render keeps its depth");
        let mut sample = vec![0.0f32; photo.image.channels];
        let mut unreached = vec![true; depth.len()];
        for (p, &t) in depth.iter().enumerate() {
            if !photo.colour_at(camera, p, t, &mut sample) {
                continue;
            }
            unreached[p] = false;
            let out = &mut view.image.data[p * channels..(p + 1) * channels];
            match (sample.len(), channels) {
                (a, b) if a == b => out.copy_from_slice(&sample),
                (1, _) => out.fill(sample[0]),
                _ => out.fill(luminance(&sample)),
            }
        }
        let (w, h) = (camera.width, camera.height);
        let near_edge = dilate(&unreached, w, h, edge_margin_px);
        for (p, _) in near_edge.iter().enumerate().filter(|(_, e)| **e) {
            view.coords[p] = None;
            if let Some(s) = view.surface.as_mut() {
                s[p] = None;
            }
        }
        view
    }
}

fn luminance(rgb: &[f32]) -> f32 {
    crate::freq::LUMA_WEIGHTS
        .iter()
        .zip(rgb)
        .map(|(w, c)| w * c)
        .sum()
}

/// Every channel of `image` at fractional pixel index `(x, y)` into `out`;
/// false outside the pixel centres' hull.
pub(super) fn bilinear(image: &ImageF32, x: f64, y: f64, out: &mut [f32]) -> bool {
    let (w, h) = (image.width, image.height);
    if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f64 && y <= (h - 1) as f64) {
        return false;
    }
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (ax, ay) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    for (c, o) in out.iter_mut().enumerate() {
        let at = |x: usize, y: usize| image.data[image.index(x, y, c)];
        let top = at(x0, y0) * (1.0 - ax) + at(x1, y0) * ax;
        let bottom = at(x0, y1) * (1.0 - ax) + at(x1, y1) * ax;
        *o = top * (1.0 - ay) + bottom * ay;
    }
    true
}

#[cfg(test)]
#[path = "photograph_tests.rs"]
mod tests;
