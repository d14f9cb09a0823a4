//! Analytic scene geometry: axis-aligned boxes and axis-aligned cylinders in
//! metres, plus spall cavities (a spherical cap cut into a box face, with rebar
//! cylinders inside) that a ray can enter. Everything is solid and opaque, so a
//! ray only ever needs the first surface it meets from outside.

use super::math::{V3, v3};

/// Surface material, which picks the albedo function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Material {
    Concrete,
    Ground,
    Steel,
    Cable,
}

/// A cylinder along world axis `axis`, centred at `c` in the coordinates of the
/// two other axes (in the order `(axis+1)%3`, `(axis+2)%3`), between `lo` and `hi`
/// along the axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cyl {
    pub axis: usize,
    pub c: [f64; 2],
    pub r: f64,
    pub lo: f64,
    pub hi: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    Cuboid { min: V3, max: V3 },
    Cylinder(Cyl),
}

/// One structural component ("girder_1", "pier_cap", …).
#[derive(Clone, Debug)]
pub struct Part {
    pub component: String,
    pub shape: Shape,
    pub material: Material,
}

/// The two tangent axes of a face whose normal is axis `k`; surface coordinates
/// `(u, v)` are the world coordinates along them, so a texture or a crack drawn in
/// `(u, v)` sits at the same place in every view.
pub fn tangent_axes(k: usize) -> (usize, usize) {
    ((k + 1) % 3, (k + 2) % 3)
}

/// Box faces are numbered `2·axis + (1 if the outward normal is +axis)`.
pub fn box_face(face: u8) -> (usize, f64) {
    let k = usize::from(face / 2);
    (k, if face % 2 == 1 { 1.0 } else { -1.0 })
}

impl Part {
    /// For a box face: (normal axis, outward sign, plane coordinate).
    pub fn face_plane(&self, face: u8) -> Option<(usize, f64, f64)> {
        match self.shape {
            Shape::Cuboid { min, max } => {
                let (k, s) = box_face(face);
                Some((k, s, if s > 0.0 { max.get(k) } else { min.get(k) }))
            }
            Shape::Cylinder(_) => None,
        }
    }

    /// The world point at surface coordinates `(u, v)` of box face `face`.
    pub fn face_point(&self, face: u8, u: f64, v: f64) -> V3 {
        let (k, _, plane) = self.face_plane(face).unwrap_or((2, 1.0, 0.0));
        let (i, j) = tangent_axes(k);
        V3::default().with(k, plane).with(i, u).with(j, v)
    }

    /// The outward unit normal of box face `face`.
    pub fn face_normal(&self, face: u8) -> V3 {
        let (k, s) = box_face(face);
        V3::unit(k) * s
    }

    /// The `(u, v)` extent of a face: box faces, or a cylinder's side (face 0:
    /// arc length × axial coordinate) and caps (faces 1, 2).
    pub fn face_rect(&self, face: u8) -> [[f64; 2]; 2] {
        match self.shape {
            Shape::Cuboid { min, max } => {
                let (k, _) = box_face(face);
                let (i, j) = tangent_axes(k);
                [[min.get(i), max.get(i)], [min.get(j), max.get(j)]]
            }
            Shape::Cylinder(c) if face == 0 => [[0.0, std::f64::consts::TAU * c.r], [c.lo, c.hi]],
            Shape::Cylinder(c) => [[c.c[0] - c.r, c.c[0] + c.r], [c.c[1] - c.r, c.c[1] + c.r]],
        }
    }
}

/// A spall: the part of a ball below box face `face` of `part` is air. `centre`
/// is the cap's centre on the original surface, `radius` its radius there.
#[derive(Clone, Debug)]
pub struct Cavity {
    pub part: usize,
    pub face: u8,
    pub centre: V3,
    pub normal: V3,
    pub radius: f64,
    pub sphere_c: V3,
    pub sphere_r: f64,
    /// Reinforcing bars behind the surface; the parts inside the ball are exposed.
    pub bars: Vec<Cyl>,
}

