//! Triangles that no view sees: the back sheet of each opaque layer (its
//! density falls through the level again a layer's thickness behind the front)
//! and matter hidden behind it, which no image constrains.

use twinvault_schema::Mesh;

use crate::field::PinholeCamera;

/// The triangles whose centroid some view sees: it projects inside the image
/// and lies within `tolerance` metres of that view's rendered distance there
/// (`distances`: one per pixel, along the pixel's ray, row-major).
pub fn keep_seen_triangles(mesh: &Mesh, views: &[(PinholeCamera, &[f32])], tolerance: f32) -> Mesh {
    let seen = |t: usize| {
        let tri = mesh.triangles[t];
        let c: [f64; 3] = std::array::from_fn(|k| {
            tri.iter()
                .map(|&v| f64::from(mesh.positions[v as usize][k]))
                .sum::<f64>()
                / 3.0
        });
        views.iter().any(|(cam, distances)| {
            let Some((pixel, _)) = cam.pixel_of(c) else {
                return false;
            };
            let o = cam.centre();
            let d = ((c[0] - o[0]).powi(2) + (c[1] - o[1]).powi(2) + (c[2] - o[2]).powi(2)).sqrt();
            (d - f64::from(distances[pixel])).abs() <= f64::from(tolerance)
        })
    };
    super::keep_triangles(mesh, seen)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sheet_behind_the_seen_one_goes_and_the_seen_one_stays() {
        // Two small squares facing the camera, at y = 4 (seen) and y = 4.3 (behind).
        let mut mesh = Mesh::default();
        for y in [4.0f32, 4.3] {
            let base = mesh.positions.len() as u32;
            mesh.positions.extend([
                [-0.2, y, -0.2],
                [0.2, y, -0.2],
                [0.2, y, 0.2],
                [-0.2, y, 0.2],
            ]);
            mesh.triangles
                .extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
        }
        let cam = crate::field::facing_y([0.0; 3], 20.0, 20, 20);
        // What the front square renders as: its distance along each pixel's ray.
        let distances: Vec<f32> = (0..cam.width * cam.height)
            .map(|p| 4.0 / cam.ray(p % cam.width, p / cam.width).dir[1])
            .collect();
        let kept = keep_seen_triangles(&mesh, &[(cam, &distances)], 0.1);
        assert_eq!(kept.triangles.len(), 2);
        assert!(kept.positions.iter().all(|p| p[1] == 4.0));
    }
}
