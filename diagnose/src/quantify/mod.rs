//! Masks lifted to 3-D and measured: for each defect instance its centre-line
//! length, widths, area, depth below the reference surface (equation 19),
//! convex-hull volume, world centroid and the component it lies on. Inputs are
//! a mask or an instance map, the per-pixel world coordinates and the camera.

pub mod camera;
mod crack;
pub mod edges;
pub mod geom3;
pub mod photometric;
pub mod skeleton;
mod spall;
pub mod width_profile;
mod window;

use std::collections::BTreeMap;

use serde::Serialize;

pub use camera::{PinholeCamera, V3, WorldMap};
pub use crack::{LineGeometry, measure_line};
pub use photometric::{GAP_REFLECTANCE, PhotometricWidth, photometric_width};
pub use spall::{RING_INNER, RING_OUTER, SpallGeometry, measure_spall};
pub use window::Window;

use crate::DefectClass;
use crate::raster::{
    LineFit, Mask, STRAIGHT_EXTENT_PX, STRAIGHT_RMS_PX, components, drop_straight,
    grouped_components, link_facing_tips, to_bool,
};

/// A named axis-aligned box: a component's extent in world coordinates.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct NamedBox {
    pub name: String,
    pub min: V3,
    pub max: V3,
}

impl NamedBox {
    /// Distance from `p` to the box (0 inside).
    pub fn distance(&self, p: V3) -> f64 {
        (0..3)
            .map(|k| {
                (self.min[k] - p[k])
                    .max(p[k] - self.max[k])
                    .max(0.0)
                    .powi(2)
            })
            .sum::<f64>()
            .sqrt()
    }
}

/// Which component a world point lies on.
pub trait ComponentLookup {
    fn component_at(&self, p: V3) -> Option<String>;
}

/// Boxes farther than this from a point do not claim it (metres).
pub const COMPONENT_TOLERANCE: f64 = 0.05;

