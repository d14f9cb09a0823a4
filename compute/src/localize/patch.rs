//! Normalised cross-correlation of square feature patches: a template cut from
//! one plane, scored against any position of another.

use super::spatial::Plane;

/// A feature patch whose standard deviation is below this carries no structure
/// to match (contrast-normalised features have unit deviation on texture).
const MIN_FEATURE_STD: f32 = 0.1;
/// A mean-subtracted square patch of one plane, to correlate against others.
pub struct Template {
    values: Vec<f32>,
    norm: f32,
    radius: isize,
}

impl Template {
    pub fn new(plane: &Plane, cx: isize, cy: isize, radius: usize) -> Option<Self> {
        let r = radius as isize;
        let mut values: Vec<f32> = (-r..=r)
            .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy)))
            .map(|(dx, dy)| plane.at(cx + dx, cy + dy))
            .collect();
        let mean = values.iter().sum::<f32>() / values.len() as f32;
        values.iter_mut().for_each(|v| *v -= mean);
        let norm = values.iter().map(|v| v * v).sum::<f32>().sqrt();
        let floor = MIN_FEATURE_STD * (values.len() as f32).sqrt();
        (norm >= floor).then_some(Self {
            values,
            norm,
            radius: r,
        })
    }

    /// NCC with the patch of `plane` centred at `(cx, cy)`; `None` when that centre
    /// is outside the plane or the patch is flat.
    pub fn score(&self, plane: &Plane, cx: isize, cy: isize) -> Option<f32> {
        if cx < 0 || cy < 0 || cx >= plane.width as isize || cy >= plane.height as isize {
            return None;
        }
        let r = self.radius;
        let (mut sum, mut sum_sq, mut cross) = (0.0f32, 0.0f32, 0.0f32);
        let inside =
            cx >= r && cy >= r && cx + r < plane.width as isize && cy + r < plane.height as isize;
        if inside {
            // Whole rows as slices: no clamping, and the loop vectorises.
            let side = (2 * r + 1) as usize;
            for (row, values) in (cy - r..=cy + r).zip(self.values.chunks_exact(side)) {
                let start = row as usize * plane.width + (cx - r) as usize;
                for (&a, &b) in values.iter().zip(&plane.data[start..start + side]) {
                    sum += b;
                    sum_sq += b * b;
                    cross += a * b;
                }
            }
        } else {
            let mut k = 0;
            for dy in -r..=r {
                for dx in -r..=r {
                    let b = plane.at(cx + dx, cy + dy);
                    sum += b;
                    sum_sq += b * b;
                    cross += self.values[k] * b;
                    k += 1;
                }
            }
        }
        let n = self.values.len() as f32;
        let var = sum_sq - sum * sum / n;
        let floor = MIN_FEATURE_STD * MIN_FEATURE_STD * n;
        (var >= floor).then(|| cross / (self.norm * var.sqrt()))
    }
}
