//! Collisions: solid objects (sphere, plane, oriented box) and the cloth with itself.
//!
//! Every solid-object response moves a point that ended inside back to the surface and blends its
//! motion against its pre-step position (`cloth.prev`) by (1 − friction), the course's model.

pub mod near_list;
pub mod oriented_box;
pub mod plane;
pub mod self_collision;
pub mod spatial_hash;
pub mod sphere;

pub use near_list::NearList;
pub use spatial_hash::SpatialHash;

use glam::DVec3;

use crate::sim::{par, Cloth, Collider};

/// Collides every free point with every collider, in the scene's order.
///
/// One pass over the points per collider, each with its own monomorphic loop (a point still meets
/// the colliders in the scene's order, and points are independent, so this is the same as every
/// point meeting all colliders in turn).
pub fn collide_all(cloth: &mut Cloth, colliders: &[Collider]) {
    for c in colliders {
        match *c {
            Collider::Sphere {
                origin,
                radius,
                friction,
            } => each_free_point(cloth, |x, last| {
                sphere::collide(x, last, origin, radius, friction)
            }),
            Collider::Plane {
                point,
                normal,
                friction,
            } => {
                if par::worth_it(cloth.pos.len()) {
                    each_free_point(cloth, |x, last| {
                        plane::collide(x, last, point, normal, friction)
                    })
                } else {
                    let Cloth {
                        pos, prev, pinned, ..
                    } = cloth;
                    plane::collide_points(pos, prev, pinned, point, normal, friction)
                }
            }
            Collider::Box {
                center,
                half_extents,
                rotation,
                friction,
            } => each_free_point(cloth, |x, last| {
                oriented_box::collide(x, last, center, half_extents, rotation, friction)
            }),
        }
    }
}

/// `respond(position, pre-step position)` for every point that is not pinned.
#[inline(always)]
fn each_free_point(cloth: &mut Cloth, respond: impl Fn(&mut DVec3, DVec3) + Sync) {
    let (pinned, prev) = (&cloth.pinned, &cloth.prev);
    if !par::worth_it(cloth.pos.len()) {
        // its own loop, so `respond` is inlined into it (through `fill_in_place` it was a call
        // per point)
        for ((x, &last), &pinned) in cloth.pos.iter_mut().zip(prev).zip(pinned) {
            if !pinned {
                respond(x, last);
            }
        }
        return;
    }
    par::fill_in_place(&mut cloth.pos, |k, x| {
        if !pinned[k] {
            respond(x, prev[k]);
        }
    });
}

/// How deep `p` is inside `collider` (0 when outside or on the surface), metres. Tests and checks
/// use it to state "no point inside".
pub fn penetration(collider: &Collider, p: DVec3) -> f64 {
    match *collider {
        Collider::Sphere { origin, radius, .. } => (radius - p.distance(origin)).max(0.0),
        Collider::Plane { point, normal, .. } => (-(p - point).dot(normal)).max(0.0),
        Collider::Box {
            center,
            half_extents,
            rotation,
            ..
        } => {
            let l = rotation.transpose() * (p - center);
            let depth = half_extents - l.abs();
            depth.min_element().max(0.0)
        }
    }
}
