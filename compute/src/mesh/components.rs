//! Connected components of a triangle mesh, to drop small floating fragments.

use twinvault_schema::Mesh;

/// Keeps the connected components (triangles sharing a vertex) with at least
/// `min_triangles` triangles, and always the largest one; unused vertices are
/// dropped and the kept ones keep their relative order and normals.
pub fn keep_largest_components(mesh: &Mesh, min_triangles: usize) -> Mesh {
    if mesh.triangles.is_empty() {
        return mesh.clone();
    }
    let mut parent: Vec<u32> = (0..mesh.positions.len() as u32).collect();
    for t in &mesh.triangles {
        union(&mut parent, t[0], t[1]);
        union(&mut parent, t[0], t[2]);
    }
    let roots: Vec<u32> = mesh
        .triangles
        .iter()
        .map(|t| find(&mut parent, t[0]))
        .collect();
    let mut sizes = vec![0usize; mesh.positions.len()];
    roots.iter().for_each(|&r| sizes[r as usize] += 1);
    let largest = sizes.iter().copied().max().unwrap_or(0);
    let keep = |root: u32| sizes[root as usize] >= min_triangles.min(largest);

    keep_triangles(mesh, |t| keep(roots[t]))
}

/// The triangles `keep` takes (by index), with only the vertices they use, in
/// their relative order and with their normals.
pub fn keep_triangles(mesh: &Mesh, keep: impl Fn(usize) -> bool) -> Mesh {
    let mut remap = vec![u32::MAX; mesh.positions.len()];
    let kept: Vec<&[u32; 3]> = mesh
        .triangles
        .iter()
        .enumerate()
        .filter(|(t, _)| keep(*t))
        .map(|(_, t)| t)
        .collect();
    kept.iter()
        .flat_map(|t| t.iter())
        .for_each(|&v| remap[v as usize] = 0);
    let mut out = Mesh::default();
    let with_normals = mesh.normals.len() == mesh.positions.len();
    for (v, slot) in remap.iter_mut().enumerate() {
        if *slot == 0 {
            *slot = out.positions.len() as u32;
            out.positions.push(mesh.positions[v]);
            if with_normals {
                out.normals.push(mesh.normals[v]);
            }
        }
    }
    out.triangles = kept.iter().map(|t| t.map(|v| remap[v as usize])).collect();
    out
}

pub(crate) fn find(parent: &mut [u32], mut v: u32) -> u32 {
    while parent[v as usize] != v {
        // Path halving keeps the trees shallow.
        parent[v as usize] = parent[parent[v as usize] as usize];
        v = parent[v as usize];
    }
    v
}

pub(crate) fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    // The smaller root wins, so the result does not depend on call order.
    if ra != rb {
        parent[ra.max(rb) as usize] = ra.min(rb);
    }
}
