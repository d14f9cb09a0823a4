//! The geometric priors of seed equations 6 and 7, from the coarse stage's
//! geometry: local plane fits give prior normals (L_plane), and elongated
//! neighbourhoods give lines the surface should follow (L_line).

use super::background::Background;
use super::camera::Ray;
use super::grad::GradBuf;
use super::grid::VoxelField;
use super::render::{RayGradient, RayScratch, RenderSettings, backward_ray, point, render_ray};
use super::train::TrainView;

/// A surface point and the normal of the plane fitted around it, facing the camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanePrior {
    pub point: [f32; 3],
    pub normal: [f32; 3],
}

/// A ray whose surface point should lie on the line `x0 + s·v`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinePrior {
    pub ray: Ray,
    pub x0: [f32; 3],
    pub v: [f32; 3],
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct GeometryPriors {
    pub plane: Vec<PlanePrior>,
    pub line: Vec<LinePrior>,
}

/// Lattice spacing, pixels, of the coarse depth maps the fits are made on.
const LATTICE: usize = 3;
/// Half-width, lattice cells, of a fit's neighbourhood.
const RADIUS: isize = 2;

impl GeometryPriors {
    /// Renders the coarse field's depth in every view and fits the lattice.
    /// Fits the views' stereo depths, a lattice of `step` pixels.
    pub fn from_depth_priors(views: &[TrainView], step: usize, reach: f32) -> Self {
        let mut out = Self::default();
        for view in views {
            let c = &view.camera;
            let (lw, lh) = (c.width.div_ceil(step), c.height.div_ceil(step));
            let mut lattice = vec![None; lw * lh];
            for &(pixel, t) in &view.depth_prior {
                let (x, y) = (pixel % c.width, pixel / c.width);
                let ray = c.ray(x, y);
                lattice[(y / step) * lw + x / step] = Some((point(&ray, t), ray));
            }
            fit_lattice(&lattice, lw, lh, reach, &mut out);
        }
        out
    }

    pub fn from_coarse(
        field: &VoxelField,
        background: &Background,
        views: &[TrainView],
        settings: &RenderSettings,
    ) -> Self {
        let mut out = Self::default();
        let reach = 3.0 * field.voxel_size();
        for view in views {
            let c = &view.camera;
            let (lw, lh) = (c.width / LATTICE, c.height / LATTICE);
            let mut scratch = RayScratch::default();
            let lattice: Vec<Option<([f32; 3], Ray)>> = (0..lw * lh)
                .map(|k| {
                    let ray = c.ray(
                        (k % lw) * LATTICE + LATTICE / 2,
                        (k / lw) * LATTICE + LATTICE / 2,
                    );
                    let o = render_ray(field, background, None, &ray, settings, 0.5, &mut scratch);
                    (o.opacity > 0.9).then(|| (point(&ray, o.depth), ray))
                })
                .collect();
            fit_lattice(&lattice, lw, lh, reach, &mut out);
        }
        out
    }
}

/// Fits each lattice point's neighbourhood: flat ones give plane priors, thin
/// ones lines.
fn fit_lattice(
    lattice: &[Option<([f32; 3], Ray)>],
    lw: usize,
    lh: usize,
    reach: f32,
    out: &mut GeometryPriors,
) {
    for k in 0..lattice.len() {
        let Some((p, ray)) = lattice[k] else { continue };
        let (x, y) = ((k % lw) as isize, (k / lw) as isize);
        let mut nbrs = Vec::with_capacity(25);
        for dy in -RADIUS..=RADIUS {
            for dx in -RADIUS..=RADIUS {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= lw as isize || ny >= lh as isize {
                    continue;
                }
                if let Some((q, _)) = lattice[ny as usize * lw + nx as usize]
                    && dist(p, q) < reach * (1.0 + dx.abs().max(dy.abs()) as f32)
                {
                    nbrs.push(q);
                }
            }
        }
        if nbrs.len() < 8 {
            continue;
        }
        let (mean, vals, vecs) = pca(&nbrs);
        let total = vals[0] + vals[1] + vals[2];
        if total <= 0.0 {
            continue;
        }
        if vals[0] / total < 0.01 {
            // Smallest axis: the plane normal, turned to face the camera.
            let mut n = vecs[0];
            if dot(n, ray.dir) > 0.0 {
                n = n.map(|x| -x);
            }
            out.plane.push(PlanePrior {
                point: p,
                normal: n,
            });
        } else if vals[2] / total > 0.95 {
            out.line.push(LinePrior {
                ray,
                x0: mean,
                v: vecs[2],
            });
        }
    }
}

