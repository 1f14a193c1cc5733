//! The orbit camera of `[view]`: where the eye is and the matrix that takes world points to clip
//! space (WebGPU depth 0..1). Tests use `project` to find the pixel a world point lands on.

use glam::{Mat4, Vec3, Vec4Swizzles};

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
}
