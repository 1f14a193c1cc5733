//! Plane collider: a point whose signed distance changed sign during the step goes to the crossing
//! point, offset SURFACE_OFFSET back to the side it came from, blended by (1 − f) against last.

use glam::DVec3;

use super::shape::{float, vec3, Shape, ShapeTable};
use super::{each_free_point, Collider};
use crate::lab::schema::{Effect::Live, Field, Kind::*, Limits};
use crate::lab::{error::LabError, raw::Source, section::Section};
use crate::mesh::{plane_mesh, Mesh};
use crate::sim::scene::SURFACE_OFFSET;
use crate::sim::{par, Cloth};

/// `[[plane]]`
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    pub point: [f64; 3],
    /// unit length after validation
    pub normal: [f64; 3],
    pub friction: f64,
}

impl Plane {
    /// The normal the response uses: normalised once more, as the scene always has.
    fn unit_normal(&self) -> DVec3 {
        DVec3::from_array(self.normal).normalize()
    }
}

impl ShapeTable for Plane {
    const TABLE: &'static str = "plane";
    #[rustfmt::skip]
    const FIELDS: &'static [Field] = &[
        Field::new("plane.point", "m", "[0.0, 0.0, 0.0]", Vec3(Limits::ANY), Live, "a point on the plane"),
        Field::new("plane.normal", "", "[0.0, 1.0, 0.0]", Vec3(Limits::ANY), Live,
            "normal, any non-zero length (normalised)"),
        Field::new("plane.friction", "", "0.5", Float(Limits::UNIT), Live, "0 slides freely, 1 sticks"),
    ];

    fn read(t: &Section, src: &Source) -> Result<Self, LabError> {
        let n = t.vec3("normal");
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if len == 0.0 || !len.is_finite() {
            return Err(src.error(
                &t.span("normal"),
                t.path("normal"),
                "must not be zero length",
            ));
        }
        Ok(Plane {
            point: t.vec3("point"),
            normal: n.map(|x| x / len),
            friction: t.f64("friction"),
        })
    }
}

impl Shape for Plane {
    fn table(&self) -> &'static str {
        Self::TABLE
    }

    fn value(&self, key: &str) -> Option<toml_edit::Value> {
        Some(match key {
            "point" => vec3(self.point),
            "normal" => vec3(self.normal),
            "friction" => float(self.friction),
            _ => return None,
        })
    }

    fn collide(&self, cloth: &mut Cloth) {
        let (point, normal, friction) = (
            DVec3::from_array(self.point),
            self.unit_normal(),
            self.friction,
        );
        if par::worth_it(cloth.pos.len()) {
            each_free_point(cloth, |x, last| collide(x, last, point, normal, friction))
        } else {
            let Cloth {
                pos, prev, pinned, ..
            } = cloth;
            collide_points(pos, prev, pinned, point, normal, friction)
        }
    }

    fn penetration(&self, p: DVec3) -> f64 {
        (-(p - DVec3::from_array(self.point)).dot(self.unit_normal())).max(0.0)
    }

    fn mesh(&self, _lat: u32, _lon: u32, focus: DVec3) -> Mesh {
        plane_mesh(DVec3::from_array(self.point), self.unit_normal(), focus)
    }

    /// A quarter of h covers the cloth lying on the plane.
    fn inset(&self, h: f64) -> Collider {
        let n = self.unit_normal().normalize_or_zero();
        let point = DVec3::from_array(self.point) - n * 0.25 * h;
        Plane {
            point: point.to_array(),
            ..self.clone()
        }
        .into()
    }

    /// A plane has no extent: the cloth's shadow on it (where the cloth will land) is framed.
    fn frame_points(&self, points: &mut Vec<DVec3>, cloth: usize, _lat: u32, _lon: u32) {
        let (point, nn) = (
            DVec3::from_array(self.point),
            self.unit_normal().normalize_or_zero(),
        );
        for k in 0..cloth {
            let h = (points[k] - point).dot(nn);
            if h > 0.0 {
                points.push(points[k] - nn * h);
            }
        }
    }

    fn plain(&self) -> bool {
        true
    }
}

pub fn collide(x: &mut DVec3, last: DVec3, point: DVec3, normal: DVec3, friction: f64) {
    let d1 = (last - point).dot(normal);
    let d2 = (*x - point).dot(normal);
    if (d1 >= 0.0) == (d2 >= 0.0) {
        return;
    }
    let t = d1 / (d1 - d2);
    let crossing = last + t * (*x - last);
    let side = if d1 >= 0.0 { 1.0 } else { -1.0 };
    let tangent = crossing + normal * (side * SURFACE_OFFSET);
    *x = last + (1.0 - friction) * (tangent - last);
}

/// [`collide`] for every point that is not pinned: the same results, with the sign test of both
/// distances done several points at a time where the level allows (`kernels::plane`), so only
/// the points that crossed (a few of a cloth lying on the plane) go through `collide`, which
/// recomputes the same distances.
pub fn collide_points(
    pos: &mut [DVec3],
    prev: &[DVec3],
    pinned: &[bool],
    point: DVec3,
    normal: DVec3,
    friction: f64,
) {
    assert!(prev.len() == pos.len() && pinned.len() == pos.len());
    let done = crate::sim::kernels::plane::each_crossing(pos, prev, point, normal, |q, x, last| {
        if !pinned[q] {
            collide(x, last, point, normal, friction);
        }
    });
    for k in done..pos.len() {
        if !pinned[k] {
            collide(&mut pos[k], prev[k], point, normal, friction);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::build::SplitMix64;

    #[test]
    fn collide_points_gives_the_bits_of_collide_point_by_point() {
        // 61 points (a tail), around a tilted plane, some crossing it, every fifth pinned, one
        // NaN
        let mut rng = SplitMix64(9);
        let mut r = |s: f64| DVec3::new(rng.uniform(-s, s), rng.uniform(-s, s), rng.uniform(-s, s));
        let (point, normal) = (
            DVec3::new(0.1, 0.2, -0.1),
            DVec3::new(0.3, 0.9, 0.1).normalize(),
        );
        let prev: Vec<DVec3> = (0..61).map(|_| r(0.5)).collect();
        let mut pos: Vec<DVec3> = prev.iter().map(|&p| p + r(0.4)).collect();
        pos[6].y = f64::NAN;
        let pinned: Vec<bool> = (0..61).map(|k| k % 5 == 2).collect();
        let mut want = pos.clone();
        for k in 0..61 {
            if !pinned[k] {
                collide(&mut want[k], prev[k], point, normal, 0.4);
            }
        }
        let moved = (0..61)
            .filter(|&k| want[k] != pos[k] && !want[k].is_nan())
            .count();
        assert!(moved >= 3, "only {moved} points crossed");
        let d = |q: DVec3| (q - point).dot(normal) >= 0.0;
        assert!(
            (0..61).any(|k| pinned[k] && d(prev[k]) != d(pos[k])),
            "no pinned point crossed"
        );
        collide_points(&mut pos, &prev, &pinned, point, normal, 0.4);
        let bits = |v: &[DVec3]| {
            v.iter()
                .map(|p| p.to_array().map(f64::to_bits))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&pos), bits(&want));
    }
}
