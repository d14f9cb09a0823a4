// Adam on the voxels the batch touched and on the whole background, as
// field/grad.rs `SparseAdam::step`; clears the gradients it consumed.

// Mirrors `AdamParams` in gpu/layout.rs.
struct AdamParams {
    voxel_count: u32,
    background_count: u32,
    lr_density: f32,
    lr_colour: f32,
    beta1: f32,
    beta2: f32,
    // 1 − βᵗ, computed on the host as the CPU does.
    correction1: f32,
    correction2: f32,
    epsilon: f32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

const CHANNELS: u32 = 5u;
const WORKGROUP: u32 = 64u;

@group(0) @binding(0) var<uniform> adam: AdamParams;
@group(0) @binding(1) var<storage, read_write> field: array<f32>;
@group(0) @binding(2) var<storage, read_write> grid_grad: array<f32>;
@group(0) @binding(3) var<storage, read_write> touched: array<u32>;
@group(0) @binding(4) var<storage, read_write> grid_m: array<f32>;
@group(0) @binding(5) var<storage, read_write> grid_v: array<f32>;
@group(0) @binding(6) var<storage, read_write> background_raw: array<f32>;
@group(0) @binding(7) var<storage, read_write> background_grad: array<f32>;
@group(0) @binding(8) var<storage, read_write> background_m: array<f32>;
@group(0) @binding(9) var<storage, read_write> background_v: array<f32>;

fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

// The moments and the parameter after one step, or the inputs unchanged for
// a non-finite gradient.
fn adam_update(p: f32, m: f32, v: f32, g: f32, lr: f32) -> vec3<f32> {
    if !is_finite(g) {
        return vec3<f32>(p, m, v);
    }
    let m1 = adam.beta1 * m + (1.0 - adam.beta1) * g;
    let v1 = adam.beta2 * v + (1.0 - adam.beta2) * g * g;
    let p1 = p - lr * (m1 / adam.correction1) / (sqrt(v1 / adam.correction2) + adam.epsilon);
    return vec3<f32>(p1, m1, v1);
}

@compute @workgroup_size(64)
fn adam_grid(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let voxel = gid.y * groups.x * WORKGROUP + gid.x;
    if voxel >= adam.voxel_count || touched[voxel] == 0u {
        return;
    }
    touched[voxel] = 0u;
    for (var ch = 0u; ch < CHANNELS; ch++) {
        let i = voxel * CHANNELS + ch;
        let lr = select(adam.lr_colour, adam.lr_density, ch == 0u);
        let r = adam_update(field[i], grid_m[i], grid_v[i], grid_grad[i], lr);
        field[i] = r.x;
        grid_m[i] = r.y;
        grid_v[i] = r.z;
        grid_grad[i] = 0.0;
    }
}

@compute @workgroup_size(64)
fn adam_background(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = gid.y * groups.x * WORKGROUP + gid.x;
    if i >= adam.background_count {
        return;
    }
    let r = adam_update(background_raw[i], background_m[i], background_v[i], background_grad[i], adam.lr_colour);
    background_raw[i] = r.x;
    background_m[i] = r.y;
    background_v[i] = r.z;
    background_grad[i] = 0.0;
}
