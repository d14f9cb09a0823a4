//! Gaussian filtering in a d-dimensional feature space (pixel position, or
//! position and colour) in time linear in the pixels: the permutohedral
//! lattice of Adams, Baek and Davis (2010). Each point is splatted onto the
//! d+1 vertices of its enclosing simplex, the lattice is blurred along each
//! of its d+1 axes with a [1 2 1] kernel, and values are sliced back with the
//! same barycentric weights.

use std::collections::HashMap;

/// A lattice built for one set of feature vectors, reusable for any values.
#[derive(Debug)]
pub struct Lattice {
    d: usize,
    /// Per point, its d+1 (vertex index, weight) pairs.
    splats: Vec<(u32, f32)>,
    /// Per vertex and axis, the vertex one step − and + along it (`u32::MAX`: none).
    neighbours: Vec<[u32; 2]>,
    vertices: usize,
}

impl Lattice {
    /// Builds the lattice of `points` (each `d` features, already divided by
    /// the kernel's standard deviation per feature).
    pub fn new(points: &[f32], d: usize) -> Self {
        assert!(
            d >= 1 && points.len().is_multiple_of(d),
            "features of {d} dimensions"
        );
        let n = points.len() / d;
        // Scaling so the lattice's blur has unit standard deviation per feature.
        let scale: Vec<f32> = (0..d)
            .map(|i| {
                let (i, d) = (i as f32, d as f32);
                (d + 1.0) * (2.0f32 / 3.0).sqrt() / ((i + 1.0) * (i + 2.0)).sqrt()
            })
            .collect();
        let mut index: HashMap<Vec<i32>, u32> = HashMap::with_capacity(n);
        let mut keys: Vec<Vec<i32>> = Vec::new();
        let mut splats = Vec::with_capacity(n * (d + 1));
        let (mut elevated, mut rem0, mut rank) =
            (vec![0f32; d + 1], vec![0i32; d + 1], vec![0usize; d + 1]);
        let mut bary = vec![0f32; d + 2];
        let dp1 = (d + 1) as i32;
        for p in points.chunks_exact(d) {
            // Elevate onto the hyperplane Σ x = 0 of R^(d+1).
            let mut sm = 0.0;
            for i in (1..=d).rev() {
                let cf = p[i - 1] * scale[i - 1];
                elevated[i] = sm - i as f32 * cf;
                sm += cf;
            }
            elevated[0] = sm;
            // The nearest lattice point of remainder 0, and the ordering of the residual.
            let mut sum = 0i32;
            for i in 0..=d {
                let v = elevated[i] / dp1 as f32;
                let (up, down) = (v.ceil() as i32 * dp1, v.floor() as i32 * dp1);
                rem0[i] = if up as f32 - elevated[i] < elevated[i] - down as f32 {
                    up
                } else {
                    down
                };
                sum += rem0[i] / dp1;
            }
            rank.iter_mut().for_each(|r| *r = 0);
            for i in 0..d {
                for j in i + 1..=d {
                    if elevated[i] - (rem0[i] as f32) < elevated[j] - rem0[j] as f32 {
                        rank[i] += 1;
                    } else {
                        rank[j] += 1;
                    }
                }
            }
            // Bring the point back onto the plane when rounding left it off.
            if sum > 0 {
                for i in 0..=d {
                    if rank[i] as i32 >= dp1 - sum {
                        rem0[i] -= dp1;
                        rank[i] = (rank[i] as i32 + sum - dp1) as usize;
                    } else {
                        rank[i] = (rank[i] as i32 + sum) as usize;
                    }
                }
            } else if sum < 0 {
                for i in 0..=d {
                    if (rank[i] as i32) < -sum {
                        rem0[i] += dp1;
                        rank[i] = (rank[i] as i32 + dp1 + sum) as usize;
                    } else {
                        rank[i] = (rank[i] as i32 + sum) as usize;
                    }
                }
            }
            // Barycentric weights of the enclosing simplex's vertices.
            bary.iter_mut().for_each(|b| *b = 0.0);
            for i in 0..=d {
                let delta = (elevated[i] - rem0[i] as f32) / dp1 as f32;
                bary[d - rank[i]] += delta;
                bary[d + 1 - rank[i]] -= delta;
            }
            bary[0] += 1.0 + bary[d + 1];
            for (r, &weight) in bary.iter().enumerate().take(d + 1) {
                // Vertex r of the simplex: rem0 + the canonical offset of each coordinate.
                let key: Vec<i32> = (0..d)
                    .map(|i| {
                        let offset = if rank[i] <= d - r {
                            r as i32
                        } else {
                            r as i32 - dp1
                        };
                        rem0[i] + offset
                    })
                    .collect();
                let next = keys.len() as u32;
                let id = *index.entry(key.clone()).or_insert_with(|| {
                    keys.push(key);
                    next
                });
                splats.push((id, weight));
            }
        }
        let vertices = keys.len();
        let mut neighbours = vec![[u32::MAX; 2]; vertices * (d + 1)];
        let mut probe = vec![0i32; d];
        for (v, key) in keys.iter().enumerate() {
            for axis in 0..=d {
                for (side, step) in [(0usize, -1i32), (1, 1)] {
                    // One step along axis `axis`: −1 on every other coordinate, +d on it.
                    for i in 0..d {
                        probe[i] = key[i] - step;
                    }
                    if axis < d {
                        probe[axis] = key[axis] + step * d as i32;
                    }
                    if let Some(&id) = index.get(&probe) {
                        neighbours[v * (d + 1) + axis][side] = id;
                    }
                }
            }
        }
        Lattice {
            d,
            splats,
            neighbours,
            vertices,
        }
    }

    /// Gaussian-weighted sums Σ_j k(i, j)·values_j of `channels` values per point
    /// (point-major), the point itself included.
    pub fn filter(&self, values: &[f32], channels: usize) -> Vec<f32> {
        let d1 = self.d + 1;
        let points = self.splats.len() / d1;
        assert_eq!(values.len(), points * channels, "values per point");
        let mut grid = vec![0f32; self.vertices * channels];
        for (p, splat) in self.splats.chunks_exact(d1).enumerate() {
            for &(v, w) in splat {
                for c in 0..channels {
                    grid[v as usize * channels + c] += w * values[p * channels + c];
                }
            }
        }
        let mut next = vec![0f32; grid.len()];
        for axis in 0..d1 {
            for v in 0..self.vertices {
                let [lo, hi] = self.neighbours[v * d1 + axis];
                for c in 0..channels {
                    let at = |n: u32| {
                        if n == u32::MAX {
                            0.0
                        } else {
                            grid[n as usize * channels + c]
                        }
                    };
                    next[v * channels + c] =
                        0.5 * grid[v * channels + c] + 0.25 * (at(lo) + at(hi));
                }
            }
            std::mem::swap(&mut grid, &mut next);
        }
        let mut out = vec![0f32; values.len()];
        for (p, splat) in self.splats.chunks_exact(d1).enumerate() {
            for &(v, w) in splat {
                for c in 0..channels {
                    out[p * channels + c] += w * grid[v as usize * channels + c];
                }
            }
        }
        out
    }
}
