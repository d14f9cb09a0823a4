//! The region a fusion may rewrite: the changed boxes grown by a margin and
//! snapped outward to whole mesh tiles, with the tile rule of the store's
//! `cut_tiles`, so "inside" means "in a tile the new version rewrites".

use std::collections::{BTreeMap, BTreeSet};

use crate::{ComputeError, Result};

/// More tiles than this in one region is taken for a mistaken box.
pub(crate) const MAX_REGION_TILES: usize = 1 << 20;

/// The tile of a triangle, exactly as `twinvault_store::tiles::cut_tiles` computes
/// it: the corners summed in f32, then divided in f64.
pub(crate) fn tile_of(corners: [[f32; 3]; 3], tile_size: f64) -> [i32; 3] {
    std::array::from_fn(|a| {
        let centroid = (corners[0][a] + corners[1][a] + corners[2][a]) as f64 / 3.0;
        (centroid / tile_size).floor() as i32
    })
}

/// Whole tiles plus the boxes they were grown from.
#[derive(Clone, Debug)]
pub(crate) struct Region {
    pub(crate) tile_size: f64,
    pub(crate) tiles: BTreeSet<[i32; 3]>,
    pub(crate) changed: Vec<[[f64; 3]; 2]>,
}

impl Region {
    /// Refuses non-finite or inverted boxes, a negative margin and a
    /// non-positive tile size.
    pub(crate) fn new(changed: &[[[f64; 3]; 2]], margin: f64, tile_size: f64) -> Result<Self> {
        if !(tile_size > 0.0 && tile_size.is_finite()) {
            return Err(ComputeError::invalid(
                "FusionConfig.tile_size_m",
                format!("{tile_size} is not a positive length"),
            ));
        }
        if !(margin >= 0.0 && margin.is_finite()) {
            return Err(ComputeError::invalid(
                "FusionConfig.region_margin_m",
                format!("{margin} is not a non-negative length"),
            ));
        }
        let mut tiles = BTreeSet::new();
        for (n, [lo, hi]) in changed.iter().enumerate() {
            if !(0..3).all(|k| lo[k].is_finite() && hi[k].is_finite() && lo[k] <= hi[k]) {
                return Err(ComputeError::invalid(
                    format!("changed[{n}]"),
                    format!("{:?} is not a finite min/max box", [lo, hi]),
                ));
            }
            let range = tile_range([lo.map(|v| v - margin), hi.map(|v| v + margin)], tile_size);
            let count: i64 = (0..3)
                .map(|k| i64::from(range[1][k] - range[0][k] + 1))
                .product();
            if tiles.len() as i64 + count > MAX_REGION_TILES as i64 {
                return Err(ComputeError::invalid(
                    format!("changed[{n}]"),
                    format!("covers more than {MAX_REGION_TILES} tiles of {tile_size} m"),
                ));
            }
            for x in range[0][0]..=range[1][0] {
                for y in range[0][1]..=range[1][1] {
                    for z in range[0][2]..=range[1][2] {
                        tiles.insert([x, y, z]);
                    }
                }
            }
        }
        Ok(Self {
            tile_size,
            tiles,
            changed: changed.to_vec(),
        })
    }

    /// The changed boxes in groups whose tiles come within one tile of each other,
    /// each group its own region, in order of their first box: groups then share
    /// no tile and no seam, and each is solved on a grid of its own size.
    pub(crate) fn clusters(
        changed: &[[[f64; 3]; 2]],
        margin: f64,
        tile_size: f64,
    ) -> Result<Vec<Self>> {
        let ranges: Vec<[[i32; 3]; 2]> = changed
            .iter()
            .map(|[lo, hi]| tile_range([lo.map(|v| v - margin), hi.map(|v| v + margin)], tile_size))
            .collect();
        let mut leader: Vec<usize> = (0..changed.len()).collect();
        for a in 0..ranges.len() {
            for b in a + 1..ranges.len() {
                let near = (0..3).all(|k| {
                    ranges[a][0][k] <= ranges[b][1][k].saturating_add(1)
                        && ranges[b][0][k] <= ranges[a][1][k].saturating_add(1)
                });
                if near {
                    let (ra, rb) = (root(&mut leader, a), root(&mut leader, b));
                    leader[ra.max(rb)] = ra.min(rb);
                }
            }
        }
        let mut groups: BTreeMap<usize, Vec<[[f64; 3]; 2]>> = BTreeMap::new();
        for (n, b) in changed.iter().enumerate() {
            groups.entry(root(&mut leader, n)).or_default().push(*b);
        }
        groups
            .values()
            .map(|boxes| Self::new(boxes, margin, tile_size))
            .collect()
    }

    pub(crate) fn contains_tile(&self, key: &[i32; 3]) -> bool {
        self.tiles.contains(key)
    }

    /// Whether `p` lies in one of the changed boxes.
    pub(crate) fn in_changed(&self, p: [f64; 3]) -> bool {
        self.changed
            .iter()
            .any(|[lo, hi]| (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k]))
    }

    /// Whether the box of `corners` overlaps one of the changed boxes.
    pub(crate) fn touches_changed(&self, corners: &[[f64; 3]; 3]) -> bool {
        self.changed.iter().any(|[lo, hi]| {
            (0..3).all(|k| {
                let (a, b) = corners
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| {
                        (a.min(c[k]), b.max(c[k]))
                    });
                b >= lo[k] && a <= hi[k]
            })
        })
    }

    /// Whether the cube of half-edge `reach` around `p` meets a tile of the
    /// region (`inside == true`) or a tile outside it (`inside == false`).
    pub(crate) fn meets(&self, p: [f64; 3], reach: f64, inside: bool) -> bool {
        let range = tile_range([p.map(|v| v - reach), p.map(|v| v + reach)], self.tile_size);
        // More than a few tiles only when reach outgrows the tiles: then scan the region.
        let count: i64 = (0..3)
            .map(|k| i64::from(range[1][k] - range[0][k] + 1))
            .product();
        if inside && count > self.tiles.len() as i64 {
            return self
                .tiles
                .iter()
                .any(|t| (0..3).all(|k| (range[0][k]..=range[1][k]).contains(&t[k])));
        }
        for x in range[0][0]..=range[1][0] {
            for y in range[0][1]..=range[1][1] {
                for z in range[0][2]..=range[1][2] {
                    if self.tiles.contains(&[x, y, z]) == inside {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// World min/max of the region's tiles; `None` when it has none.
    pub(crate) fn bounds(&self) -> Option<[[f64; 3]; 2]> {
        let first = self.tiles.first()?;
        let (mut lo, mut hi) = (*first, *first);
        for t in &self.tiles {
            for k in 0..3 {
                lo[k] = lo[k].min(t[k]);
                hi[k] = hi[k].max(t[k]);
            }
        }
        Some([
            lo.map(|i| f64::from(i) * self.tile_size),
            hi.map(|i| f64::from(i + 1) * self.tile_size),
        ])
    }
}

/// Inclusive tile index range of a box, saturating at `i32`'s ends.
pub(crate) fn tile_range([lo, hi]: [[f64; 3]; 2], tile_size: f64) -> [[i32; 3]; 2] {
    [
        lo.map(|v| (v / tile_size).floor() as i32),
        hi.map(|v| (v / tile_size).floor() as i32),
    ]
}

/// The representative of `n`'s group (union-find with path halving).
fn root(leader: &mut [usize], mut n: usize) -> usize {
    while leader[n] != n {
        leader[n] = leader[leader[n]];
        n = leader[n];
    }
    n
}
