//! Capsule collider (the shape cloth tools use for limbs): every point within `radius` of the
//! segment a–b. A point at distance ≤ r from its closest point c on the segment goes to
//! last + (1 − f)(tangent − last), the tangent point being c + r · unit(x − c): the sphere's
//! response (PHYSICS.md) about the nearest point of the axis.

use glam::DVec3;

use super::shape::{float, vec3, Shape, ShapeTable};
use super::{each_free_point, Collider};
use crate::lab::schema::{Effect::Live, Field, Kind::*, Limits};
use crate::lab::{error::LabError, raw::Source, section::Section};
use crate::mesh::{Mesh, Vertex};
use crate::sim::Cloth;

/// `[[capsule]]`
#[derive(Clone, Debug, PartialEq)]
pub struct Capsule {
    /// end points of the axis, distinct after validation
    pub a: [f64; 3],
    pub b: [f64; 3],
    pub radius: f64,
    pub friction: f64,
}

impl ShapeTable for Capsule {
    const TABLE: &'static str = "capsule";
    #[rustfmt::skip]
    const FIELDS: &'static [Field] = &[
        Field::new("capsule.a", "m", "[0.2, 0.4, 0.5]", Vec3(Limits::ANY), Live, "one end of the axis"),
        Field::new("capsule.b", "m", "[0.8, 0.4, 0.5]", Vec3(Limits::ANY), Live,
            "the other end of the axis (not a)"),
        Field::new("capsule.radius", "m", "0.1", Float(Limits::POSITIVE), Live, "radius around the axis"),
        Field::new("capsule.friction", "", "0.3", Float(Limits::UNIT), Live, "0 slides freely, 1 sticks"),
    ];

    fn read(t: &Section, src: &Source) -> Result<Self, LabError> {
        let (a, b) = (t.vec3("a"), t.vec3("b"));
        if a == b {
            let key = if t.given("b") { "b" } else { "a" };
            return Err(src.error(
                &t.span(key),
                t.path(key),
                format!(
                    "must differ from {}: a capsule's axis needs two distinct end points \
                     (for a ball, use [[sphere]])",
                    if key == "b" { "a" } else { "b" }
                ),
            ));
        }
        Ok(Capsule {
            a,
            b,
            radius: t.f64("radius"),
            friction: t.f64("friction"),
        })
    }
}

/// The axis as the response uses it: start, direction (b − a) and 1 / |b − a|².
#[derive(Clone, Copy)]
struct Axis {
    a: DVec3,
    ab: DVec3,
    inv_len2: f64,
}

impl Axis {
    fn of(c: &Capsule) -> Axis {
        let (a, b) = (DVec3::from_array(c.a), DVec3::from_array(c.b));
        let ab = b - a;
        Axis {
            a,
            ab,
            inv_len2: 1.0 / ab.length_squared(),
        }
    }

    /// The point of the segment nearest `x`.
    #[inline(always)]
    fn closest(&self, x: DVec3) -> DVec3 {
        let t = ((x - self.a).dot(self.ab) * self.inv_len2).clamp(0.0, 1.0);
        self.a + self.ab * t
    }
}

fn collide(x: &mut DVec3, last: DVec3, axis: Axis, radius: f64, friction: f64) {
    let c = axis.closest(*x);
    let d = *x - c;
    let dist = d.length();
    if dist > radius || dist == 0.0 {
        return;
    }
    let tangent = c + d * (radius / dist);
    *x = last + (1.0 - friction) * (tangent - last);
}

