// Forward and backward pass of one ray per thread for the photometric loss
// (RGB + weighted auxiliary L2, plus the per-sample density terms), the
// gradient of field/render.rs `backward_ray` accumulated into grid-sized
// buffers. WGSL has no f32 atomics: floats are added by compare-exchange on
// their bits.

@group(0) @binding(5) var<storage, read> targets: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> grid_grad: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> touched: array<atomic<u32>>;
@group(0) @binding(8) var<storage, read_write> background_grad: array<atomic<u32>>;
// Per ray: (Σ ΔRGB², Δaux²), summed on the host.
@group(0) @binding(9) var<storage, read_write> ray_loss: array<vec2<f32>>;

fn add_grid_grad(i: u32, value: f32) {
    var old = atomicLoad(&grid_grad[i]);
    loop {
        let next = bitcast<u32>(bitcast<f32>(old) + value);
        let r = atomicCompareExchangeWeak(&grid_grad[i], old, next);
        if r.exchanged {
            break;
        }
        old = r.old_value;
    }
}

fn add_background_grad(i: u32, value: f32) {
    var old = atomicLoad(&background_grad[i]);
    loop {
        let next = bitcast<u32>(bitcast<f32>(old) + value);
        let r = atomicCompareExchangeWeak(&background_grad[i], old, next);
        if r.exchanged {
            break;
        }
        old = r.old_value;
    }
}

fn add_corners(corners: Corners, d_density: f32, d_colour: vec4<f32>) {
    var c = corners;
    for (var n = 0u; n < 8u; n++) {
        let w = c.weight[n];
        // As GradBuf::add_corners: a zero-weight corner is not touched.
        if w == 0.0 {
            continue;
        }
        let v = c.voxel[n];
        atomicStore(&touched[v], 1u);
        let o = v * CHANNELS;
        let d = array<f32, 5>(w * d_density, w * d_colour.x, w * d_colour.y, w * d_colour.z, w * d_colour.w);
        for (var ch = 0u; ch < CHANNELS; ch++) {
            if d[ch] != 0.0 {
                add_grid_grad(o + ch, d[ch]);
            }
        }
    }
}

@compute @workgroup_size(64)
fn train(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = thread_index(gid, groups);
    if i >= params.ray_count {
        return;
    }
    let ray = rays[i];
    let f = forward(ray);
    let target_value = targets[i];
    let diff = f.colour - target_value;
    ray_loss[i] = vec2<f32>(dot(diff.xyz, diff.xyz), diff.w * diff.w);
    let scale = params.loss_scale;
    let g = vec4<f32>(2.0 * diff.xyz * scale, 2.0 * params.aux_weight * diff.w * scale);

    // The background's share of the ray and its gradient.
    var taps = f.taps;
    let bg = f.background;
    for (var ch = 0u; ch < BG_CHANNELS; ch++) {
        let d = g[ch] * f.transmittance * bg[ch] * (1.0 - bg[ch]);
        for (var n = 0u; n < 4u; n++) {
            add_background_grad(taps.cell[n] * BG_CHANNELS + ch, taps.weight[n] * d);
        }
    }

    // March again in the same order: the part of C after a sample is the
    // total less what the samples up to it composited.
    let total = f.colour;
    var prefix = vec4<f32>(0.0);
    var transmittance = 1.0;
    let span = march_span(ray);
    let step = params.step;
    var t = span.x + ray.offset * step;
    while t < span.y && transmittance > params.min_transmittance {
        let s = sample_field(ray_point(ray, t), step);
        t += step;
        let alpha = s.alpha;
        if !s.hit || alpha < 1e-6 {
            continue;
        }
        let raw = s.raw;
        let c = s.corners;
        let value = sample_value(raw);
        let ts = t - step;
        let w = transmittance * alpha;
        let keep = transmittance * (1.0 - alpha);
        prefix += w * value;
        let suffix = total - prefix;
        var d_sigma = params.sparsity;
        if ts < params.near_penalty_reach {
            d_sigma += params.near_penalty;
        }
        d_sigma += step * dot(g, keep * value - suffix);
        let d_density = d_sigma * sigmoid(raw.density + params.density_shift);
        let d_colour = g * w * value * (vec4<f32>(1.0) - value);
        add_corners(c, d_density, d_colour);
        transmittance *= 1.0 - alpha;
    }
}
