//! Sphere collider: a point at distance ≤ r from the origin goes to last + (1 − f)(tangent − last),
//! the tangent point being origin + r · unit(x − origin) (PHYSICS.md).

use glam::DVec3;

pub fn collide(x: &mut DVec3, last: DVec3, origin: DVec3, radius: f64, friction: f64) {
    let d = *x - origin;
    let dist = d.length();
    if dist > radius || dist == 0.0 {
        return;
    }
    let tangent = origin + d * (radius / dist);
    *x = last + (1.0 - friction) * (tangent - last);
}
