//! The JSON records of a synthetic dataset: `gt/defects.json` per epoch (each
//! present defect measured from its analytic state, in mm and m²) and the
//! top-level `scene.json` (the configuration, the conventions of every file,
//! the frames, the defect schedule and each epoch's light).

use serde::{Deserialize, Serialize};

use super::SynthConfig;
use super::camera::{Intrinsics, Shot, ShotKind};
use super::defects::{DefectClass, EpochDefects, Plans};
use super::geom::World;
use super::light::Lighting;
use super::math::V3;
use super::scenes::SceneDef;

/// One defect as measured at one epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DefectRecord {
    /// Instance id: the value in `gt/instances/*.png`, the same in every epoch.
    pub id: u16,
    pub class: DefectClass,
    pub component: String,
    /// Cracks: centreline length; spalls: diameter; rebar: exposed bar length.
    pub length_mm: f64,
    pub max_width_mm: f64,
    /// `area / length`.
    pub mean_width_mm: f64,
    pub area_m2: f64,
    /// Spalls: cavity depth; rebar: concrete cover over the bar; cracks: 0
    /// (their depth is not modelled).
    pub depth_mm: f64,
    /// World position (m): a crack's arc-length midpoint, a spall's centre on
    /// the original surface, the middle of the exposed bars.
    pub position: [f64; 3],
    /// Outward normal of the surface the defect is on.
    pub normal: [f64; 3],
    /// A crack's visible centreline in world coordinates.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub polyline: Vec<[f64; 3]>,
}

/// `gt/defects.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DefectsFile {
    pub epoch_month: u32,
    pub defects: Vec<DefectRecord>,
}

fn mm(m: f64) -> f64 {
    (m * 1e7).round() / 1e4
}

/// A direction without negative zeros (`-0.0` reads oddly in JSON).
fn dir(v: V3) -> [f64; 3] {
    (v + V3::default()).to_array()
}

fn m2(a: f64) -> f64 {
    (a * 1e10).round() / 1e10
}

/// The records of every defect present in `d`, by id.
pub fn measure(world: &World, plans: &Plans, d: &EpochDefects) -> DefectsFile {
    let mut out = Vec::new();
    for c in &d.cracks {
        let part = &world.parts[c.part];
        let world_of = |q: [f64; 2]| part.face_point(c.face, q[0], q[1]).to_array();
        let mut polyline: Vec<[f64; 3]> = c.segs.iter().map(|s| world_of(s.a)).collect();
        polyline.extend(c.segs.last().map(|s| world_of(s.b)));
        let mid = world_of(c.point_at(c.length / 2.0));
        out.push(DefectRecord {
            id: c.id,
            class: DefectClass::Crack,
            component: part.component.clone(),
            length_mm: mm(c.length),
            max_width_mm: mm(c.width_max),
            mean_width_mm: mm(c.mean_width()),
            area_m2: m2(c.mean_width() * c.length),
            depth_mm: 0.0,
            position: mid,
            normal: dir(part.face_normal(c.face)),
            polyline,
        });
    }
    for s in &d.spalls {
        let plan = &plans.spalls[s.plan];
        let component = world.parts[plan.spec.part].component.clone();
        let (cav, a) = (&s.cavity, s.radius);
        let area = std::f64::consts::PI * a * a;
        out.push(DefectRecord {
            id: plan.spec.id,
            class: DefectClass::Spalling,
            component: component.clone(),
            length_mm: mm(2.0 * a),
            max_width_mm: mm(2.0 * a),
            mean_width_mm: mm(area / (2.0 * a)),
            area_m2: m2(area),
            depth_mm: mm(s.depth),
            position: cav.centre.to_array(),
            normal: dir(cav.normal),
            polyline: Vec::new(),
        });
        let lengths = s.exposed_lengths(plan);
        let total: f64 = lengths.iter().sum();
        if total <= 0.0 {
            continue;
        }
        let exposed: Vec<V3> = cav
            .bars
            .iter()
            .zip(&lengths)
            .filter(|(_, l)| **l > 0.0)
            .map(|(b, _)| {
                let (i, j) = super::geom::tangent_axes(b.axis);
                V3::default()
                    .with(i, b.c[0])
                    .with(j, b.c[1])
                    .with(b.axis, cav.centre.get(b.axis))
            })
            .collect();
        let centre =
            exposed.iter().fold(V3::default(), |acc, &p| acc + p) * (1.0 / exposed.len() as f64);
        let dia = 2.0 * plan.bar_r;
        out.push(DefectRecord {
            id: plan.spec.rebar_id,
            class: DefectClass::ExposedRebar,
            component,
            length_mm: mm(total),
            max_width_mm: mm(dia),
            mean_width_mm: mm(dia),
            area_m2: m2(total * dia),
            depth_mm: mm(plan.cover),
            position: centre.to_array(),
            normal: dir(cav.normal),
            polyline: Vec::new(),
        });
    }
    out.sort_by_key(|r| r.id);
    DefectsFile {
        epoch_month: d.month,
        defects: out,
    }
}

