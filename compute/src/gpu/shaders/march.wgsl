// Ray marching through the uploaded field, step for step as field/render.rs
// does it on the CPU: the same sample positions, activations, early
// termination, empty-space skipping and background. Shared by render.wgsl and
// train.wgsl (concatenated in front of them).

const CHANNELS: u32 = 5u;
const BG_CHANNELS: u32 = 4u;
const WORKGROUP: u32 = 64u;

// Mirrors `MarchParams` in gpu/layout.rs, field for field.
struct MarchParams {
    nx: u32,
    ny: u32,
    nz: u32,
    ray_count: u32,
    origin_x: f32,
    origin_y: f32,
    origin_z: f32,
    inv_voxel: f32,
    density_shift: f32,
    step: f32,
    near: f32,
    min_transmittance: f32,
    box_lo_x: f32,
    box_lo_y: f32,
    box_lo_z: f32,
    box_hi_x: f32,
    box_hi_y: f32,
    box_hi_z: f32,
    bg_width: u32,
    bg_height: u32,
    occupancy_enabled: u32,
    occupancy_nx: u32,
    occupancy_ny: u32,
    occupancy_nz: u32,
    occupancy_origin_x: f32,
    occupancy_origin_y: f32,
    occupancy_origin_z: f32,
    occupancy_inv_block: f32,
    loss_scale: f32,
    aux_weight: f32,
    sparsity: f32,
    near_penalty: f32,
    near_penalty_reach: f32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

// One ray: origin, stratified offset in [0, 1), unit direction, and its
// background lookup, computed on the host by `Background::taps` (GPU acos and
// atan2 are approximations; a shared lookup keeps both paths on the same cells).
struct GpuRay {
    origin: vec3<f32>,
    offset: f32,
    dir: vec3<f32>,
    pad: f32,
    bg_cell: vec4<u32>,
    bg_weight: vec4<f32>,
}

struct Corners {
    voxel: array<u32, 8>,
    weight: array<f32, 8>,
    inside: bool,
}

struct BgTaps {
    cell: array<u32, 4>,
    weight: array<f32, 4>,
}

// What the forward pass composited.
struct Forward {
    // RGB and auxiliary luminance, background included.
    colour: vec4<f32>,
    depth: f32,
    // Light that reaches the background.
    transmittance: f32,
    samples: u32,
    // The activated background colour and its taps, for the backward pass.
    background: vec4<f32>,
    taps: BgTaps,
}

@group(0) @binding(0) var<uniform> params: MarchParams;
@group(0) @binding(1) var<storage, read> field: array<f32>;
@group(0) @binding(2) var<storage, read> occupancy: array<u32>;
@group(0) @binding(3) var<storage, read> background_raw: array<f32>;
@group(0) @binding(4) var<storage, read> rays: array<GpuRay>;

// Thread index over a 2-D dispatch (one dimension holds at most 65 535 groups).
fn thread_index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.y * groups.x * WORKGROUP + gid.x;
}

// ln(1 + x) without losing small x (WGSL has no log1p).
fn log1p(x: f32) -> f32 {
    let u = 1.0 + x;
    if u == 1.0 {
        return x;
    }
    return log(u) * x / (u - 1.0);
}

fn softplus(x: f32) -> f32 {
    if x > 20.0 {
        return x;
    }
    return log1p(exp(x));
}

fn sigmoid(x: f32) -> f32 {
    return 1.0 / (1.0 + exp(-x));
}

fn ray_point(ray: GpuRay, t: f32) -> vec3<f32> {
    return vec3<f32>(
        ray.origin.x + t * ray.dir.x,
        ray.origin.y + t * ray.dir.y,
        ray.origin.z + t * ray.dir.z,
    );
}

// Slab test against the box between the first and last voxel centres;
// returns (enter, exit), exit <= enter when the ray misses.
fn ray_box(ray: GpuRay) -> vec2<f32> {
    let lo = vec3<f32>(params.box_lo_x, params.box_lo_y, params.box_lo_z);
    let hi = vec3<f32>(params.box_hi_x, params.box_hi_y, params.box_hi_z);
    var t0 = 0.0;
    var t1 = 3.0e38;
    for (var k = 0u; k < 3u; k++) {
        let o = ray.origin[k];
        let d = ray.dir[k];
        if abs(d) < 1e-9 {
            if o < lo[k] || o > hi[k] {
                return vec2<f32>(0.0, 0.0);
            }
            continue;
        }
        let a = (lo[k] - o) / d;
        let b = (hi[k] - o) / d;
        t0 = max(t0, min(a, b));
        t1 = min(t1, max(a, b));
    }
    if t1 > t0 {
        return vec2<f32>(t0, t1);
    }
    return vec2<f32>(0.0, 0.0);
}

fn is_occupied(p: vec3<f32>) -> bool {
    let origin = vec3<f32>(params.occupancy_origin_x, params.occupancy_origin_y, params.occupancy_origin_z);
    let dims = vec3<u32>(params.occupancy_nx, params.occupancy_ny, params.occupancy_nz);
    var i = vec3<u32>(0u);
    for (var k = 0u; k < 3u; k++) {
        let g = (p[k] - origin[k]) * params.occupancy_inv_block;
        // Checked before converting: an out-of-range conversion is undefined.
        if g < 0.0 || g >= f32(dims[k]) {
            return false;
        }
        i[k] = min(u32(g), dims[k] - 1u);
    }
    return occupancy[(i.z * dims.y + i.y) * dims.x + i.x] != 0u;
}

