//! Mesh building on the CPU: the cloth's triangles with area-weighted normals, UVs and tangents,
//! the colliders' meshes, and the springs as coloured lines for the wireframe look.

use glam::{DVec3, Vec3};

use crate::sim::{Cloth, Collider, SpringKind};

/// One vertex as the shaders read it (`shaders/common.wgsl`, `VertexIn`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub uv: [f32; 2],
    /// xyz: direction of increasing u; w: ±1, the sign of the bitangent (n × t)·(dP/dv)
    pub tangent: [f32; 4],
}

/// A vertex of the wireframe look (`shaders/wireframe.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LineVertex {
    pub position: [f32; 3],
    pub color: [f32; 3],
}

/// An indexed triangle mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
}

/// Wireframe colours per spring kind: distinct hues so the write-up's three wireframe figures
/// (no shearing, only shearing, all) read at a glance.
pub fn spring_color(kind: SpringKind) -> [f32; 3] {
    match kind {
        SpringKind::Structural => [1.0, 0.85, 0.3],
        SpringKind::Shearing => [0.3, 0.8, 1.0],
        SpringKind::Bending => [1.0, 0.35, 0.65],
    }
}

/// The cloth as a triangle mesh: one vertex per point, only the live triangles
/// (`Cloth::triangles`), normals weighted by triangle area, u = i/(nx−1), v = j/(ny−1).
pub fn cloth_mesh(cloth: &Cloth) -> Mesh {
    let n = cloth.point_count();
    let tris = cloth.triangles();
    let uv = |p: usize| {
        let (i, j) = (p % cloth.nx, p / cloth.nx);
        [
            i as f64 / (cloth.nx - 1).max(1) as f64,
            j as f64 / (cloth.ny - 1).max(1) as f64,
        ]
    };
    let mut normals = vec![DVec3::ZERO; n];
    let mut tan_u = vec![DVec3::ZERO; n];
    let mut tan_v = vec![DVec3::ZERO; n];
    for t in &tris {
        let [a, b, c] = t.map(|k| k as usize);
        let (pa, pb, pc) = (cloth.pos[a], cloth.pos[b], cloth.pos[c]);
        let (e1, e2) = (pb - pa, pc - pa);
        // The unnormalised cross product is twice the area: summing it weights by area.
        let face = e1.cross(e2);
        let (ua, ub, uc) = (uv(a), uv(b), uv(c));
        let (du1, dv1) = (ub[0] - ua[0], ub[1] - ua[1]);
        let (du2, dv2) = (uc[0] - ua[0], uc[1] - ua[1]);
        let det = du1 * dv2 - du2 * dv1;
        let (tu, tv) = if det.abs() > 0.0 {
            ((e1 * dv2 - e2 * dv1) / det, (e2 * du1 - e1 * du2) / det)
        } else {
            (DVec3::ZERO, DVec3::ZERO)
        };
        for k in [a, b, c] {
            normals[k] += face;
            tan_u[k] += tu;
            tan_v[k] += tv;
        }
    }
    let vertices = (0..n)
        .map(|p| {
            let nrm = normals[p].try_normalize().unwrap_or(DVec3::Z);
            let (t, w) = orthogonal_tangent(nrm, tan_u[p], tan_v[p]);
            let [u, v] = uv(p);
            Vertex {
                position: cloth.pos[p].as_vec3().to_array(),
                normal: nrm.as_vec3().to_array(),
                uv: [u as f32, v as f32],
                tangent: [t.x as f32, t.y as f32, t.z as f32, w],
            }
        })
        .collect();
    Mesh {
        vertices,
        indices: tris.into_iter().flatten().collect(),
    }
}

/// Gram–Schmidt: the part of `tu` orthogonal to `n`, and the handedness of (t, n × t) against `tv`.
fn orthogonal_tangent(n: DVec3, tu: DVec3, tv: DVec3) -> (DVec3, f32) {
    let t = (tu - n * n.dot(tu))
        .try_normalize()
        .unwrap_or_else(|| n.any_orthonormal_vector());
    let w = if n.cross(t).dot(tv) < 0.0 { -1.0 } else { 1.0 };
    (t, w)
}

