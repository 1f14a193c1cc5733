//! Where the renderer puts the camera and the colliders: `view.fit`'s framing of a scene, kept
//! while the scene holds still, and the inset that keeps a collider's mesh under the cloth on it.

use glam::DVec3;

use super::{camera, mesh, FrameInput};
use crate::lab::ViewSpec;
use crate::sim::{Cloth, Collider};

/// How far inside its true surface a collider is drawn: the cloth's points rest on the surface,
/// and the flat triangles between them (and the collider's own flat faces) cut into it, so a
/// collider drawn at its true size shows through the cloth lying on it. The inset is in units of
/// the cloth's grid spacing h.
pub(super) fn collider_inset(cloth: &Cloth) -> f64 {
    match (cloth.rest_pos.first(), cloth.rest_pos.get(1)) {
        (Some(a), Some(b)) => a.distance(*b),
        _ => 0.0,
    }
}

/// `c` shrunk for drawing (never below half its size), `h` being the cloth's grid spacing: a
/// quarter of h covers a triangle's chord over a sphere and the cloth lying on a plane; a box
/// takes 0.7 h, about as deep as a triangle across one of its corners cuts into it.
pub(super) fn inset_collider(c: &Collider, h: f64) -> Collider {
    let mut c = c.clone();
    match &mut c {
        Collider::Sphere { radius, .. } => *radius = (*radius - 0.25 * h).max(*radius * 0.5),
        Collider::Box { half_extents, .. } => {
            *half_extents = (*half_extents - DVec3::splat(0.7 * h)).max(*half_extents * 0.5)
        }
        Collider::Plane { point, normal, .. } => *point -= normal.normalize_or_zero() * 0.25 * h,
    }
    c
}

/// Where `view.fit` put the camera, kept while the scene and the camera's angles stay the same,
/// so that the view holds still while the cloth moves in it.
pub(super) struct Framing {
    key: (Vec<Collider>, [u64; 3], (u32, u32), usize),
    target: [f64; 3],
    distance: f64,
}

/// What a framing looks at: the cloth's points, the solids' mesh vertices, and the cloth's
/// shadow on each plane it is above (where it will land), since a plane itself has no extent.
pub fn scene_points(cloth: &Cloth, colliders: &[Collider], view: &ViewSpec) -> Vec<DVec3> {
    let mut points: Vec<DVec3> = cloth
        .pos
        .iter()
        .copied()
        .filter(|p| p.is_finite())
        .collect();
    let n = points.len();
    for c in colliders {
        match c {
            Collider::Plane { point, normal, .. } => {
                let nn = normal.normalize_or_zero();
                for k in 0..n {
                    let h = (points[k] - *point).dot(nn);
                    if h > 0.0 {
                        points.push(points[k] - nn * h);
                    }
                }
            }
            _ => {
                let m = mesh::collider_mesh(c, view.sphere_lat, view.sphere_lon, DVec3::ZERO);
                points.extend(
                    m.vertices
                        .iter()
                        .map(|v| DVec3::from_array(v.position.map(f64::from))),
                );
            }
        }
    }
    points
}

/// The view a frame is drawn with: `frame.view`, or where `view.fit` places the camera.
pub(super) fn view_for(cache: &mut Option<Framing>, frame: &FrameInput) -> ViewSpec {
    let view = frame.view;
    if !view.fit {
        return view.clone();
    }
    let key = (
        frame.colliders.to_vec(),
        [view.yaw, view.pitch, view.fov].map(f64::to_bits),
        (frame.width, frame.height),
        frame.cloth.pos.len(),
    );
    if cache.as_ref().is_none_or(|f| f.key != key) {
        let points = scene_points(frame.cloth, frame.colliders, view);
        let fitted = camera::framed(view, &points, frame.width, frame.height);
        *cache = Some(Framing {
            key,
            target: fitted.target,
            distance: fitted.distance,
        });
    }
    let f = cache.as_ref().expect("set above");
    ViewSpec {
        target: f.target,
        distance: f.distance,
        fit: false,
        ..view.clone()
    }
}