fn corners_at(p: vec3<f32>) -> Corners {
    var c: Corners;
    c.inside = false;
    let dims = vec3<u32>(params.nx, params.ny, params.nz);
    let origin = vec3<f32>(params.origin_x, params.origin_y, params.origin_z);
    var base = vec3<u32>(0u);
    var frac = vec3<f32>(0.0);
    for (var k = 0u; k < 3u; k++) {
        let g = (p[k] - origin[k]) * params.inv_voxel - 0.5;
        let top = f32(dims[k] - 1u);
        // The same hair of slack on the box's faces as the CPU.
        if !(g >= -1e-3 && g <= top + 1e-3) {
            return c;
        }
        let gc = clamp(g, 0.0, top);
        let i = min(u32(floor(gc)), max(dims[k], 2u) - 2u);
        base[k] = i;
        frac[k] = gc - f32(i);
    }
    for (var n = 0u; n < 8u; n++) {
        let dx = n & 1u;
        let dy = (n >> 1u) & 1u;
        let dz = (n >> 2u) & 1u;
        let x = min(base.x + dx, dims.x - 1u);
        let y = min(base.y + dy, dims.y - 1u);
        let z = min(base.z + dz, dims.z - 1u);
        c.voxel[n] = (z * dims.y + y) * dims.x + x;
        let wx = select(1.0 - frac.x, frac.x, dx == 1u);
        let wy = select(1.0 - frac.y, frac.y, dy == 1u);
        let wz = select(1.0 - frac.z, frac.z, dz == 1u);
        c.weight[n] = wx * wy * wz;
    }
    c.inside = true;
    return c;
}

// Raw density and raw RGB + auxiliary at the corners' point.
struct RawSample {
    density: f32,
    colour: vec4<f32>,
}

fn interpolate(corners: Corners) -> RawSample {
    // A local copy: arrays are indexed at run time only through variables.
    var c = corners;
    var density = 0.0;
    var colour = vec4<f32>(0.0);
    for (var n = 0u; n < 8u; n++) {
        let o = c.voxel[n] * CHANNELS;
        let w = c.weight[n];
        density += w * field[o];
        colour.x += w * field[o + 1u];
        colour.y += w * field[o + 2u];
        colour.z += w * field[o + 3u];
        colour.w += w * field[o + 4u];
    }
    return RawSample(density, colour);
}

fn background_colour(background_taps: BgTaps) -> vec4<f32> {
    var taps = background_taps;
    var raw = vec4<f32>(0.0);
    for (var n = 0u; n < 4u; n++) {
        let o = taps.cell[n] * BG_CHANNELS;
        let w = taps.weight[n];
        raw.x += w * background_raw[o];
        raw.y += w * background_raw[o + 1u];
        raw.z += w * background_raw[o + 2u];
        raw.w += w * background_raw[o + 3u];
    }
    return vec4<f32>(sigmoid(raw.x), sigmoid(raw.y), sigmoid(raw.z), sigmoid(raw.w));
}

// The field at one march sample, shared by the forward and the backward march:
// `hit` is false where the occupancy grid or the grid's bounds skip the point.
struct FieldSample {
    hit: bool,
    corners: Corners,
    raw: RawSample,
    alpha: f32,
}

fn sample_field(p: vec3<f32>, step: f32) -> FieldSample {
    var s: FieldSample;
    s.hit = false;
    if params.occupancy_enabled != 0u && !is_occupied(p) {
        return s;
    }
    s.corners = corners_at(p);
    if !s.corners.inside {
        return s;
    }
    s.hit = true;
    s.raw = interpolate(s.corners);
    let sigma = softplus(s.raw.density + params.density_shift);
    s.alpha = 1.0 - exp(-sigma * step);
    return s;
}

fn sample_value(raw: RawSample) -> vec4<f32> {
    return vec4<f32>(sigmoid(raw.colour.x), sigmoid(raw.colour.y), sigmoid(raw.colour.z), sigmoid(raw.colour.w));
}

// Where marching starts and ends: (enter, exit) with `near` applied.
fn march_span(ray: GpuRay) -> vec2<f32> {
    let span = ray_box(ray);
    if span.y > span.x {
        return vec2<f32>(max(span.x, params.near), span.y);
    }
    return vec2<f32>(0.0, 0.0);
}

fn forward(ray: GpuRay) -> Forward {
    var out: Forward;
    var transmittance = 1.0;
    var colour = vec4<f32>(0.0);
    var depth = 0.0;
    var samples = 0u;
    let span = march_span(ray);
    let step = params.step;
    var t = span.x + ray.offset * step;
    while t < span.y && transmittance > params.min_transmittance {
        let s = sample_field(ray_point(ray, t), step);
        t += step;
        if !s.hit {
            continue;
        }
        samples += 1u;
        let alpha = s.alpha;
        if alpha < 1e-6 {
            continue;
        }
        let value = sample_value(s.raw);
        let w = transmittance * alpha;
        colour += w * value;
        depth += w * (t - step);
        transmittance *= 1.0 - alpha;
    }
    var taps: BgTaps;
    for (var n = 0u; n < 4u; n++) {
        taps.cell[n] = ray.bg_cell[n];
        taps.weight[n] = ray.bg_weight[n];
    }
    let bg = background_colour(taps);
    colour += transmittance * bg;
    depth += transmittance * max(span.y, span.x);
    out.colour = colour;
    out.depth = depth;
    out.transmittance = transmittance;
    out.samples = samples;
    out.background = bg;
    out.taps = taps;
    return out;
}