impl Shape for Capsule {
    fn table(&self) -> &'static str {
        Self::TABLE
    }

    fn value(&self, key: &str) -> Option<toml_edit::Value> {
        Some(match key {
            "a" => vec3(self.a),
            "b" => vec3(self.b),
            "radius" => float(self.radius),
            "friction" => float(self.friction),
            _ => return None,
        })
    }

    fn collide(&self, cloth: &mut Cloth) {
        let (axis, radius, friction) = (Axis::of(self), self.radius, self.friction);
        each_free_point(cloth, |x, last| collide(x, last, axis, radius, friction))
    }

    fn penetration(&self, p: DVec3) -> f64 {
        (self.radius - p.distance(Axis::of(self).closest(p))).max(0.0)
    }

    /// A cylinder between two hemispheres, `lat` rings from pole to pole (half on each cap) and
    /// `lon` segments around the axis; u runs around the axis, v from b's pole to a's.
    fn mesh(&self, lat: u32, lon: u32, _focus: DVec3) -> Mesh {
        let (a, b) = (DVec3::from_array(self.a), DVec3::from_array(self.b));
        let up = (b - a).normalize();
        // a right-handed frame (e1, up, e3), so the rings wind like `sphere_mesh`'s
        let e1 = up.any_orthonormal_vector();
        let e3 = e1.cross(up);
        let (half, lon) = (lat.div_ceil(2).max(1), lon.max(3));
        let rows = 2 * (half + 1);
        let mut mesh = Mesh::default();
        for r in 0..rows {
            // rows 0..=half: b's cap down to its rim; then a's cap from its rim down to the pole
            let (end, step) = if r <= half { (b, r) } else { (a, r - 1) };
            let theta = std::f64::consts::FRAC_PI_2 * step as f64 / half as f64;
            for s in 0..=lon {
                let phi = std::f64::consts::TAU * s as f64 / lon as f64;
                let radial = e1 * phi.cos() + e3 * phi.sin();
                let n = radial * theta.sin() + up * theta.cos();
                let t = e3 * phi.cos() - e1 * phi.sin();
                let dv = radial * theta.cos() - up * theta.sin();
                let w = if n.cross(t).dot(dv) < 0.0 { -1.0 } else { 1.0 };
                mesh.vertices.push(Vertex {
                    position: (end + n * self.radius).as_vec3().to_array(),
                    normal: n.as_vec3().to_array(),
                    uv: [s as f32 / lon as f32, r as f32 / (rows - 1) as f32],
                    tangent: [t.x as f32, t.y as f32, t.z as f32, w],
                });
            }
        }
        let row = lon + 1;
        for r in 0..rows - 1 {
            for s in 0..lon {
                let p = r * row + s;
                let (q, u, v) = (p + 1, p + row, p + row + 1);
                // counter-clockwise seen from outside
                mesh.indices.extend_from_slice(&[p, q, u, q, v, u]);
            }
        }
        mesh
    }

    /// A quarter of h, as for the sphere: the chord of a cloth triangle over its caps is the
    /// deepest cut (over the cylinder it is shallower); never below half the radius.
    fn inset(&self, h: f64) -> Collider {
        let radius = (self.radius - 0.25 * h).max(self.radius * 0.5);
        Capsule {
            radius,
            ..self.clone()
        }
        .into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn capsule() -> Capsule {
        Capsule {
            a: [0.0, 0.0, 0.0],
            b: [1.0, 0.0, 0.0],
            radius: 0.2,
            friction: 0.0,
        }
    }

    #[test]
    fn depth_is_measured_from_the_nearest_point_of_the_axis() {
        let c = capsule();
        let depth = |p: [f64; 3]| c.penetration(DVec3::from_array(p));
        assert!(
            (depth([0.5, 0.15, 0.0]) - 0.05).abs() < 1e-12,
            "over the cylinder"
        );
        assert!((depth([-0.1, 0.0, 0.0]) - 0.1).abs() < 1e-12, "in a cap");
        assert_eq!(depth([1.25, 0.0, 0.0]), 0.0, "past a cap");
        assert_eq!(depth([0.5, 0.0, 0.3]), 0.0, "beside it");
    }

    #[test]
    fn a_point_inside_goes_to_the_surface_without_friction_and_stays_with_it() {
        let axis = Axis::of(&capsule());
        let (last, mut x) = (DVec3::new(0.3, 0.3, 0.0), DVec3::new(0.3, 0.1, 0.0));
        collide(&mut x, last, axis, 0.2, 0.0);
        assert!((x - DVec3::new(0.3, 0.2, 0.0)).length() < 1e-12, "{x}");
        let mut held = DVec3::new(0.4, 0.1, 0.0);
        collide(&mut held, last, axis, 0.2, 1.0);
        assert_eq!(held, last, "friction 1 keeps the pre-step position");
    }

    #[test]
    fn the_mesh_lies_on_the_surface_and_faces_outwards() {
        let c = capsule();
        let m = c.mesh(8, 12, DVec3::ZERO);
        let axis = Axis::of(&c);
        for v in &m.vertices {
            let p = DVec3::from_array(v.position.map(f64::from));
            let d = p.distance(axis.closest(p));
            assert!((d - 0.2).abs() < 1e-6, "vertex {p} at {d} from the axis");
        }
        for t in m.indices.chunks(3) {
            let at = |k: usize| m.vertices[t[k] as usize].position.map(f64::from);
            let p: [DVec3; 3] = std::array::from_fn(|k| DVec3::from_array(at(k)));
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            let centre = (p[0] + p[1] + p[2]) / 3.0;
            // degenerate triangles at the poles have no direction
            if n.length() > 1e-9 {
                assert!(
                    n.dot(centre - axis.closest(centre)) > 0.0,
                    "{t:?} faces inwards"
                );
            }
        }
    }
}
