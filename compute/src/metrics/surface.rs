//! Area-uniform, seeded point samples of a triangle mesh's surface, so a
//! reconstructed mesh can be scored against ground-truth points.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use twinvault_schema::Mesh;

/// Total triangle area of `mesh`, square metres.
pub fn surface_area(mesh: &Mesh) -> f64 {
    (0..mesh.triangles.len())
        .map(|t| triangle_area(&corners(mesh, t)))
        .sum()
}

/// About one sample per `spacing²` of surface (`round(area / spacing²)`, at least 1),
/// each on a triangle drawn with probability ∝ its area at a uniform point inside
/// it. The same mesh, spacing and seed always give the same points. Panics unless
/// `spacing > 0`.
pub fn sample_mesh_surface(mesh: &Mesh, spacing: f64, seed: u64) -> Vec<[f64; 3]> {
    assert!(spacing > 0.0, "sample spacing {spacing} must be positive");
    let mut cumulative = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0;
    for t in 0..mesh.triangles.len() {
        total += triangle_area(&corners(mesh, t));
        cumulative.push(total);
    }
    if total <= 0.0 {
        return Vec::new();
    }
    let count = ((total / (spacing * spacing)).round() as usize).max(1);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let target = rng.gen_range(0.0..total);
            let t = cumulative
                .partition_point(|&c| c <= target)
                .min(cumulative.len() - 1);
            let [a, b, c] = corners(mesh, t);
            // Square-root warping makes (s, t) uniform over the triangle.
            let (r1, r2): (f64, f64) = (rng.r#gen::<f64>().sqrt(), rng.r#gen());
            let (wa, wb, wc) = (1.0 - r1, r1 * (1.0 - r2), r1 * r2);
            [0, 1, 2].map(|k| wa * a[k] + wb * b[k] + wc * c[k])
        })
        .collect()
}

fn corners(mesh: &Mesh, t: usize) -> [[f64; 3]; 3] {
    mesh.triangles[t].map(|i| mesh.positions[i as usize].map(f64::from))
}

fn triangle_area([a, b, c]: &[[f64; 3]; 3]) -> f64 {
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let cross = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    0.5 * (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two disjoint right triangles in `z = 0`: legs 1 (area ½) at x ∈ [0, 1] and
    /// legs √3 (area 3/2) at x ∈ [2, 2 + √3].
    fn two_triangles() -> Mesh {
        let s = 3f32.sqrt();
        Mesh {
            positions: vec![
                [0., 0., 0.],
                [1., 0., 0.],
                [0., 1., 0.],
                [2., 0., 0.],
                [2. + s, 0., 0.],
                [2., s, 0.],
            ],
            normals: Vec::new(),
            triangles: vec![[0, 1, 2], [3, 4, 5]],
        }
    }

    #[test]
    fn samples_are_spread_by_area_and_lie_on_the_surface() {
        let mesh = two_triangles();
        assert!((surface_area(&mesh) - 2.0).abs() < 1e-6);
        let points = sample_mesh_surface(&mesh, 0.01, 5);
        assert_eq!(points.len(), 20_000);
        let small = points.iter().filter(|p| p[0] < 1.5).count() as f64 / points.len() as f64;
        assert!(
            (small - 0.25).abs() < 0.015,
            "share on the small triangle {small}"
        );
        for p in &points {
            assert_eq!(p[2], 0.0);
            let (x, y) = if p[0] < 1.5 {
                (p[0], p[1])
            } else {
                (p[0] - 2.0, p[1])
            };
            let leg = if p[0] < 1.5 { 1.0 } else { 3f64.sqrt() };
            assert!(
                x >= -1e-9 && y >= -1e-9 && x + y <= leg + 1e-6,
                "{p:?} off its triangle"
            );
        }
    }

    #[test]
    fn samples_are_uniform_within_a_triangle() {
        // Within the unit right triangle, the part with x + y < 1/√2 holds half the area.
        let mut mesh = two_triangles();
        mesh.triangles.truncate(1);
        let points = sample_mesh_surface(&mesh, 0.005, 8);
        let inner = points
            .iter()
            .filter(|p| p[0] + p[1] < std::f64::consts::FRAC_1_SQRT_2)
            .count();
        assert!((inner as f64 / points.len() as f64 - 0.5).abs() < 0.015);
    }

    #[test]
    fn sampling_is_deterministic_per_seed() {
        let mesh = Mesh::plane(4, 2.0, 1.0);
        assert_eq!(
            sample_mesh_surface(&mesh, 0.1, 3),
            sample_mesh_surface(&mesh, 0.1, 3)
        );
        assert_ne!(
            sample_mesh_surface(&mesh, 0.1, 3),
            sample_mesh_surface(&mesh, 0.1, 4)
        );
        assert_eq!(sample_mesh_surface(&mesh, 0.1, 3).len(), 400);
        assert!(sample_mesh_surface(&Mesh::default(), 0.1, 3).is_empty());
    }
}
