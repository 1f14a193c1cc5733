//! The orbit camera of `[view]`: where the eye is and the matrix that takes world points to clip
//! space (WebGPU depth 0..1), and the framing of a scene (`view.fit`). Tests use `project` to find
//! the pixel a world point lands on.

use glam::{DVec3, Mat4, Vec3, Vec4Swizzles};

use crate::lab::ViewSpec;

/// Near and far planes, metres: the labs live within a few metres of the target.
const NEAR: f32 = 0.05;
const FAR: f32 = 100.0;

/// An orbit camera: `distance` from `target`, `yaw` degrees around +y (0 = on the +z side),
/// `pitch` degrees above the horizon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub view_proj: Mat4,
}

impl Camera {
    pub fn orbit(view: &ViewSpec, width: u32, height: u32) -> Camera {
        let (yaw, pitch) = (view.yaw.to_radians(), view.pitch.to_radians());
        let target = Vec3::from_array(view.target.map(|x| x as f32));
        let dir = Vec3::new(
            (pitch.cos() * yaw.sin()) as f32,
            pitch.sin() as f32,
            (pitch.cos() * yaw.cos()) as f32,
        );
        let eye = target + dir * view.distance as f32;
        // Straight above or below, +y cannot be "up": use −z then, so the matrix stays defined.
        let up = if dir.y.abs() > 0.999 {
            Vec3::NEG_Z
        } else {
            Vec3::Y
        };
        let view_m = glam::camera::rh::view::look_at_mat4(eye, target, up);
        let aspect = width as f32 / height.max(1) as f32;
        let proj = glam::camera::rh::proj::directx::perspective(
            (view.fov as f32).to_radians(),
            aspect,
            NEAR,
            FAR,
        );
        Camera {
            eye,
            target,
            view_proj: proj * view_m,
        }
    }

    /// The pixel (x right, y down, centre of pixel at +0.5) a world point lands on, and its depth;
    /// None behind the eye.
    pub fn project(&self, p: Vec3, width: u32, height: u32) -> Option<(f32, f32, f32)> {
        let clip = self.view_proj * p.extend(1.0);
        if clip.w <= 0.0 {
            return None;
        }
        let ndc = clip.xyz() / clip.w;
        Some((
            (ndc.x + 1.0) * 0.5 * width as f32,
            (1.0 - ndc.y) * 0.5 * height as f32,
            ndc.z,
        ))
    }
}

/// Of the frame's smaller half-extent, the share the framed scene may fill: a margin for the
/// cloth's motion after it was framed and for the points' spacing.
const FILL: f64 = 0.85;

/// The orbit basis of yaw and pitch: the unit vector from target to eye, and right and up.
fn basis(yaw_deg: f64, pitch_deg: f64) -> (DVec3, DVec3, DVec3) {
    let (yaw, pitch) = (yaw_deg.to_radians(), pitch_deg.to_radians());
    let back = DVec3::new(
        pitch.cos() * yaw.sin(),
        pitch.sin(),
        pitch.cos() * yaw.cos(),
    );
    let up_hint = if back.y.abs() > 0.999 {
        DVec3::NEG_Z
    } else {
        DVec3::Y
    };
    let right = up_hint.cross(back).normalize();
    (back, right, back.cross(right))
}

