//! The standard scene of the render tests, goldens and frame timings: a cloth draped
//! analytically over a sphere (so normals vary smoothly in every direction), a bare second sphere
//! (so sphere looks and silhouettes show) and a floor plane. No simulation is needed to build it.

use glam::DVec3;

use crate::lab::{Lab, Orientation, Plane, Shader, Sphere, ViewSpec};
use crate::sim::build::build_cloth;
use crate::sim::{Cloth, Collider};

/// The sphere the cloth is draped over.
pub const DRAPE_CENTER: DVec3 = DVec3::new(0.5, 0.0, 0.5);
pub const DRAPE_RADIUS: f64 = 0.25;
/// The bare sphere beside it.
pub const BARE_CENTER: DVec3 = DVec3::new(1.2, -0.12, 0.45);
pub const BARE_RADIUS: f64 = 0.22;
/// Height of the floor.
pub const FLOOR_Y: f64 = -0.4;

/// A horizontal `n` × `n` cloth of 1 m laid over the drape sphere: a point at planar distance d
/// from the top keeps its geodesic distance on the sphere until the equator, then hangs straight
/// down; the result is smooth and has no spring stretched.
pub fn draped_cloth(n: usize) -> Cloth {
    let mut lab = Lab::default();
    lab.cloth.nx = n;
    lab.cloth.ny = n;
    lab.cloth.orientation = Orientation::Horizontal;
    lab.cloth.pinned.clear();
    let mut cloth = build_cloth(&lab);
    // Lie a hair above the sphere so the surfaces do not fight in the depth buffer.
    let r = DRAPE_RADIUS * 1.02;
    for p in cloth.pos.iter_mut() {
        let planar = DVec3::new(p.x - DRAPE_CENTER.x, 0.0, p.z - DRAPE_CENTER.z);
        let d = planar.length();
        let dir = planar.try_normalize().unwrap_or(DVec3::X);
        let theta = d / r;
        *p = if theta < std::f64::consts::FRAC_PI_2 {
            DRAPE_CENTER + dir * (r * theta.sin()) + DVec3::Y * (r * theta.cos())
        } else {
            DRAPE_CENTER + dir * r - DVec3::Y * (d - r * std::f64::consts::FRAC_PI_2)
        };
    }
    cloth.prev = cloth.pos.clone();
    cloth
}

/// The colliders of the standard scene.
pub fn colliders() -> Vec<Collider> {
    vec![
        Sphere {
            origin: DRAPE_CENTER.to_array(),
            radius: DRAPE_RADIUS,
            friction: 0.3,
        }
        .into(),
        Sphere {
            origin: BARE_CENTER.to_array(),
            radius: BARE_RADIUS,
            friction: 0.3,
        }
        .into(),
        Plane {
            point: [0.0, FLOOR_Y, 0.0],
            normal: [0.0, 1.0, 0.0],
            friction: 0.5,
        }
        .into(),
    ]
}

/// The `[view]` of the standard scene with the given look; everything else at the lab defaults.
pub fn view(shader: Shader) -> ViewSpec {
    let mut v = Lab::default().view;
    v.shader = shader;
    v.target = [0.85, -0.08, 0.5];
    v.yaw = 20.0;
    v.pitch = 25.0;
    v.distance = 1.6;
    v.fit = false;
    v.light_position = [0.5, 2.0, 2.0];
    v
}
