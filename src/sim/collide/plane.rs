//! Plane collider: a point whose signed distance changed sign during the step goes to the crossing
//! point, offset SURFACE_OFFSET back to the side it came from, blended by (1 − f) against last.

use glam::DVec3;

use crate::sim::scene::SURFACE_OFFSET;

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
