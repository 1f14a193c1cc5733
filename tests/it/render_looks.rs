//! Behaviour of the looks on the software adapter: every look draws something real, normals,
//! highlights, displacement, reflections and textures land where the maths says.
//!
//! These tests need a graphics adapter; Mesa's software one is enough
//! (`apt-get install mesa-vulkan-drivers`, or the GL/EGL route via libegl-mesa0). Without one
//! they fail with that message.

use std::sync::{Mutex, MutexGuard, OnceLock};

use glam::{DVec3, Vec3};
use image::RgbaImage;

use clothlab::lab::{Lab, Orientation, Shader, Sphere, ViewSpec};
use clothlab::render::textures::{srgb_byte, CUBE_FACE_COLORS};
use clothlab::render::{mesh, standard, Camera, FrameInput, Renderer, ShaderSource};
use clothlab::sim::build::build_cloth;
use clothlab::sim::{Cloth, Collider};

const W: u32 = 160;
const H: u32 = 120;

/// One renderer for the whole file: building the nine pipelines is the slow part.
fn renderer() -> MutexGuard<'static, Renderer> {
    static R: OnceLock<Mutex<Renderer>> = OnceLock::new();
    R.get_or_init(|| {
        Mutex::new(Renderer::new().unwrap_or_else(|e| {
            panic!("render tests need a graphics adapter (software is fine): {e}")
        }))
    })
    .lock()
    .unwrap_or_else(|p| p.into_inner())
}

fn draw(cloth: &Cloth, colliders: &[Collider], view: &ViewSpec) -> RgbaImage {
    renderer()
        .render(&FrameInput {
            cloth,
            colliders,
            view,
            width: W,
            height: H,
        })
        .expect("render")
}

fn standard_image(shader: Shader) -> RgbaImage {
    draw(
        &standard::draped_cloth(32),
        &standard::colliders(),
        &standard::view(shader),
    )
}

fn background(view: &ViewSpec) -> [u8; 3] {
    view.background.map(|c| srgb_byte(c as f32))
}

fn rgb(img: &RgbaImage, x: u32, y: u32) -> [u8; 3] {
    let p = img.get_pixel(x, y).0;
    [p[0], p[1], p[2]]
}

fn max_channel_diff(a: [u8; 3], b: [u8; 3]) -> u8 {
    (0..3).map(|k| a[k].abs_diff(b[k])).max().unwrap()
}

#[test]
fn every_look_draws_a_real_image() {
    for &s in Shader::ALL {
        let view = standard::view(s);
        let img = standard_image(s);
        let bg = background(&view);
        let drawn = img.pixels().filter(|p| [p[0], p[1], p[2]] != bg).count();
        let total = (W * H) as usize;
        assert!(drawn > total / 3, "{}: only {drawn} pixels drawn", s.name());
        let mut colours: Vec<[u8; 3]> = img.pixels().map(|p| [p[0], p[1], p[2]]).collect();
        colours.sort();
        colours.dedup();
        assert!(
            colours.len() > 100,
            "{}: only {} colours",
            s.name(),
            colours.len()
        );
        // Every look but plain diffuse and wireframe has an ambient floor or is unlit, so a
        // black pixel can only be a NaN (written as 0) or an unset light.
        if s != Shader::Diffuse && s != Shader::Wireframe {
            let black = img
                .pixels()
                .filter(|p| p[0] == 0 && p[1] == 0 && p[2] == 0)
                .count();
            assert_eq!(black, 0, "{}: {black} black (NaN?) pixels", s.name());
        }
        assert!(
            img.pixels().all(|p| p[3] == 255),
            "{}: transparent pixels",
            s.name()
        );
    }
}