/// Adds γ_plane · mean arccos²(n_est · n_prior), n_est = −∇σ/|∇σ| of the raw density.
pub fn add_plane_loss(field: &VoxelField, priors: &[PlanePrior], gamma: f32, grads: &mut GradBuf) {
    if gamma <= 0.0 || priors.is_empty() {
        return;
    }
    let scale = gamma / priors.len() as f32;
    for prior in priors {
        let Some(c) = field.corners(prior.point) else {
            continue;
        };
        let g = field.density_gradient(&c);
        let norm = dot(g, g).sqrt();
        if norm < 1e-6 {
            continue;
        }
        let n = g.map(|x| -x / norm);
        let cos = dot(n, prior.normal).clamp(-0.9999, 0.9999);
        let d_cos = -2.0 * cos.acos() / (1.0 - cos * cos).sqrt();
        // ∂cos/∂g = −(n_prior − cos·n)/|g|.
        let d_g: [f32; 3] =
            [0, 1, 2].map(|k| -d_cos * (prior.normal[k] - cos * n[k]) / norm * scale);
        let wg = field.weight_gradients(&c);
        for (w, &voxel) in wg.iter().zip(&c.voxel) {
            grads.add_density(voxel, dot(*w, d_g));
        }
    }
}

/// Adds γ_line · mean ‖r‖², r = (x − x0) − v vᵀ(x − x0), x the ray's expected surface point.
pub fn add_line_loss(
    field: &VoxelField,
    background: &Background,
    priors: &[LinePrior],
    settings: &RenderSettings,
    gamma: f32,
    grads: &mut GradBuf,
) {
    if gamma <= 0.0 || priors.is_empty() {
        return;
    }
    let scale = gamma / priors.len() as f32;
    let mut scratch = RayScratch::default();
    for prior in priors {
        let out = render_ray(
            field,
            background,
            None,
            &prior.ray,
            settings,
            0.5,
            &mut scratch,
        );
        let x = point(&prior.ray, out.depth);
        let e = [0, 1, 2].map(|k| x[k] - prior.x0[k]);
        let along = dot(e, prior.v);
        let r = [0, 1, 2].map(|k| e[k] - along * prior.v[k]);
        // ∂‖r‖²/∂depth = 2 r · (I − v vᵀ) d = 2 r · d, as r ⟂ v.
        let g = RayGradient {
            depth: 2.0 * dot(r, prior.ray.dir) * scale,
            ..RayGradient::default()
        };
        backward_ray(field, settings, &scratch, &g, grads);
    }
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    dot(d, d).sqrt()
}

/// Mean, eigenvalues (ascending) and unit eigenvectors of the points' covariance.
fn pca(points: &[[f32; 3]]) -> ([f32; 3], [f32; 3], [[f32; 3]; 3]) {
    let n = points.len() as f64;
    let mut mean = [0f64; 3];
    for p in points {
        for k in 0..3 {
            mean[k] += f64::from(p[k]) / n;
        }
    }
    let mut cov = nalgebra::Matrix3::<f64>::zeros();
    for p in points {
        let d = nalgebra::Vector3::new(
            f64::from(p[0]) - mean[0],
            f64::from(p[1]) - mean[1],
            f64::from(p[2]) - mean[2],
        );
        cov += d * d.transpose() / n;
    }
    let eig = nalgebra::SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let vals = order.map(|i| eig.eigenvalues[i] as f32);
    let vecs = order.map(|i| {
        let v = eig.eigenvectors.column(i);
        [v[0] as f32, v[1] as f32, v[2] as f32]
    });
    (mean.map(|m| m as f32), vals, vecs)
}
