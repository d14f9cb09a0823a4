//! In-memory dense grids and triangle meshes: the types algorithms compute on and
//! the store bricks and tiles.

/// A dense float grid over an axis-aligned box: a radiance field's density and
/// feature channels. Voxel `(x, y, z)` channel `c` is at
/// `((z * ny + y) * nx + x) * channels + c`.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub dims: [usize; 3],
    pub channels: usize,
    /// World position of voxel (0, 0, 0)'s corner, metres.
    pub origin: [f64; 3],
    /// Edge length of one voxel, metres.
    pub voxel_size: f64,
    pub data: Vec<f32>,
}

impl Grid {
    /// A grid of zeros.
    pub fn zeros(dims: [usize; 3], channels: usize, origin: [f64; 3], voxel_size: f64) -> Self {
        Self {
            dims,
            channels,
            origin,
            voxel_size,
            data: vec![0.0; dims[0] * dims[1] * dims[2] * channels],
        }
    }

    /// Index of the first channel of voxel `(x, y, z)` in `data`.
    pub fn offset(&self, x: usize, y: usize, z: usize) -> usize {
        ((z * self.dims[1] + y) * self.dims[0] + x) * self.channels
    }

    pub fn voxel(&self, x: usize, y: usize, z: usize) -> &[f32] {
        let o = self.offset(x, y, z);
        &self.data[o..o + self.channels]
    }

    pub fn voxel_mut(&mut self, x: usize, y: usize, z: usize) -> &mut [f32] {
        let o = self.offset(x, y, z);
        &mut self.data[o..o + self.channels]
    }

    pub fn voxel_count(&self) -> usize {
        self.dims.iter().product()
    }

    /// Bytes of the raw f32 payload.
    pub fn byte_len(&self) -> usize {
        self.data.len() * 4
    }
}

/// An indexed triangle mesh in world coordinates (metres).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<[f32; 3]>,
    /// Per-vertex normals; empty when the mesh has none.
    pub normals: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// A flat square of `n` × `n` quads (two triangles each) spanning `size`
    /// metres from the origin at height `z`, normals up: a deck surface, a test plate.
    pub fn plane(n: usize, size: f32, z: f32) -> Self {
        let mut mesh = Mesh::default();
        let step = size / n.max(1) as f32;
        for y in 0..=n {
            for x in 0..=n {
                mesh.positions.push([x as f32 * step, y as f32 * step, z]);
                mesh.normals.push([0.0, 0.0, 1.0]);
            }
        }
        let v = |x: usize, y: usize| (y * (n + 1) + x) as u32;
        for y in 0..n {
            for x in 0..n {
                mesh.triangles.push([v(x, y), v(x + 1, y), v(x + 1, y + 1)]);
                mesh.triangles.push([v(x, y), v(x + 1, y + 1), v(x, y + 1)]);
            }
        }
        mesh
    }

    /// The triangles as vertex coordinates, sorted: equal for meshes that hold the same
    /// surface whatever their vertex order or sharing.
    pub fn canonical_triangles(&self) -> Vec<[[u32; 3]; 3]> {
        let bits = |v: [f32; 3]| [v[0].to_bits(), v[1].to_bits(), v[2].to_bits()];
        let mut tris: Vec<[[u32; 3]; 3]> = self
            .triangles
            .iter()
            .map(|t| {
                let mut corners = t.map(|i| bits(self.positions[i as usize]));
                // Rotate (not sort) so winding is kept.
                let first = (0..3).min_by_key(|&k| corners[k]).unwrap_or(0);
                corners.rotate_left(first);
                corners
            })
            .collect();
        tris.sort_unstable();
        tris
    }
}

/// A point cloud in world coordinates (metres): survey scans, sparse SfM points,
/// ground-truth surface samples.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    pub positions: Vec<[f64; 3]>,
    /// Per-point normals; empty when the cloud has none.
    pub normals: Vec<[f32; 3]>,
    /// Per-point 8-bit RGB; empty when the cloud has none.
    pub colors: Vec<[u8; 3]>,
}

impl PointCloud {
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}
