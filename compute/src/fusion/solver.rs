//! The screened Poisson operator on a node grid (a 7-point graph Laplacian with
//! natural boundaries plus per-cell screening blocks) and a Jacobi-preconditioned
//! conjugate-gradient solve whose reductions run in fixed chunks, so results do not
//! depend on the thread count.

use rayon::prelude::*;

/// Elements per partial sum of a dot product: fixed, so sums are reproducible.
const DOT_CHUNK: usize = 4096;

/// `A = L + S`: `L` the graph Laplacian of the node grid (each node minus its
/// neighbours, no neighbours beyond the faces), `S` the screening blocks, each an
/// 8×8 matrix over the corners of the cell whose lowest node is its key.
pub(crate) struct Operator {
    dims: [usize; 3],
    blocks: Vec<(usize, [f32; 64])>,
    /// Node offsets of a cell's eight corners, in the blocks' order.
    corner_offsets: [usize; 8],
}

impl Operator {
    pub(crate) fn new(dims: [usize; 3], blocks: Vec<(usize, [f32; 64])>) -> Self {
        let (sx, sy) = (dims[0], dims[0] * dims[1]);
        let corner_offsets = std::array::from_fn(|c| (c & 1) + ((c >> 1) & 1) * sx + (c >> 2) * sy);
        Self {
            dims,
            blocks,
            corner_offsets,
        }
    }

    fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// `y = A x`.
    fn apply(&self, x: &[f32], y: &mut [f32]) {
        let [nx, ny, nz] = self.dims;
        y.par_chunks_mut(nx * ny).enumerate().for_each(|(z, slab)| {
            for j in 0..ny {
                for i in 0..nx {
                    let at = (z * ny + j) * nx + i;
                    let centre = x[at];
                    let mut sum = 0.0f32;
                    let mut edge = |other: usize| sum += centre - x[other];
                    if i > 0 {
                        edge(at - 1);
                    }
                    if i + 1 < nx {
                        edge(at + 1);
                    }
                    if j > 0 {
                        edge(at - nx);
                    }
                    if j + 1 < ny {
                        edge(at + nx);
                    }
                    if z > 0 {
                        edge(at - nx * ny);
                    }
                    if z + 1 < nz {
                        edge(at + nx * ny);
                    }
                    slab[j * nx + i] = sum;
                }
            }
        });
        // Screening touches only the cells the points sit in: few, done in order.
        for (base, block) in &self.blocks {
            let local: [f32; 8] = self.corner_offsets.map(|o| x[base + o]);
            for (a, offset) in self.corner_offsets.iter().enumerate() {
                let row = &block[a * 8..a * 8 + 8];
                y[base + offset] += row.iter().zip(&local).map(|(m, v)| m * v).sum::<f32>();
            }
        }
    }

    /// The diagonal of `A`, for the Jacobi preconditioner.
    fn diagonal(&self) -> Vec<f32> {
        let [nx, ny, nz] = self.dims;
        let degree = |i: usize, n: usize| (usize::from(i > 0) + usize::from(i + 1 < n)) as f32;
        let mut diagonal: Vec<f32> = (0..self.len())
            .map(|at| {
                let (i, j, z) = (at % nx, (at / nx) % ny, at / (nx * ny));
                degree(i, nx) + degree(j, ny) + degree(z, nz)
            })
            .collect();
        for (base, block) in &self.blocks {
            for (a, offset) in self.corner_offsets.iter().enumerate() {
                diagonal[base + offset] += block[a * 9];
            }
        }
        diagonal
    }
}

/// A solve's result.
pub(crate) struct Solved {
    pub(crate) x: Vec<f32>,
    pub(crate) iterations: usize,
    pub(crate) relative_residual: f64,
}

/// Solves `A x = b` from `x = 0` until `‖r‖ ≤ tolerance · ‖b‖` or `max_iterations`.
pub(crate) fn conjugate_gradients(
    operator: &Operator,
    b: &[f32],
    max_iterations: usize,
    tolerance: f32,
) -> Solved {
    let n = operator.len();
    let mut x = vec![0.0f32; n];
    let b_norm = dot(b, b).sqrt();
    if b_norm == 0.0 {
        return Solved {
            x,
            iterations: 0,
            relative_residual: 0.0,
        };
    }
    // An empty row (no neighbours, no screening) cannot happen on a ≥2-node axis,
    // but guard the division anyway.
    let inverse_diagonal: Vec<f32> = operator
        .diagonal()
        .into_iter()
        .map(|d| if d > 0.0 { 1.0 / d } else { 1.0 })
        .collect();
    let mut r = b.to_vec();
    let mut z: Vec<f32> = r
        .iter()
        .zip(&inverse_diagonal)
        .map(|(r, m)| r * m)
        .collect();
    let mut p = z.clone();
    let mut q = vec![0.0f32; n];
    let mut rz = dot(&r, &z);
    let mut residual = 1.0;
    let mut iterations = 0;
    while iterations < max_iterations {
        operator.apply(&p, &mut q);
        let pq = dot(&p, &q);
        if pq.is_nan() || pq <= 0.0 {
            break;
        }
        let step = (rz / pq) as f32;
        x.par_iter_mut().zip(&p).for_each(|(x, p)| *x += step * p);
        r.par_iter_mut().zip(&q).for_each(|(r, q)| *r -= step * q);
        iterations += 1;
        residual = dot(&r, &r).sqrt() / b_norm;
        if residual <= f64::from(tolerance) {
            break;
        }
        z.par_iter_mut()
            .zip(&r)
            .zip(&inverse_diagonal)
            .for_each(|((z, r), m)| *z = r * m);
        let rz_next = dot(&r, &z);
        let beta = (rz_next / rz) as f32;
        rz = rz_next;
        p.par_iter_mut()
            .zip(&z)
            .for_each(|(p, z)| *p = z + beta * *p);
    }
    Solved {
        x,
        iterations,
        relative_residual: residual,
    }
}

/// `a · b` in f64, summed chunk by chunk in a fixed order.
fn dot(a: &[f32], b: &[f32]) -> f64 {
    let partial: Vec<f64> = a
        .par_chunks(DOT_CHUNK)
        .zip(b.par_chunks(DOT_CHUNK))
        .map(|(a, b)| {
            a.iter()
                .zip(b)
                .map(|(x, y)| f64::from(*x) * f64::from(*y))
                .sum()
        })
        .collect();
    partial.iter().sum()
}