#[test]
fn normal_look_shows_the_mesh_normals() {
    let cloth = standard::draped_cloth(32);
    let colliders = standard::colliders();
    let view = standard::view(Shader::Normal);
    let img = draw(&cloth, &colliders, &view);
    let cam = Camera::orbit(&view, W, H);
    let m = mesh::cloth_mesh(&cloth);
    let mut checked = 0;
    for v in m.vertices.iter().step_by(3) {
        let p = Vec3::from_array(v.position);
        // The look shows the normal of the side facing the eye: on the convex cap, the outward one.
        let c = standard::DRAPE_CENTER.as_vec3();
        let n = Vec3::from_array(v.normal);
        let n = if n.dot(p - c) < 0.0 { -n } else { n };
        // Only points on the cap, facing the eye (the hanging skirt has creases at its corners).
        let on_cap = p.y as f64 > standard::DRAPE_CENTER.y + 0.1;
        if !on_cap || n.dot((cam.eye - p).normalize()) < 0.4 {
            continue;
        }
        let (x, y, _) = cam.project(p, W, H).unwrap();
        let want = n.to_array().map(|c| srgb_byte(c * 0.5 + 0.5));
        let got = rgb(&img, x as u32, y as u32);
        // Within half a pixel of the vertex the interpolated normal differs by < 0.03 rad:
        // a few levels in linear light, up to ~2.5× that after sRGB encoding of dark values.
        assert!(
            max_channel_diff(got, want) <= 14,
            "vertex at {p}: pixel {got:?}, normal colour {want:?}"
        );
        checked += 1;
    }
    assert!(checked > 20, "only {checked} vertices checked");
    // The bare sphere's point nearest the eye: its normal points at the eye.
    let c = standard::BARE_CENTER.as_vec3();
    let n = (cam.eye - c).normalize();
    let (x, y, _) = cam
        .project(c + n * standard::BARE_RADIUS as f32, W, H)
        .unwrap();
    let want = n.to_array().map(|c| srgb_byte(c * 0.5 + 0.5));
    assert!(max_channel_diff(rgb(&img, x as u32, y as u32), want) <= 10);
}

/// A flat 1 m horizontal cloth at y = 1 seen from above.
fn flat_cloth() -> Cloth {
    let mut lab = Lab::default();
    lab.cloth.nx = 16;
    lab.cloth.ny = 16;
    lab.cloth.orientation = Orientation::Horizontal;
    lab.cloth.pinned.clear();
    build_cloth(&lab)
}

fn top_view(shader: Shader) -> ViewSpec {
    let mut v = Lab::default().view;
    v.fit = false; // the camera this test computes with
    v.shader = shader;
    v.target = [0.5, 1.0, 0.5];
    v.yaw = 0.0;
    v.pitch = 60.0;
    v.distance = 1.4;
    v.fov = 60.0;
    v
}

#[test]
fn blinn_phong_highlight_sits_where_the_half_vector_says() {
    let cloth = flat_cloth();
    let mut view = top_view(Shader::BlinnPhong);
    view.light_position = [0.2, 1.8, 0.1];
    view.light_intensity = [0.4, 0.4, 0.4];
    view.show_ambient = false;
    view.show_diffuse = false;
    let img = draw(&cloth, &[], &view);
    let cam = Camera::orbit(&view, W, H);
    // For every pixel: where its ray meets the plane y = 1, and ks (I/r²) max(0, n·h)^p there.
    let light = DVec3::from_array(view.light_position);
    let eye = cam.eye.as_dvec3();
    let inv = cam.view_proj.inverse();
    let mut expected = (f64::MIN, 0, 0);
    for y in 0..H {
        for x in 0..W {
            let ndc_x = (x as f32 + 0.5) / W as f32 * 2.0 - 1.0;
            let ndc_y = 1.0 - (y as f32 + 0.5) / H as f32 * 2.0;
            let far = inv.project_point3(Vec3::new(ndc_x, ndc_y, 1.0)).as_dvec3();
            let dir = (far - eye).normalize();
            let t = (1.0 - eye.y) / dir.y;
            let p = eye + dir * t;
            if t <= 0.0 || !(0.0..=1.0).contains(&p.x) || !(0.0..=1.0).contains(&p.z) {
                continue;
            }
            let h = ((light - p).normalize() + (eye - p).normalize()).normalize();
            let s = h.y.max(0.0).powf(view.shininess) / (light - p).length_squared();
            if s > expected.0 {
                expected = (s, x, y);
            }
        }
    }
    let (ex, ey) = (expected.1 as f64, expected.2 as f64);
    // The light is dim enough that the highlight does not saturate: its brightest pixel is the peak.
    let lum = |p: &image::Rgba<u8>| p[0] as u32 + p[1] as u32 + p[2] as u32;
    let (gx, gy, peak) = img
        .enumerate_pixels()
        .map(|(x, y, p)| (x as f64, y as f64, lum(p)))
        .max_by_key(|t| t.2)
        .unwrap();
    assert!(
        peak > 150 && peak < 3 * 250,
        "highlight peak {peak} saturated or missing"
    );
    let err = ((gx - ex).powi(2) + (gy - ey).powi(2)).sqrt();
    assert!(
        err <= 1.5,
        "highlight at ({gx}, {gy}), half vector says ({ex}, {ey})"
    );
    // And it is not simply under the light: the light's foot projects elsewhere.
    let (lx, ly, _) = cam
        .project(Vec3::new(light.x as f32, 1.0, light.z as f32), W, H)
        .unwrap();
    assert!(((gx - lx as f64).powi(2) + (gy - ly as f64).powi(2)).sqrt() > 8.0);
}

