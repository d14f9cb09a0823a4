//! A static 3-D k-d tree (median splits on the widest axis, small brute-force
//! leaves) for nearest-neighbour distances between point sets.

use rayon::prelude::*;

/// Ranges at most this long are searched by brute force.
const LEAF_SIZE: usize = 8;
/// Subtrees larger than this are built in parallel.
const PARALLEL_BUILD: usize = 16_384;

/// The nearest stored point to a query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest {
    /// Index of the point in the slice the tree was built from.
    pub index: usize,
    /// Euclidean distance to it.
    pub distance: f64,
}

/// A k-d tree over `[f64; 3]` points (assumed finite), stored as an implicit
/// balanced tree: the split point of range `lo..hi` sits at its middle.
#[derive(Clone, Debug)]
pub struct KdTree {
    /// Points in tree order with their original indices.
    nodes: Vec<([f64; 3], u32)>,
    /// Split axis of the node at each position (unused inside leaves).
    axes: Vec<u8>,
}

impl KdTree {
    /// Builds the tree; `O(n log n)`. Panics beyond `u32::MAX` points.
    pub fn new(points: &[[f64; 3]]) -> Self {
        assert!(
            u32::try_from(points.len()).is_ok(),
            "too many points for a KdTree"
        );
        let mut nodes: Vec<([f64; 3], u32)> = points
            .iter()
            .enumerate()
            .map(|(i, &p)| (p, i as u32))
            .collect();
        let mut axes = vec![0u8; nodes.len()];
        build(&mut nodes, &mut axes);
        Self { nodes, axes }
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The stored point nearest to `query`; `None` for an empty tree.
    pub fn nearest(&self, query: [f64; 3]) -> Option<Nearest> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best = (f64::INFINITY, 0usize);
        self.search(query, 0, self.nodes.len(), &mut best);
        Some(Nearest {
            index: self.nodes[best.1].1 as usize,
            distance: best.0.sqrt(),
        })
    }

    /// Distance from each query to its nearest stored point, in parallel;
    /// infinite for an empty tree.
    pub fn nearest_distances(&self, queries: &[[f64; 3]]) -> Vec<f64> {
        queries
            .par_iter()
            .map(|&q| self.nearest(q).map_or(f64::INFINITY, |n| n.distance))
            .collect()
    }

    /// Updates `best` (squared distance, tree position) from range `lo..hi`.
    fn search(&self, q: [f64; 3], lo: usize, hi: usize, best: &mut (f64, usize)) {
        if hi - lo <= LEAF_SIZE {
            for i in lo..hi {
                let d = squared_distance(q, self.nodes[i].0);
                if d < best.0 {
                    *best = (d, i);
                }
            }
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let (point, axis) = (self.nodes[mid].0, self.axes[mid] as usize);
        let d = squared_distance(q, point);
        if d < best.0 {
            *best = (d, mid);
        }
        let diff = q[axis] - point[axis];
        let (near, far) = if diff < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.search(q, near.0, near.1, best);
        // The far side can only help when the splitting plane is closer than the best.
        if diff * diff < best.0 {
            self.search(q, far.0, far.1, best);
        }
    }
}

fn build(nodes: &mut [([f64; 3], u32)], axes: &mut [u8]) {
    if nodes.len() <= LEAF_SIZE {
        return;
    }
    let axis = widest_axis(nodes);
    let mid = nodes.len() / 2;
    nodes.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
    axes[mid] = axis as u8;
    let (left, rest) = nodes.split_at_mut(mid);
    let (left_axes, rest_axes) = axes.split_at_mut(mid);
    let (right, right_axes) = (&mut rest[1..], &mut rest_axes[1..]);
    if left.len() > PARALLEL_BUILD {
        rayon::join(|| build(left, left_axes), || build(right, right_axes));
    } else {
        build(left, left_axes);
        build(right, right_axes);
    }
}

fn widest_axis(nodes: &[([f64; 3], u32)]) -> usize {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for (p, _) in nodes {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (0..3)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(0)
}

pub(crate) fn squared_distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                [
                    rng.gen_range(-5.0..5.0),
                    rng.gen_range(-5.0..5.0),
                    rng.gen_range(0.0..1.0),
                ]
            })
            .collect()
    }

    #[test]
    fn agrees_with_brute_force_on_random_points() {
        let points = random_points(3000, 1);
        let tree = KdTree::new(&points);
        for q in random_points(400, 2) {
            let found = tree.nearest(q).unwrap();
            let brute = points
                .iter()
                .map(|&p| squared_distance(q, p))
                .fold(f64::INFINITY, f64::min)
                .sqrt();
            assert_eq!(found.distance, brute);
            assert_eq!(squared_distance(q, points[found.index]).sqrt(), brute);
        }
    }

    #[test]
    fn finds_each_stored_point_at_distance_zero_including_duplicates() {
        let mut points = random_points(500, 3);
        points.extend_from_slice(&points.clone()[..50]);
        let tree = KdTree::new(&points);
        let distances = tree.nearest_distances(&points);
        assert!(distances.iter().all(|&d| d == 0.0));
        assert_eq!(tree.len(), 550);
    }

    #[test]
    fn empty_tree_has_no_nearest() {
        let tree = KdTree::new(&[]);
        assert!(tree.is_empty());
        assert_eq!(tree.nearest([0.0; 3]), None);
        assert_eq!(
            tree.nearest_distances(&[[1.0, 2.0, 3.0]]),
            vec![f64::INFINITY]
        );
    }
}