#[derive(Serialize)]
struct Conventions {
    world: &'static str,
    poses: &'static str,
    pixels: &'static str,
    depth: &'static str,
    instances: &'static str,
    change: &'static str,
    reference_depth: &'static str,
    points: &'static str,
    prior: &'static str,
}

const CONVENTIONS: Conventions = Conventions {
    world: "metres, right-handed, +Z up",
    poses: "transforms.json: camera-to-world, OpenGL camera axes (+X right, +Y up, looking along -Z); the true poses",
    pixels: "the ray of pixel (i, j) passes through image point (i + 0.5, j + 0.5)",
    depth: "gt/depth/<frame>.npy: float32 HxW z-depth along the camera's viewing axis in metres; 0 where the ray leaves the scene",
    instances: "gt/instances/<frame>.png: 16-bit defect instance id, 0 = none; ids are the same in every epoch; a crack labels every pixel whose footprint it touches",
    change: "gt/change/<frame>.png: 255 where the surface seen differs from the first epoch (any crack growth or widening, new cavity, deeper or wider cavity, newly exposed bar), else 0",
    reference_depth: "gt/reference_depth/<frame>.npy (every epoch after the first): float32 HxW z-depth of the first epoch's surface seen from this epoch's true pose; where it differs from gt/depth the geometry changed",
    points: "gt/points.ply: surface samples of the epoch's true geometry (lattice at point_spacing on every 0.5 m surface cell a frame saw, plus its neighbours; cavities and exposed bars at 5 mm), with outward normals",
    prior: "transforms_prior.json: the same frames with the poses a GPS/IMU would give: 0.1-0.3 m and 1-2 degrees off",
};

#[derive(Serialize)]
struct FrameInfo {
    name: String,
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    target_defect: Option<u16>,
}

#[derive(Serialize)]
struct ScheduleEntry {
    id: u16,
    class: DefectClass,
    component: String,
    /// The first configured epoch at which the defect is present, if any.
    first_month: Option<u32>,
}

#[derive(Serialize)]
struct EpochInfo<'a> {
    month: u32,
    dir: String,
    lighting: &'a Lighting,
}

#[derive(Serialize)]
pub struct SceneJson<'a> {
    generator: &'static str,
    format_version: u32,
    config: &'a SynthConfig,
    conventions: Conventions,
    /// `[fl_x, fl_y, cx, cy]`.
    intrinsics: [f64; 4],
    /// The box (min, max corners) inside which `gt/points.ply` samples surfaces.
    points_roi: [[f64; 3]; 2],
    frames: Vec<FrameInfo>,
    components: Vec<&'a str>,
    defects: Vec<ScheduleEntry>,
    epochs: Vec<EpochInfo<'a>>,
}

/// The top-level `scene.json`; `schedule` holds each defect's id, class, part
/// and the first configured month at which it is present.
pub fn scene_json<'a>(
    config: &'a SynthConfig,
    def: &'a SceneDef,
    k: &Intrinsics,
    shots: &[Shot],
    schedule: Vec<(u16, DefectClass, usize, Option<u32>)>,
    lights: &'a [Lighting],
) -> SceneJson<'a> {
    let world = &def.world;
    let frames = shots
        .iter()
        .enumerate()
        .map(|(i, s)| FrameInfo {
            name: super::frame_name(i),
            kind: if s.kind == ShotKind::Route {
                "route"
            } else {
                "closeup"
            },
            target_defect: match s.kind {
                ShotKind::Route => None,
                ShotKind::Closeup(id) => Some(id),
            },
        })
        .collect();
    let mut components: Vec<&str> = world.parts.iter().map(|p| p.component.as_str()).collect();
    components.dedup();
    SceneJson {
        generator: "twinvault synth",
        format_version: 1,
        config,
        conventions: CONVENTIONS,
        intrinsics: [k.fx, k.fy, k.cx, k.cy],
        points_roi: [def.roi[0].to_array(), def.roi[1].to_array()],
        frames,
        components,
        defects: schedule
            .into_iter()
            .map(|(id, class, part, first_month)| ScheduleEntry {
                id,
                class,
                component: world.parts[part].component.clone(),
                first_month,
            })
            .collect(),
        epochs: config
            .epochs
            .iter()
            .zip(lights)
            .map(|(&m, l)| EpochInfo {
                month: m,
                dir: super::epoch_dir_name(m),
                lighting: l,
            })
            .collect(),
    }
}