fn coverage(img: &RgbaImage, bg: [u8; 3]) -> Vec<bool> {
    img.pixels().map(|p| [p[0], p[1], p[2]] != bg).collect()
}

#[test]
fn displacement_changes_the_silhouette_and_bump_does_not() {
    let cloth = standard::draped_cloth(32);
    let colliders = standard::colliders();
    let bg = background(&standard::view(Shader::BlinnPhong));
    // No floor: the silhouette against the background is the spheres' and the cloth's.
    let no_floor = &colliders[..2];
    let cov = |s| coverage(&draw(&cloth, no_floor, &standard::view(s)), bg);
    let (plain, bump, disp) = (
        cov(Shader::BlinnPhong),
        cov(Shader::Bump),
        cov(Shader::Displacement),
    );
    let differ = |a: &[bool], b: &[bool]| a.iter().zip(b).filter(|(x, y)| x != y).count();
    assert_eq!(differ(&plain, &bump), 0, "bump mapping moved the outline");
    let moved = differ(&plain, &disp);
    assert!(
        moved > (W * H) as usize / 50,
        "displacement moved only {moved} outline pixels"
    );
    // And bump does change the shading inside the outline.
    let a = draw(&cloth, no_floor, &standard::view(Shader::BlinnPhong));
    let b = draw(&cloth, no_floor, &standard::view(Shader::Bump));
    let shaded = a
        .pixels()
        .zip(b.pixels())
        .filter(|(p, q)| max_channel_diff([p[0], p[1], p[2]], [q[0], q[1], q[2]]) > 4)
        .count();
    // (About 200 with the spheres at full size; drawn inset under the cloth they show less.)
    assert!(shaded > 150, "bump changed only {shaded} pixels");
}

/// Which procedural cube face's colour is nearest the pixel.
fn nearest_face(c: [u8; 3]) -> usize {
    (0..6)
        .min_by_key(|&k| {
            let f = CUBE_FACE_COLORS[k].map(srgb_byte);
            (0..3)
                .map(|i| (f[i] as i32 - c[i] as i32).pow(2))
                .sum::<i32>()
        })
        .unwrap()
}

