//! Patch smoothness of rendered depth, after RegNeRF's patch regulariser, in
//! the form that leaves planes alone: the second difference of inverse z-depth,
//! which is affine in pixel coordinates on any plane, so a slanted wall costs
//! nothing and fog blobs in front of it do. Weak texture constrains depth only
//! at edges; this carries it across the uniform faces between them. Each term
//! is weighted down where the image itself changes (an edge).

/// Loss and ∂loss/∂(inverse depth) of one `size × size` patch, row-major.
///
/// Each run of three neighbours along a row or a column adds
/// `weight · e · (s₀ − 2s₁ + s₂)² / s₁²` (relative, so near and far patches
/// weigh alike), `e = exp(−(|l₀ − l₁| + |l₁ − l₂|) / edge_sigma)` from the
/// image luminance `luma`. `s₁` is held constant in the denominator (a
/// normalisation, not part of what is fitted).
pub fn patch_smoothness(
    inv_depth: &[f32],
    luma: &[f32],
    size: usize,
    weight: f32,
    edge_sigma: f32,
) -> (f32, Vec<f32>) {
    debug_assert_eq!(inv_depth.len(), size * size);
    debug_assert_eq!(luma.len(), size * size);
    let mut grad = vec![0f32; inv_depth.len()];
    let mut loss = 0f32;
    let mut term = |i: [usize; 3]| {
        let s = i.map(|k| inv_depth[k]);
        if s[1] <= 0.0 {
            return;
        }
        let l = i.map(|k| luma[k]);
        let edge = (-((l[0] - l[1]).abs() + (l[1] - l[2]).abs()) / edge_sigma).exp();
        let w = weight * edge / (s[1] * s[1]);
        let r = s[0] - 2.0 * s[1] + s[2];
        loss += w * r * r;
        for (k, c) in i.iter().zip([1.0, -2.0, 1.0]) {
            grad[*k] += 2.0 * w * r * c;
        }
    };
    for a in 0..size {
        for b in 0..size.saturating_sub(2) {
            term([a * size + b, a * size + b + 1, a * size + b + 2]);
            term([b * size + a, (b + 1) * size + a, (b + 2) * size + a]);
        }
    }
    (loss, grad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slanted_plane_costs_nothing_and_a_bump_does() {
        // 1/z of a plane is affine in pixel coordinates.
        let plane: Vec<f32> = (0..16)
            .map(|k| 0.1 + 0.01 * (k % 4) as f32 + 0.004 * (k / 4) as f32)
            .collect();
        let flat = vec![0.5f32; 16];
        let (loss, grad) = patch_smoothness(&plane, &flat, 4, 1.0, 0.05);
        assert!(loss < 1e-9, "{loss}");
        assert!(grad.iter().all(|g| g.abs() < 1e-5));
        let mut bump = plane.clone();
        bump[5] *= 1.3;
        assert!(patch_smoothness(&bump, &flat, 4, 1.0, 0.05).0 > 1e-3);
    }

    #[test]
    fn an_image_edge_lowers_the_cost_of_a_depth_step() {
        let step: Vec<f32> = (0..16).map(|k| if k % 4 < 2 { 0.1 } else { 0.2 }).collect();
        let flat = vec![0.5f32; 16];
        let edge: Vec<f32> = (0..16).map(|k| if k % 4 < 2 { 0.2 } else { 0.8 }).collect();
        let smooth = patch_smoothness(&step, &flat, 4, 1.0, 0.05).0;
        let at_edge = patch_smoothness(&step, &edge, 4, 1.0, 0.05).0;
        assert!(at_edge < 1e-3 * smooth, "{at_edge} vs {smooth}");
    }

    #[test]
    fn the_gradient_matches_finite_differences() {
        let s: Vec<f32> = (0..16).map(|k| 0.1 + 0.02 * ((k * 7) % 5) as f32).collect();
        let luma: Vec<f32> = (0..16).map(|k| 0.4 + 0.01 * (k % 3) as f32).collect();
        let (_, grad) = patch_smoothness(&s, &luma, 4, 1.0, 0.05);
        for k in 0..16 {
            let h = 1e-3;
            // The normalisation s₁² is frozen, so differentiate with it fixed.
            let frozen = |x: &[f32]| -> f32 {
                let mut l = 0.0;
                for a in 0..4 {
                    for b in 0..2 {
                        for i in [
                            [a * 4 + b, a * 4 + b + 1, a * 4 + b + 2],
                            [b * 4 + a, (b + 1) * 4 + a, (b + 2) * 4 + a],
                        ] {
                            let e = (-((luma[i[0]] - luma[i[1]]).abs()
                                + (luma[i[1]] - luma[i[2]]).abs())
                                / 0.05)
                                .exp();
                            let r = x[i[0]] - 2.0 * x[i[1]] + x[i[2]];
                            l += e * r * r / (s[i[1]] * s[i[1]]);
                        }
                    }
                }
                l
            };
            let (mut up, mut down) = (s.clone(), s.clone());
            up[k] += h;
            down[k] -= h;
            let fd = (frozen(&up) - frozen(&down)) / (2.0 * h);
            assert!(
                (fd - grad[k]).abs() <= 1e-2 * fd.abs().max(1.0),
                "{k}: {fd} vs {}",
                grad[k]
            );
        }
    }
}