/// A UV sphere with `lat` rings and `lon` segments; u runs around +y, v from the north pole down.
pub fn sphere_mesh(origin: DVec3, radius: f64, lat: u32, lon: u32) -> Mesh {
    let (lat, lon) = (lat.max(2), lon.max(3));
    let mut mesh = Mesh::default();
    for r in 0..=lat {
        let theta = std::f64::consts::PI * r as f64 / lat as f64;
        for s in 0..=lon {
            let phi = std::f64::consts::TAU * s as f64 / lon as f64;
            let n = DVec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            // dP/du points along increasing phi; at the poles use the same formula (still unit).
            let t = DVec3::new(-phi.sin(), 0.0, phi.cos());
            let w = if n.cross(t).dot(sphere_dv(theta, phi)) < 0.0 {
                -1.0
            } else {
                1.0
            };
            mesh.vertices.push(Vertex {
                position: (origin + n * radius).as_vec3().to_array(),
                normal: n.as_vec3().to_array(),
                uv: [s as f32 / lon as f32, r as f32 / lat as f32],
                tangent: [t.x as f32, t.y as f32, t.z as f32, w],
            });
        }
    }
    let row = lon + 1;
    for r in 0..lat {
        for s in 0..lon {
            let a = r * row + s;
            let (b, c, d) = (a + 1, a + row, a + row + 1);
            // Counter-clockwise seen from outside.
            mesh.indices.extend_from_slice(&[a, b, c, b, d, c]);
        }
    }
    mesh
}

fn sphere_dv(theta: f64, phi: f64) -> DVec3 {
    DVec3::new(
        theta.cos() * phi.cos(),
        -theta.sin(),
        theta.cos() * phi.sin(),
    )
}

/// Half the side of the square drawn for an (infinite) plane collider, metres.
pub const PLANE_HALF_SIZE: f64 = 2.0;

/// A finite square of the plane, centred on the point of the plane nearest `near`.
pub fn plane_mesh(point: DVec3, normal: DVec3, near: DVec3) -> Mesh {
    let n = normal.normalize();
    let center = near - n * (near - point).dot(n);
    let t = n.any_orthonormal_vector();
    let b = n.cross(t);
    quad(center, t * PLANE_HALF_SIZE, b * PLANE_HALF_SIZE, n)
}

/// A quad with corners center ± a ± b facing n (a × b = n).
fn quad(center: DVec3, a: DVec3, b: DVec3, n: DVec3) -> Mesh {
    let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
    let t = a.normalize();
    let vertices = corners
        .iter()
        .map(|&(x, y)| Vertex {
            position: (center + a * x + b * y).as_vec3().to_array(),
            normal: n.as_vec3().to_array(),
            uv: [(x as f32 + 1.0) / 2.0, (y as f32 + 1.0) / 2.0],
            tangent: [t.x as f32, t.y as f32, t.z as f32, 1.0],
        })
        .collect();
    Mesh {
        vertices,
        indices: vec![0, 1, 2, 0, 2, 3],
    }
}

/// An oriented box: six quads.
pub fn box_mesh(center: DVec3, half: DVec3, rotation: glam::DMat3) -> Mesh {
    let mut mesh = Mesh::default();
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            let mut n = DVec3::ZERO;
            n[axis] = sign;
            let mut a = DVec3::ZERO;
            a[(axis + 1) % 3] = half[(axis + 1) % 3];
            let mut b = DVec3::ZERO;
            b[(axis + 2) % 3] = half[(axis + 2) % 3];
            // keep a × b along n
            let b = b * sign;
            let face = quad(
                center + rotation * (n * half[axis]),
                rotation * a,
                rotation * b,
                rotation * n,
            );
            let base = mesh.vertices.len() as u32;
            mesh.vertices.extend(face.vertices);
            mesh.indices.extend(face.indices.iter().map(|i| i + base));
        }
    }
    mesh
}

/// The mesh of one collider. Planes are cut to a square near `focus` (the camera target).
pub fn collider_mesh(c: &Collider, lat: u32, lon: u32, focus: DVec3) -> Mesh {
    c.shape().mesh(lat, lon, focus)
}

/// Every live spring as a line, drawn bending first and structural last so that, where a bending
/// spring lies along two structural ones, the structural colour shows.
pub fn spring_lines(cloth: &Cloth) -> Vec<LineVertex> {
    let s = &cloth.springs;
    let mut lines = Vec::with_capacity(2 * s.len());
    for kind in [
        SpringKind::Bending,
        SpringKind::Shearing,
        SpringKind::Structural,
    ] {
        let color = spring_color(kind);
        for k in (0..s.len()).filter(|&k| s.alive()[k] && s.kind()[k] == kind) {
            for p in [s.a()[k], s.b()[k]] {
                lines.push(LineVertex {
                    position: cloth.pos[p as usize].as_vec3().to_array(),
                    color,
                });
            }
        }
    }
    lines
}

