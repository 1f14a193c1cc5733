//! Where the renderer puts the camera and the colliders: `view.fit`'s framing of a scene, kept
//! while the scene holds still, and the inset that keeps a collider's mesh under the cloth on it.

use glam::DVec3;

use super::{camera, FrameInput};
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

/// `c` shrunk for drawing, `h` being the cloth's grid spacing (each shape says by how much).
pub(super) fn inset_collider(c: &Collider, h: f64) -> Collider {
    c.shape().inset(h)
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
        c.shape()
            .frame_points(&mut points, n, view.sphere_lat, view.sphere_lon);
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