/// What a ray hit: an ordinary surface, the wall of cavity `i`, or a bar in it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HitKind {
    Surface,
    Cavity(usize),
    Rebar(usize),
}

#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f64,
    pub point: V3,
    pub normal: V3,
    pub part: usize,
    pub face: u8,
    pub u: f64,
    pub v: f64,
    pub kind: HitKind,
}

/// How far secondary rays start off their surface, against self-hits.
pub const NUDGE: f64 = 1e-6;

/// Ray–box entry: `(t, face)` when `o` is outside and the ray enters after `tmin`.
fn hit_box(min: V3, max: V3, o: V3, d: V3, tmin: f64) -> Option<(f64, u8)> {
    let (mut t0, mut t1, mut face) = (f64::NEG_INFINITY, f64::INFINITY, 0u8);
    for k in 0..3 {
        let (ok, dk) = (o.get(k), d.get(k));
        if dk.abs() < 1e-15 {
            if ok < min.get(k) || ok > max.get(k) {
                return None;
            }
            continue;
        }
        let (a, b) = ((min.get(k) - ok) / dk, (max.get(k) - ok) / dk);
        // Entering through the min face when travelling +k, the max face when −k.
        let (near, far, f) = if a < b {
            (a, b, 2 * k)
        } else {
            (b, a, 2 * k + 1)
        };
        if near > t0 {
            t0 = near;
            face = f as u8;
        }
        t1 = t1.min(far);
    }
    (t0 <= t1 && t0 > tmin).then_some((t0, face))
}

/// Ray–cylinder entry from outside: `(t, outward normal, face)`.
pub fn hit_cyl(c: &Cyl, o: V3, d: V3, tmin: f64, caps: bool) -> Option<(f64, V3, u8)> {
    let (i, j) = tangent_axes(c.axis);
    let (ox, oy) = (o.get(i) - c.c[0], o.get(j) - c.c[1]);
    let (dx, dy) = (d.get(i), d.get(j));
    let mut best: Option<(f64, V3, u8)> = None;
    let a = dx * dx + dy * dy;
    let cc = ox * ox + oy * oy - c.r * c.r;
    if a > 1e-15 {
        let b = ox * dx + oy * dy;
        let disc = b * b - a * cc;
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / a;
            let along = o.get(c.axis) + t * d.get(c.axis);
            if t > tmin && (c.lo..=c.hi).contains(&along) {
                let n = V3::default().with(i, ox + t * dx).with(j, oy + t * dy);
                best = Some((t, n * (1.0 / c.r), 0));
            }
        }
    }
    let dk = d.get(c.axis);
    if caps && dk.abs() > 1e-15 {
        // Only the cap facing the ray can be an entry point.
        let (plane, face, sign) = if dk > 0.0 {
            (c.lo, 1, -1.0)
        } else {
            (c.hi, 2, 1.0)
        };
        let t = (plane - o.get(c.axis)) / dk;
        let (px, py) = (ox + t * dx, oy + t * dy);
        if t > tmin && px * px + py * py <= c.r * c.r && best.is_none_or(|b| t < b.0) {
            best = Some((t, V3::unit(c.axis) * sign, face));
        }
    }
    best
}

/// Both roots of a ray against a sphere, if it meets it.
fn sphere_roots(centre: V3, r: f64, o: V3, d: V3) -> Option<(f64, f64)> {
    let oc = o - centre;
    let b = oc.dot(d);
    let disc = b * b - (oc.dot(oc) - r * r);
    (disc >= 0.0).then(|| (-b - disc.sqrt(), -b + disc.sqrt()))
}

/// The first bar of `cav` that the ray enters within `(tmin, tmax)`.
fn hit_bars(cav: &Cavity, o: V3, d: V3, tmin: f64, tmax: f64) -> Option<(f64, V3)> {
    cav.bars
        .iter()
        .filter_map(|b| hit_cyl(b, o, d, tmin, false))
        .filter(|h| h.0 < tmax)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(t, n, _)| (t, n))
}

