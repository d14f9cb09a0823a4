// Renders one ray per thread: what field/render.rs `render_ray` returns.

struct RayResult {
    colour: vec4<f32>,
    depth: f32,
    opacity: f32,
    samples: u32,
    pad: u32,
}

@group(0) @binding(5) var<storage, read_write> results: array<RayResult>;

@compute @workgroup_size(64)
fn render(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = thread_index(gid, groups);
    if i >= params.ray_count {
        return;
    }
    let f = forward(rays[i]);
    results[i] = RayResult(f.colour, f.depth, 1.0 - f.transmittance, f.samples, 0u);
}