/// `view` with its target and distance chosen so that `points` fill the frame (aspect
/// `width / height`) from the view's yaw, pitch and field of view; `view` itself when it has
/// no points to frame. Every point lands inside the frame, with a margin (`FILL`).
pub fn framed(view: &ViewSpec, points: &[DVec3], width: u32, height: u32) -> ViewSpec {
    let mut out = view.clone();
    if points.is_empty() {
        return out;
    }
    let (back, right, up) = basis(view.yaw, view.pitch);
    let ty = (view.fov.to_radians() * 0.5).tan() * FILL;
    let tx = ty * width as f64 / height.max(1) as f64;
    let (lo, hi) = points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let mut target = (lo + hi) * 0.5;
    let mut distance = 0.0;
    // The nearest eye on the line through `target` that sees every point, then the target moved
    // to the middle of what it sees; twice is enough for the shift to settle.
    for _ in 0..3 {
        distance = points
            .iter()
            .map(|p| {
                let q = *p - target;
                let z = q.dot(back);
                z + (q.dot(right).abs() / tx).max(q.dot(up).abs() / ty)
            })
            .fold(f64::NEG_INFINITY, f64::max)
            .max(1e-3);
        let (mut u, mut v) = (
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        );
        for p in points {
            let q = *p - target;
            let depth = (distance - q.dot(back)).max(1e-9);
            let (x, y) = (q.dot(right) / depth, q.dot(up) / depth);
            u = (u.0.min(x), u.1.max(x));
            v = (v.0.min(y), v.1.max(y));
        }
        target += (right * (u.0 + u.1) + up * (v.0 + v.1)) * 0.5 * distance;
    }
    // Never closer than a little past the near plane to the nearest point.
    let nearest = points
        .iter()
        .map(|p| (*p - target).dot(back))
        .fold(f64::NEG_INFINITY, f64::max);
    out.target = target.to_array();
    out.distance = distance.max(nearest + 2.0 * NEAR as f64);
    out.fit = false;
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::Lab;

    #[test]
    fn the_target_lands_in_the_middle_of_the_image() {
        let lab = Lab::default();
        let cam = Camera::orbit(&lab.view, 160, 120);
        let (x, y, z) = cam.project(cam.target, 160, 120).unwrap();
        assert!((x - 80.0).abs() < 1e-3 && (y - 60.0).abs() < 1e-3);
        assert!(z > 0.0 && z < 1.0);
        assert!(((cam.eye - cam.target).length() - 2.2).abs() < 1e-5);
    }

    #[test]
    fn yaw_zero_looks_from_plus_z_and_up_is_up() {
        let mut lab = Lab::default();
        lab.view.yaw = 0.0;
        lab.view.pitch = 0.0;
        let cam = Camera::orbit(&lab.view, 100, 100);
        assert!(cam.eye.z > cam.target.z && (cam.eye.x - cam.target.x).abs() < 1e-6);
        let (_, y_hi, _) = cam.project(cam.target + Vec3::Y * 0.1, 100, 100).unwrap();
        assert!(y_hi < 50.0, "a higher point is nearer the top of the image");
        let (x_right, _, _) = cam.project(cam.target + Vec3::X * 0.1, 100, 100).unwrap();
        assert!(x_right > 50.0, "+x is to the right seen from +z");
    }

    #[test]
    fn a_framed_scene_lands_inside_the_frame_and_fills_its_limiting_side() {
        let mut view = Lab::default().view;
        view.yaw = 35.0;
        view.pitch = 28.0;
        // A flat sheet 1 m wide and a post 0.6 m tall beside it, far from the origin.
        let mut points: Vec<DVec3> = (0..=10)
            .flat_map(|i| (0..=10).map(move |j| DVec3::new(i as f64 * 0.1, 2.0, j as f64 * 0.1)))
            .collect();
        points.extend((0..=6).map(|k| DVec3::new(1.3, 1.4 + k as f64 * 0.1, 0.5)));
        let (w, h) = (160, 120);
        let framed = framed(&view, &points, w, h);
        assert!(!framed.fit);
        let cam = Camera::orbit(&framed, w, h);
        let (mut x0, mut x1, mut y0, mut y1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
        for p in &points {
            let (x, y, z) = cam.project(p.as_vec3(), w, h).expect("in front of the eye");
            assert!((0.0..1.0).contains(&z), "depth {z}");
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
        assert!(
            x0 >= 0.0 && x1 <= w as f32 && y0 >= 0.0 && y1 <= h as f32,
            "{x0} {x1} {y0} {y1}"
        );
        // One side is filled to the margin; the picture is centred.
        let fill = ((x1 - x0) / w as f32).max((y1 - y0) / h as f32);
        assert!((fill as f64 - FILL).abs() < 0.03, "fills {fill}");
        assert!(((x0 + x1) / 2.0 - 80.0).abs() < 2.0 && ((y0 + y1) / 2.0 - 60.0).abs() < 2.0);
    }
}
