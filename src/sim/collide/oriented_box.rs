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

use crate::sim::scene::SURFACE_OFFSET;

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