/// The analytic scene: parts plus the cavities of the epoch being rendered.
#[derive(Clone, Debug, Default)]
pub struct World {
    pub parts: Vec<Part>,
}

impl World {
    fn first_part_hit(&self, o: V3, d: V3, tmin: f64) -> Option<(f64, usize, u8, V3)> {
        let mut best: Option<(f64, usize, u8, V3)> = None;
        for (p, part) in self.parts.iter().enumerate() {
            let hit = match &part.shape {
                Shape::Cuboid { min, max } => {
                    hit_box(*min, *max, o, d, tmin).map(|(t, f)| (t, f, part.face_normal(f)))
                }
                Shape::Cylinder(c) => hit_cyl(c, o, d, tmin, true).map(|(t, n, f)| (t, f, n)),
            };
            if let Some((t, f, n)) = hit
                && best.is_none_or(|b| t < b.0)
            {
                best = Some((t, p, f, n));
            }
        }
        best
    }

    /// Surface coordinates of `point` on face `face` of `part`.
    pub fn uv(&self, part: usize, face: u8, point: V3) -> (f64, f64) {
        match &self.parts[part].shape {
            Shape::Cylinder(c) if face == 0 => {
                let (i, j) = tangent_axes(c.axis);
                let a = (point.get(j) - c.c[1]).atan2(point.get(i) - c.c[0]);
                (a.rem_euclid(std::f64::consts::TAU) * c.r, point.get(c.axis))
            }
            Shape::Cylinder(c) => {
                let (i, j) = tangent_axes(c.axis);
                (point.get(i), point.get(j))
            }
            Shape::Cuboid { .. } => {
                let (i, j) = tangent_axes(usize::from(face / 2));
                (point.get(i), point.get(j))
            }
        }
    }

    /// The first surface along the ray `o + t·d` (`d` unit), entering cavities.
    pub fn trace(&self, o: V3, d: V3, cavities: &[Cavity]) -> Option<Hit> {
        let (t, part, face, normal) = self.first_part_hit(o, d, 0.0)?;
        let point = o + d * t;
        for (ci, cav) in cavities.iter().enumerate() {
            if cav.part != part || cav.face != face || (point - cav.centre).len() >= cav.radius {
                continue;
            }
            // The ray crossed the original surface inside the cap: it travels
            // through air until it leaves the ball (the cavity wall) or meets a bar.
            let Some((_, t_exit)) = sphere_roots(cav.sphere_c, cav.sphere_r, o, d) else {
                continue;
            };
            if let Some((tb, nb)) = hit_bars(cav, o, d, t, t_exit) {
                let q = o + d * tb;
                let (u, v) = self.uv(part, face, q);
                return Some(Hit {
                    t: tb,
                    point: q,
                    normal: nb,
                    part,
                    face,
                    u,
                    v,
                    kind: HitKind::Rebar(ci),
                });
            }
            let q = o + d * t_exit.max(t);
            let n = (cav.sphere_c - q).norm();
            let (u, v) = self.uv(part, face, q);
            return Some(Hit {
                t: t_exit.max(t),
                point: q,
                normal: n,
                part,
                face,
                u,
                v,
                kind: HitKind::Cavity(ci),
            });
        }
        let (u, v) = self.uv(part, face, point);
        Some(Hit {
            t,
            point,
            normal,
            part,
            face,
            u,
            v,
            kind: HitKind::Surface,
        })
    }