/// The axis-aligned bounds of a mesh's vertices.
pub fn bounds(vertices: &[Vertex]) -> Option<(Vec3, Vec3)> {
    let mut it = vertices.iter().map(|v| Vec3::from_array(v.position));
    let first = it.next()?;
    Some(it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::{Lab, Orientation};
    use crate::sim::build::build_cloth;

    fn flat_lab(nx: usize, ny: usize) -> Lab {
        let mut lab = Lab::default();
        lab.cloth.nx = nx;
        lab.cloth.ny = ny;
        lab.cloth.orientation = Orientation::Horizontal;
        lab.cloth.pinned.clear();
        lab
    }

    #[test]
    fn flat_horizontal_cloth_has_unit_normals_along_y_and_grid_uvs() {
        let cloth = build_cloth(&flat_lab(5, 4));
        let mesh = cloth_mesh(&cloth);
        assert_eq!(mesh.indices.len(), 3 * 2 * 4 * 3);
        for v in &mesh.vertices {
            let n = Vec3::from_array(v.normal);
            // Horizontal grid lies in xz with j along +z: (x × z) points to −y.
            assert!((n - Vec3::NEG_Y).length() < 1e-6, "normal {n}");
            let t = Vec3::new(v.tangent[0], v.tangent[1], v.tangent[2]);
            assert!((t - Vec3::X).length() < 1e-6, "tangent {t}");
        }
        assert_eq!(mesh.vertices[cloth.index(4, 3)].uv, [1.0, 1.0]);
        assert_eq!(mesh.vertices[cloth.index(2, 0)].uv, [0.5, 0.0]);
    }

    #[test]
    fn normals_are_area_weighted() {
        // Lift one point of a 3 × 2 grid: the middle-bottom point touches a tilted big triangle
        // and flat ones; its normal must lean with the summed face areas, not their count.
        let mut cloth = build_cloth(&flat_lab(3, 2));
        cloth.pos[2].y += 1.0;
        let mesh = cloth_mesh(&cloth);
        let mut expect = DVec3::ZERO;
        for t in cloth.triangles() {
            if t.contains(&1) {
                let [a, b, c] = t.map(|k| cloth.pos[k as usize]);
                expect += (b - a).cross(c - a);
            }
        }
        let got = Vec3::from_array(mesh.vertices[1].normal);
        assert!((got - expect.normalize().as_vec3()).length() < 1e-6);
    }

    #[test]
    fn torn_triangles_are_not_drawn() {
        let mut cloth = build_cloth(&flat_lab(3, 3));
        let full = cloth_mesh(&cloth).indices.len();
        let k = (0..cloth.springs.len())
            .find(|&k| cloth.springs.kind()[k] == SpringKind::Structural)
            .unwrap();
        cloth.springs.kill(k);
        let torn = cloth_mesh(&cloth);
        assert!(torn.indices.len() < full);
        let lines = spring_lines(&cloth);
        assert_eq!(lines.len(), 2 * cloth.springs.alive_count());
    }

    #[test]
    fn sphere_vertices_lie_on_the_sphere_and_face_outwards() {
        let o = DVec3::new(0.5, 0.2, -0.1);
        let m = sphere_mesh(o, 0.3, 8, 12);
        assert_eq!(m.vertices.len(), 9 * 13);
        for v in &m.vertices {
            let p = Vec3::from_array(v.position).as_dvec3();
            assert!(((p - o).length() - 0.3).abs() < 1e-6);
        }
        for t in m.indices.chunks(3) {
            let [a, b, c] =
                [t[0], t[1], t[2]].map(|k| Vec3::from_array(m.vertices[k as usize].position));
            let face = (b - a).cross(c - a);
            if face.length() > 1e-9 {
                assert!(
                    face.dot((a + b + c) / 3.0 - o.as_vec3()) > 0.0,
                    "inward triangle"
                );
            }
        }
    }

    #[test]
    fn box_faces_point_away_from_the_centre() {
        let rot = glam::DMat3::from_rotation_y(0.4);
        let m = box_mesh(DVec3::new(1.0, 2.0, 3.0), DVec3::new(0.1, 0.2, 0.3), rot);
        assert_eq!(m.indices.len(), 36);
        for t in m.indices.chunks(3) {
            let [a, b, c] =
                [t[0], t[1], t[2]].map(|k| Vec3::from_array(m.vertices[k as usize].position));
            let n = Vec3::from_array(m.vertices[t[0] as usize].normal);
            assert!(
                (b - a).cross(c - a).dot(n) > 0.0,
                "winding disagrees with normal"
            );
            assert!(n.dot(a - Vec3::new(1.0, 2.0, 3.0)) > 0.0);
        }
    }
}