impl ComponentLookup for [NamedBox] {
    /// The nearest box within [`COMPONENT_TOLERANCE`]; a point inside two boxes
    /// goes to the smaller (the girder, not the deck it meets).
    fn component_at(&self, p: V3) -> Option<String> {
        let vol = |b: &NamedBox| (0..3).map(|k| b.max[k] - b.min[k]).product::<f64>();
        self.iter()
            .filter(|b| b.distance(p) <= COMPONENT_TOLERANCE)
            .min_by(|a, b| {
                (a.distance(p), vol(a))
                    .partial_cmp(&(b.distance(p), vol(b)))
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .map(|b| b.name.clone())
    }
}

impl<F: Fn(V3) -> Option<String>> ComponentLookup for F {
    fn component_at(&self, p: V3) -> Option<String> {
        self(p)
    }
}

/// One defect instance measured in one frame. Lengths in mm, areas in m².
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DefectMeasurement {
    /// The instance's id in the instance map (or its component number in a mask).
    pub instance: u32,
    pub class: DefectClass,
    pub pixels: usize,
    pub component: Option<String>,
    /// Mean of the instance's world points.
    pub centroid: V3,
    /// World bounding box of the instance's points.
    pub bbox_min: V3,
    pub bbox_max: V3,
    /// Cracks and bars: centre-line length; spalls: largest extent across.
    pub length_mm: f64,
    pub max_width_mm: f64,
    pub mean_width_mm: f64,
    pub area_m2: f64,
    pub depth_mm: f64,
    pub volume_m3: f64,
    /// The instance reaches the image edge, so it may be cut off.
    pub touches_border: bool,
    /// Its pixels' box in the frame: x0, y0, x1, y1 (exclusive), for crops.
    pub pixel_box: [usize; 4],
    /// How the widths were found: `photometric` (cracks, with the frame's image)
    /// or `mask` (distance transform × footprint: whole pixels).
    pub width_method: &'static str,
    /// The mask's widths even when photometry gave the reported ones.
    pub mask_max_width_mm: f64,
    pub mask_mean_width_mm: f64,
}

/// A frame to measure in: its camera, per-pixel world coordinates and, when
/// given, its image (for sub-pixel crack widths).
#[derive(Clone, Copy, Debug)]
pub struct Frame<'a> {
    pub camera: &'a PinholeCamera,
    pub map: &'a WorldMap,
    pub image: Option<&'a image::RgbImage>,
}

/// Measures every instance of `instances` (one id per pixel, 0 = none, rows
/// first) whose class `class_of` knows. A spall's region includes the pixels of
/// instances `part_of` assigns to it (its exposed bars), for area and extent.
/// Each is measured in a [`Window`] around it, with the whole frame's figures.
pub fn quantify_instances<C: ComponentLookup + ?Sized>(
    instances: &[u32],
    class_of: &dyn Fn(u32) -> Option<DefectClass>,
    part_of: &dyn Fn(u32) -> Option<u32>,
    frame: Frame<'_>,
    components: &C,
) -> Vec<DefectMeasurement> {
    let (w, h) = (frame.map.width, frame.map.height);
    let boxes = instance_boxes(instances, w);
    boxes
        .keys()
        .filter_map(|&id| {
            let class = class_of(id)?;
            let members: Vec<u32> = (boxes.keys().copied())
                .filter(|&i| i == id || (class == DefectClass::Spalling && part_of(i) == Some(id)))
                .collect();
            let bbox = (members.iter().map(|i| boxes[i])).reduce(|a, b| {
                [
                    a[0].min(b[0]),
                    a[1].min(b[1]),
                    a[2].max(b[2]),
                    a[3].max(b[3]),
                ]
            })?;
            let win = Window::around(bbox, w, h);
            let ids = win.crop(instances, w);
            let region: Vec<bool> = ids.iter().map(|i| members.contains(i)).collect();
            let defects: Vec<bool> = ids.iter().map(|&i| i != 0).collect();
            let (camera, map) = (win.camera(frame.camera), win.map(frame.map));
            // A wrongly sized image gives no photometry, cropped or not.
            let image = (frame.image)
                .filter(|im| (im.width() as usize, im.height() as usize) == (w, h))
                .map(|im| win.image(im));
            let inside = Frame {
                camera: &camera,
                map: &map,
                image: image.as_ref(),
            };
            let mut m = measure_region(id, class, &region, &defects, inside, components)?;
            let b = m.pixel_box;
            m.pixel_box = [b[0] + win.x0, b[1] + win.y0, b[2] + win.x0, b[3] + win.y0];
            m.touches_border = touches_border(m.pixel_box, w, h);
            Some(m)
        })
        .collect()
}

/// Each instance's pixel box (x0, y0, x1, y1, exclusive), by id.
fn instance_boxes(instances: &[u32], width: usize) -> std::collections::BTreeMap<u32, [usize; 4]> {
    let mut boxes = std::collections::BTreeMap::new();
    for (p, &i) in instances.iter().enumerate().filter(|(_, i)| **i != 0) {
        let (x, y) = (p % width, p / width);
        let b = boxes.entry(i).or_insert([x, y, x + 1, y + 1]);
        *b = [b[0].min(x), b[1].min(y), b[2].max(x + 1), b[3].max(y + 1)];
    }
    boxes
}

fn touches_border(pixel_box: [usize; 4], width: usize, height: usize) -> bool {
    pixel_box[0] == 0 || pixel_box[1] == 0 || pixel_box[2] == width || pixel_box[3] == height
}

/// Crack fragments closer than this (pixels) are one crack: a crack that
/// crosses a formwork joint (5 mm, 12 pixels at 0.4 mm per pixel) loses its
/// pixels inside the joint's own dark line.
pub const CRACK_GAP_PX: f32 = 16.0;

/// Crack pieces whose tips face each other (within [`CRACK_LINK_ANGLE_DEG`])
/// across at most this gap on the surface (metres) are one crack: one that
/// crosses a 5 mm joint at a slant loses more of itself there than
/// [`CRACK_GAP_PX`] spans (bridge seed 5: 26 pixels at 0.4 mm per pixel).
pub const CRACK_LINK_M: f64 = 0.016;
pub const CRACK_LINK_ANGLE_DEG: f64 = 30.0;

/// A feature straight to within [`STRAIGHT_RMS_PX`] that runs this far on the
/// surface (metres) is a formwork joint or a groove, however few pixels it
/// spans: a route view sees a panel's joint, 1.2 m, as 50 pixels, while a
/// crack's path wanders off any line within a few centimetres.
pub const JOINT_MIN_LENGTH_M: f64 = 0.3;

/// Whether a crack mask's component `fit` is a joint or groove in `map`: straight
/// and long in pixels ([`STRAIGHT_EXTENT_PX`]) or on the surface
/// ([`JOINT_MIN_LENGTH_M`], between its ends' world points).
fn is_joint(fit: &LineFit, map: &WorldMap) -> bool {
    let on_surface = || surface_distance(map, fit.ends[0], fit.ends[1]).unwrap_or(0.0);
    fit.across_rms <= STRAIGHT_RMS_PX
        && (fit.extent >= STRAIGHT_EXTENT_PX || on_surface() >= JOINT_MIN_LENGTH_M)
}

/// The world distance (metres) between pixels `a` and `b` of `map`, when both
/// have a world point.
fn surface_distance(map: &WorldMap, a: usize, b: usize) -> Option<f64> {
    (map.valid[a] && map.valid[b]).then(|| camera::norm(camera::sub(map.points[b], map.points[a])))
}

/// The instances of a mask of `class` in a frame with world map `map` (`near`:
/// its [`edges::edge_distance_sq`], computed once per frame), rows first: each
/// 8-connected component one, except that crack pixels on the geometry's edges
/// and joints (`is_joint`) go, and crack fragments within [`CRACK_GAP_PX`],
/// or whose tips face across [`CRACK_LINK_M`], are one; instances along the
/// geometry's own edges are not defects ([`edges`]).
pub fn mask_instances(on: &[bool], class: DefectClass, map: &WorldMap, near: &[f32]) -> Vec<u32> {
    let (w, h) = (map.width, map.height);
    let label = match class {
        DefectClass::Crack => {
            // A joint that ran into an edge is straight once the edge's line is gone.
            let on = edges::off_edges(on, near);
            let on = drop_straight(&on, w, h, |f| is_joint(f, map));
            let (label, n) = grouped_components(&on, w, h, CRACK_GAP_PX);
            let on_surface = |a, b| surface_distance(map, a, b).is_some_and(|d| d <= CRACK_LINK_M);
            link_facing_tips(&label, n, w, CRACK_LINK_ANGLE_DEG, on_surface).0
        }
        _ => components(on, w, h).0,
    };
    edges::drop_along_edges(&label, near)
}

/// Measures each instance of `mask` ([`mask_instances`], `near` as there) as
/// one of `class`.
pub fn quantify_mask<C: ComponentLookup + ?Sized>(
    mask: &Mask,
    class: DefectClass,
    frame: Frame<'_>,
    near: &[f32],
    components_of: &C,
) -> Vec<DefectMeasurement> {
    let label = mask_instances(&to_bool(mask), class, frame.map, near);
    quantify_instances(&label, &|_| Some(class), &|_| None, frame, components_of)
}

/// The component (or none) most of `pts` lie on, and those of `pts` on it: a
/// mask that spills over an element's silhouette has points metres behind
/// it, which would stretch its box over other defects.
fn on_own_component<C: ComponentLookup + ?Sized>(
    pts: Vec<V3>,
    components: &C,
) -> (Option<String>, Vec<V3>) {
    let names: Vec<Option<String>> = pts.iter().map(|&p| components.component_at(p)).collect();
    let mut votes = BTreeMap::<Option<&str>, usize>::new();
    for n in &names {
        *votes.entry(n.as_deref()).or_default() += 1;
    }
    // Most votes; the first of equals (in name order), so the choice is deterministic.
    let owner = votes
        .iter()
        .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
        .and_then(|(n, _)| n.map(str::to_string));
    let Some(owner) = owner else {
        return (None, pts);
    };
    let kept = (pts.into_iter().zip(&names))
        .filter(|(_, n)| n.as_deref() == Some(owner.as_str()))
        .map(|(p, _)| p)
        .collect();
    (Some(owner), kept)
}

/// Measures one region; `None` when it has no valid world point.
pub fn measure_region<C: ComponentLookup + ?Sized>(
    instance: u32,
    class: DefectClass,
    region: &[bool],
    defects: &[bool],
    frame: Frame<'_>,
    components: &C,
) -> Option<DefectMeasurement> {
    let map = frame.map;
    let (w, h) = (map.width, map.height);
    let pts: Vec<V3> = (0..w * h)
        .filter(|&p| region[p] && map.valid[p])
        .map(|p| map.points[p])
        .collect();
    if pts.is_empty() {
        return None;
    }
    let (component, pts) = on_own_component(pts, components);
    let n = pts.len() as f64;
    let sum = pts.iter().fold([0.0; 3], |a, p| camera::add(a, *p));
    let centroid = camera::scale(sum, 1.0 / n);
    let mut bbox_min = [f64::INFINITY; 3];
    let mut bbox_max = [f64::NEG_INFINITY; 3];
    for p in &pts {
        for k in 0..3 {
            bbox_min[k] = bbox_min[k].min(p[k]);
            bbox_max[k] = bbox_max[k].max(p[k]);
        }
    }
    let mut pixel_box = [w, h, 0, 0];
    for p in (0..w * h).filter(|&p| region[p]) {
        let (x, y) = (p % w, p / w);
        pixel_box = [
            pixel_box[0].min(x),
            pixel_box[1].min(y),
            pixel_box[2].max(x + 1),
            pixel_box[3].max(y + 1),
        ];
    }
    let touches_border = touches_border(pixel_box, w, h);
    let mut m = DefectMeasurement {
        instance,
        class,
        pixels: pts.len(),
        component,
        centroid,
        bbox_min,
        bbox_max,
        length_mm: 0.0,
        max_width_mm: 0.0,
        mean_width_mm: 0.0,
        area_m2: 0.0,
        depth_mm: 0.0,
        volume_m3: 0.0,
        touches_border,
        pixel_box,
        width_method: "mask",
        mask_max_width_mm: 0.0,
        mask_mean_width_mm: 0.0,
    };
    match class {
        DefectClass::Spalling => {
            let g = measure_spall(region, defects, map, frame.camera)?;
            m.length_mm = g.extent_m * 1e3;
            m.max_width_mm = g.extent_m * 1e3;
            m.mean_width_mm = if g.extent_m > 0.0 {
                g.area_m2 / g.extent_m * 1e3
            } else {
                0.0
            };
            m.area_m2 = g.area_m2;
            (m.mask_max_width_mm, m.mask_mean_width_mm) = (m.max_width_mm, m.mean_width_mm);
            m.depth_mm = g.depth_m * 1e3;
            m.volume_m3 = g.volume_m3;
        }
        _ => {
            let g = measure_line(region, map);
            m.length_mm = g.length_m * 1e3;
            m.max_width_mm = g.max_width_m * 1e3;
            m.mean_width_mm = g.mean_width_m * 1e3;
            m.area_m2 = g.area_m2;
            (m.mask_max_width_mm, m.mask_mean_width_mm) = (m.max_width_mm, m.mean_width_mm);
            let photo = frame
                .image
                .filter(|_| class == DefectClass::Crack)
                .and_then(|img| photometric_width(img, region, map, g.length_m))
                // A width at or below zero is no measurement: keep the mask's.
                .filter(|p| p.max_width_m > 0.0 && p.mean_width_m > 0.0);
            if let Some(p) = photo {
                m.max_width_mm = p.max_width_m * 1e3;
                m.mean_width_mm = p.mean_width_m * 1e3;
                m.area_m2 = p.area_m2;
                m.width_method = "photometric";
            }
        }
    }
    Some(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat wall seen square-on, `footprint` metres per pixel.
    fn wall(w: usize, h: usize, footprint: f64) -> WorldMap {
        let points = (0..w * h)
            .map(|p| [(p % w) as f64 * footprint, (p / w) as f64 * footprint, 0.0])
            .collect();
        WorldMap {
            width: w,
            height: h,
            points,
            valid: vec![true; w * h],
        }
    }

    #[test]
    fn a_short_straight_line_is_a_joint_only_when_long_on_the_surface() {
        let (w, h) = (80, 60);
        let mut on = vec![false; w * h];
        // A straight line 40 pixels long and 2 wide, and a zig-zag crack.
        for x in 10..50 {
            on[10 * w + x] = true;
            on[11 * w + x] = true;
        }
        for x in 10..50 {
            let y = 40 + (x / 4) % 2 * 3;
            on[y * w + x] = true;
            on[(y + 1) * w + x] = true;
            on[(y + 2) * w + x] = true;
        }
        let kinds = |footprint: f64| {
            let map = wall(w, h, footprint);
            let near = vec![f32::INFINITY; w * h];
            let label = mask_instances(&on, DefectClass::Crack, &map, &near);
            (label[10 * w + 30] != 0, label[41 * w + 32] != 0)
        };
        // A route view, 25 mm per pixel: the line is 1 m of joint.
        assert_eq!(kinds(0.025), (false, true));
        // A close-up, 0.4 mm per pixel: 16 mm, too short for a joint.
        assert_eq!(kinds(0.0004), (true, true));
    }

    #[test]
    fn a_crack_broken_where_it_crosses_a_joint_is_one_crack_in_a_close_up() {
        let (w, h) = (160, 120);
        // A crack 3 pixels wide at a slant, wandering 3 pixels either way, its
        // pixels gone for 30 pixels along it: as where it crosses a joint's band.
        let on: Vec<bool> = (0..w * h)
            .map(|p| {
                let (x, y) = ((p % w) as f64, (p / w) as f64);
                let t = 0.8 * x + 0.6 * y;
                let off = (-0.6 * x + 0.8 * y - 20.0 - 3.0 * (t / 6.0).sin()).abs();
                off <= 1.0 && (10.0..140.0).contains(&t) && !(70.0..100.0).contains(&t)
            })
            .collect();
        let instances = |footprint: f64| {
            let map = wall(w, h, footprint);
            let near = vec![f32::INFINITY; w * h];
            let label = mask_instances(&on, DefectClass::Crack, &map, &near);
            let ids: std::collections::BTreeSet<u32> =
                label.into_iter().filter(|&l| l != 0).collect();
            ids.len()
        };
        // 0.4 mm per pixel: a 12 mm gap, one crack across it.
        assert_eq!(instances(0.0004), 1);
        // 2 mm per pixel: 60 mm apart on the surface, two cracks.
        assert_eq!(instances(0.002), 2);
    }
}