    /// Whether anything blocks `o + t·l` for `0 < t < max_t`; `from` says where `o`
    /// lies, because a point inside a cavity must first get out of it.
    pub fn occluded(&self, o: V3, l: V3, max_t: f64, from: HitKind, cavities: &[Cavity]) -> bool {
        let (mut o, mut max_t) = (o, max_t);
        if let HitKind::Cavity(ci) | HitKind::Rebar(ci) = from {
            let cav = &cavities[ci];
            let t_exit = sphere_roots(cav.sphere_c, cav.sphere_r, o, l).map_or(0.0, |r| r.1);
            let ln = l.dot(cav.normal);
            let t_plane = if ln > 1e-12 {
                -(o - cav.centre).dot(cav.normal) / ln
            } else {
                f64::INFINITY
            };
            let t_out = t_plane.max(0.0);
            if t_exit < t_out || hit_bars(cav, o, l, NUDGE, t_out.min(max_t)).is_some() {
                return true;
            }
            if t_out >= max_t {
                return false;
            }
            o = o + l * t_out + cav.normal * NUDGE;
            max_t -= t_out;
        }
        // Any blocker will do: stop at the first part in the way.
        self.parts.iter().any(|part| match &part.shape {
            Shape::Cuboid { min, max } => {
                hit_box(*min, *max, o, l, 0.0).is_some_and(|h| h.0 < max_t)
            }
            Shape::Cylinder(c) => hit_cyl(c, o, l, 0.0, true).is_some_and(|h| h.0 < max_t),
        })
    }
}

/// A box from two corners (any order).
pub fn cuboid(component: &str, a: [f64; 3], b: [f64; 3], material: Material) -> Part {
    let min = v3(a[0].min(b[0]), a[1].min(b[1]), a[2].min(b[2]));
    let max = v3(a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2]));
    Part {
        component: component.into(),
        shape: Shape::Cuboid { min, max },
        material,
    }
}

/// A cylinder part (see [`Cyl`]).
pub fn cylinder(component: &str, cyl: Cyl, material: Material) -> Part {
    Part {
        component: component.into(),
        shape: Shape::Cylinder(cyl),
        material,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_hit_boxes_cylinders_and_cavity_floors() {
        let mut w = World::default();
        w.parts.push(cuboid(
            "slab",
            [-1.0, -1.0, -0.5],
            [1.0, 1.0, 0.0],
            Material::Concrete,
        ));
        let down = v3(0.0, 0.0, -1.0);
        let h = w.trace(v3(0.3, 0.2, 2.0), down, &[]).unwrap();
        assert!((h.t - 2.0).abs() < 1e-12 && h.face == 5 && h.kind == HitKind::Surface);
        // A 50 mm deep cap of radius 0.1 m centred at the origin of the top face.
        let (a, depth) = (0.1, 0.05);
        let r = (a * a + depth * depth) / (2.0 * depth);
        let cav = Cavity {
            part: 0,
            face: 5,
            centre: v3(0.0, 0.0, 0.0),
            normal: v3(0.0, 0.0, 1.0),
            radius: a,
            sphere_c: v3(0.0, 0.0, r - depth),
            sphere_r: r,
            bars: vec![],
        };
        let h = w
            .trace(v3(0.0, 0.0, 2.0), down, std::slice::from_ref(&cav))
            .unwrap();
        assert!((h.point.z + depth).abs() < 1e-12 && h.kind == HitKind::Cavity(0));
        // Straight up out of the cavity is free; sideways runs into its wall.
        assert!(!w.occluded(
            h.point + h.normal * NUDGE,
            v3(0.0, 0.0, 1.0),
            f64::INFINITY,
            h.kind,
            std::slice::from_ref(&cav)
        ));
        assert!(w.occluded(
            h.point + h.normal * NUDGE,
            v3(1.0, 0.0, 0.0),
            f64::INFINITY,
            h.kind,
            &[cav]
        ));
        let col = Cyl {
            axis: 2,
            c: [3.0, 0.0],
            r: 0.5,
            lo: 0.0,
            hi: 4.0,
        };
        let (t, n, f) = hit_cyl(&col, v3(0.0, 0.0, 1.0), v3(1.0, 0.0, 0.0), 0.0, true).unwrap();
        assert!((t - 2.5).abs() < 1e-12 && (n.x + 1.0).abs() < 1e-12 && f == 0);
    }
}
