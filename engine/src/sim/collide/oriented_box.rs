//! Oriented box collider that lets cloth come to rest on faces, edges and corners.
//!
//! The write-up's box pushes a point out along whatever face is nearest now, so a point hanging
//! over an edge flips between two faces step after step and never settles. Here a point found
//! inside leaves through a face it was outside of before the step (its previous side), the
//! shallowest one if it was outside of several (it came over an edge or a corner); only when it
//! was already inside does the nearest face decide. The normal coordinate lands exactly
//! SURFACE_OFFSET outside that face, so the point is never left inside, and friction scales only
//! the tangential motion of the step by (1 − f), so resting contact has no normal bounce.

use glam::{DMat3, DVec3};

use super::shape::{float, vec3, Shape, ShapeTable};
use super::{each_free_point, Collider};
use crate::lab::schema::{Effect::Live, Field, Kind::*, Limits};
use crate::lab::{error::LabError, raw::Source, section::Section};
use crate::mesh::{box_mesh, Mesh};
use crate::sim::scene::SURFACE_OFFSET;
use crate::sim::Cloth;

/// `[[box]]`: world = center + rotation · local, |local| ≤ half_extents.
#[derive(Clone, Debug, PartialEq)]
pub struct OrientedBox {
    pub center: [f64; 3],
    pub half_extents: [f64; 3],
    /// degrees, Euler angles applied in x, then y, then z order
    pub rotation: [f64; 3],
    pub friction: f64,
}

impl OrientedBox {
    /// The rotation as a matrix: x first, then y, then z, so world = Rz·Ry·Rx·local.
    pub fn rotation_matrix(&self) -> DMat3 {
        let [rx, ry, rz] = self.rotation.map(f64::to_radians);
        DMat3::from_rotation_z(rz) * DMat3::from_rotation_y(ry) * DMat3::from_rotation_x(rx)
    }
}

impl ShapeTable for OrientedBox {
    const TABLE: &'static str = "box";
    #[rustfmt::skip]
    const FIELDS: &'static [Field] = &[
        Field::new("box.center", "m", "[0.5, 0.2, 0.5]", Vec3(Limits::ANY), Live, "centre"),
        Field::new("box.half_extents", "m", "[0.2, 0.2, 0.2]", Vec3(Limits::POSITIVE), Live, "half sizes along its axes"),
        Field::new("box.rotation", "deg", "[0.0, 0.0, 0.0]", Vec3(Limits::ANY), Live,
            "Euler angles applied about x, then y, then z"),
        Field::new("box.friction", "", "0.5", Float(Limits::UNIT), Live, "0 slides freely, 1 sticks"),
    ];

    fn read(t: &Section, _: &Source) -> Result<Self, LabError> {
        Ok(OrientedBox {
            center: t.vec3("center"),
            half_extents: t.vec3("half_extents"),
            rotation: t.vec3("rotation"),
            friction: t.f64("friction"),
        })
    }
}

impl Shape for OrientedBox {
    fn table(&self) -> &'static str {
        Self::TABLE
    }

    fn value(&self, key: &str) -> Option<toml_edit::Value> {
        Some(match key {
            "center" => vec3(self.center),
            "half_extents" => vec3(self.half_extents),
            "rotation" => vec3(self.rotation),
            "friction" => float(self.friction),
            _ => return None,
        })
    }

    fn collide(&self, cloth: &mut Cloth) {
        let (center, half, rotation, friction) = (
            DVec3::from_array(self.center),
            DVec3::from_array(self.half_extents),
            self.rotation_matrix(),
            self.friction,
        );
        each_free_point(cloth, |x, last| {
            collide(x, last, center, half, rotation, friction)
        })
    }

    fn penetration(&self, p: DVec3) -> f64 {
        let l = self.rotation_matrix().transpose() * (p - DVec3::from_array(self.center));
        let depth = DVec3::from_array(self.half_extents) - l.abs();
        depth.min_element().max(0.0)
    }

    fn mesh(&self, _lat: u32, _lon: u32, _focus: DVec3) -> Mesh {
        box_mesh(
            DVec3::from_array(self.center),
            DVec3::from_array(self.half_extents),
            self.rotation_matrix(),
        )
    }

    /// 0.7 h, about as deep as a triangle across one of its corners cuts into it (never below
    /// half its size).
    fn inset(&self, h: f64) -> Collider {
        let half = DVec3::from_array(self.half_extents);
        let half = (half - DVec3::splat(0.7 * h)).max(half * 0.5);
        OrientedBox {
            half_extents: half.to_array(),
            ..self.clone()
        }
        .into()
    }
}

pub fn collide(
    x: &mut DVec3,
    last: DVec3,
    center: DVec3,
    half: DVec3,
    rotation: DMat3,
    friction: f64,
) {
    let to_local = rotation.transpose();
    let l = to_local * (*x - center);
    // contact starts at the offset skin, not at the faces: a point held SURFACE_OFFSET out by a
    // pressing force would otherwise fly free for a step, hit, and bounce back up, a buzz that
    // keeps a draped cloth from ever coming to rest
    let skin = half + DVec3::splat(SURFACE_OFFSET);
    if !(l.x.abs() < skin.x && l.y.abs() < skin.y && l.z.abs() < skin.z) {
        return;
    }
    let lp = to_local * (last - center);
    // (axis, sign of the face, depth of l below that face)
    let mut best: Option<(usize, f64, f64)> = None;
    for k in 0..3 {
        if lp[k].abs() >= half[k] {
            let sign = lp[k].signum();
            let depth = skin[k] - sign * l[k];
            if best.is_none_or(|b| depth < b.2) {
                best = Some((k, sign, depth));
            }
        }
    }
    let (axis, sign, _) = best.unwrap_or_else(|| {
        // already inside before the step: the nearest face
        let mut nearest = (0, 1.0, f64::INFINITY);
        for k in 0..3 {
            let depth = skin[k] - l[k].abs();
            if depth < nearest.2 {
                let sign = if l[k] >= 0.0 { 1.0 } else { -1.0 };
                nearest = (k, sign, depth);
            }
        }
        nearest
    });
    let mut q = lp + (1.0 - friction) * (l - lp);
    q[axis] = sign * (half[axis] + SURFACE_OFFSET);
    *x = center + rotation * q;
}
