//! Sphere collider: a point at distance ≤ r from the origin goes to last + (1 − f)(tangent − last),
//! the tangent point being origin + r · unit(x − origin) (PHYSICS.md).

use glam::DVec3;

use super::shape::{float, vec3, Shape, ShapeTable};
use super::{each_free_point, Collider};
use crate::lab::schema::{Effect::Live, Field, Kind::*, Limits};
use crate::lab::{error::LabError, raw::Source, section::Section};
use crate::mesh::{sphere_mesh, Mesh};
use crate::sim::Cloth;

/// `[[sphere]]`
#[derive(Clone, Debug, PartialEq)]
pub struct Sphere {
    pub origin: [f64; 3],
    pub radius: f64,
    pub friction: f64,
}

impl ShapeTable for Sphere {
    const TABLE: &'static str = "sphere";
    #[rustfmt::skip]
    const FIELDS: &'static [Field] = &[
        Field::new("sphere.origin", "m", "[0.5, 0.2, 0.5]", Vec3(Limits::ANY), Live, "centre"),
        Field::new("sphere.radius", "m", "0.2", Float(Limits::POSITIVE), Live, "radius"),
        Field::new("sphere.friction", "", "0.3", Float(Limits::UNIT), Live, "0 slides freely, 1 sticks"),
    ];

    fn read(t: &Section, _: &Source) -> Result<Self, LabError> {
        Ok(Sphere {
            origin: t.vec3("origin"),
            radius: t.f64("radius"),
            friction: t.f64("friction"),
        })
    }
}

impl Shape for Sphere {
    fn table(&self) -> &'static str {
        Self::TABLE
    }

    fn value(&self, key: &str) -> Option<toml_edit::Value> {
        Some(match key {
            "origin" => vec3(self.origin),
            "radius" => float(self.radius),
            "friction" => float(self.friction),
            _ => return None,
        })
    }

    fn collide(&self, cloth: &mut Cloth) {
        let (origin, radius, friction) =
            (DVec3::from_array(self.origin), self.radius, self.friction);
        each_free_point(cloth, |x, last| collide(x, last, origin, radius, friction))
    }

    fn penetration(&self, p: DVec3) -> f64 {
        (self.radius - p.distance(DVec3::from_array(self.origin))).max(0.0)
    }

    fn mesh(&self, lat: u32, lon: u32, _focus: DVec3) -> Mesh {
        sphere_mesh(DVec3::from_array(self.origin), self.radius, lat, lon)
    }

    /// A quarter of h covers a triangle's chord over the sphere (never below half its size).
    fn inset(&self, h: f64) -> Collider {
        let radius = (self.radius - 0.25 * h).max(self.radius * 0.5);
        Sphere {
            radius,
            ..self.clone()
        }
        .into()
    }
}

pub fn collide(x: &mut DVec3, last: DVec3, origin: DVec3, radius: f64, friction: f64) {
    let d = *x - origin;
    let dist = d.length();
    if dist > radius || dist == 0.0 {
        return;
    }
    let tangent = origin + d * (radius / dist);
    *x = last + (1.0 - friction) * (tangent - last);
}