#[test]
fn mirror_shows_the_face_the_reflected_ray_points_at() {
    // Straight at a vertical cloth from +z: the ray comes back along +z (face 4, green).
    let mut lab = Lab::default();
    lab.cloth.nx = 8;
    lab.cloth.ny = 8;
    lab.cloth.pinned.clear();
    let vertical = build_cloth(&lab);
    let mut view = Lab::default().view;
    view.fit = false; // the camera this test computes with
    view.shader = Shader::Mirror;
    view.target = [0.5, 0.5, 0.0];
    view.yaw = 0.0;
    view.pitch = 0.0;
    view.distance = 1.5;
    let img = draw(&vertical, &[], &view);
    assert_eq!(nearest_face(rgb(&img, W / 2, H / 2)), 4);
    // From above at 70°: the ray leaves the floor-like cloth upwards (face 2, +y).
    let img = draw(&flat_cloth(), &[], &{
        let mut v = top_view(Shader::Mirror);
        v.pitch = 70.0;
        v
    });
    assert_eq!(nearest_face(rgb(&img, W / 2, H / 2)), 2);
    // From +x at a sphere: its nearest point reflects the ray straight back along +x (face 0, red).
    let sphere: [Collider; 1] = [Sphere {
        origin: [0.0; 3],
        radius: 0.3,
        friction: 0.0,
    }
    .into()];
    let mut v = Lab::default().view;
    v.fit = false; // the camera this test computes with
    v.shader = Shader::Mirror;
    v.target = [0.0, 0.0, 0.0];
    v.yaw = 90.0;
    v.pitch = 0.0;
    v.distance = 1.5;
    // The cloth is moved far behind the camera so only the sphere is seen.
    let mut away = build_cloth(&lab);
    for p in away.pos.iter_mut() {
        p.x += 50.0;
    }
    let img = draw(&away, &sphere, &v);
    assert_eq!(nearest_face(rgb(&img, W / 2, H / 2)), 0);
}

fn solid_png(dir: &std::path::Path, name: &str, c: [u8; 3]) -> std::path::PathBuf {
    let path = dir.join(name);
    RgbaImage::from_pixel(8, 8, image::Rgba([c[0], c[1], c[2], 255]))
        .save(&path)
        .unwrap();
    path
}

#[test]
fn texture_files_are_used_and_reloaded_when_the_path_changes() {
    let dir = tempfile::tempdir().unwrap();
    let red = solid_png(dir.path(), "red.png", [250, 10, 10]);
    let blue = solid_png(dir.path(), "blue.png", [10, 10, 250]);
    let mut lab = Lab::default();
    lab.cloth.nx = 8;
    lab.cloth.ny = 8;
    lab.cloth.pinned.clear();
    let cloth = build_cloth(&lab);
    let mut view = Lab::default().view;
    view.fit = false; // the camera this test computes with
    view.shader = Shader::Texture;
    view.yaw = 0.0;
    view.pitch = 0.0;
    view.texture = Some(red);
    let centre = |v: &ViewSpec| rgb(&draw(&cloth, &[], v), W / 2, H / 2);
    assert!(max_channel_diff(centre(&view), [250, 10, 10]) <= 2);
    view.texture = Some(blue);
    assert!(max_channel_diff(centre(&view), [10, 10, 250]) <= 2);
}

#[test]
fn a_missing_texture_is_an_error_naming_the_file() {
    let cloth = standard::draped_cloth(8);
    let mut view = standard::view(Shader::Bump);
    view.height_map = Some("/no/such/bricks.png".into());
    let err = renderer()
        .render(&FrameInput {
            cloth: &cloth,
            colliders: &[],
            view: &view,
            width: W,
            height: H,
        })
        .unwrap_err();
    let text = err.to_string();
    assert!(text.starts_with("texture /no/such/bricks.png: "), "{text}");
}

#[test]
fn a_shader_compile_error_names_the_wgsl_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/shaders")).unwrap() {
        let p = entry.unwrap().path();
        std::fs::copy(&p, dir.path().join(p.file_name().unwrap())).unwrap();
    }
    let file = dir.path().join("diffuse.wgsl");
    let mut text: Vec<String> = std::fs::read_to_string(&file)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    text.insert(2, "fn broken() -> f32 { return 1.0 + ; }".into());
    std::fs::write(&file, text.join("\n")).unwrap();
    drop(renderer()); // an adapter exists (else this test fails there, with the reason)
    let err = Renderer::with_shaders(&ShaderSource::Dir(dir.path().into()))
        .err()
        .expect("a broken shader must not compile");
    let msg = err.to_string();
    let want = format!("{}:3:", file.display());
    assert!(msg.starts_with(&want), "{msg}");
    assert!(msg.contains("shader error"), "{msg}");
}
