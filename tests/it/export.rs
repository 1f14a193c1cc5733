//! `clothlab export` through the real binary: the OBJ and PLY files read back with small parsers
//! here hold the positions `run --dump-positions` prints at the same time, unit normals, the
//! grid's UVs, the renderer's faces (torn ones left out), the colliders' true surfaces; bad
//! arguments say why and write nothing; a diverging run keeps the frames before it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use clothlab::lab::{OrientedBox, Plane, Sphere};
use clothlab::render::mesh::cloth_mesh;
use clothlab::sim::collide::Capsule;
use clothlab::sim::run::{simulate, Duration};
use glam::{DVec3, Vec3};

fn lab(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("labs")
        .join(name)
}

fn clothlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args(args)
        .env("CLOTHLAB_PROGRESS", "0")
        .output()
        .expect("run clothlab")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A mesh as read back from a file: one object per name, indices from 0 within the object.
#[derive(Debug, Default, PartialEq)]
struct Part {
    name: String,
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    uvs: Vec<[f32; 2]>,
    faces: Vec<[u32; 3]>,
}

fn floats<const N: usize>(words: &mut std::str::SplitWhitespace) -> [f32; N] {
    std::array::from_fn(|_| words.next().unwrap().parse().unwrap())
}

/// OBJ as `write_obj` writes it: `o`, `v`, `vt`, `vn`, `f a/a/a b/b/b c/c/c` (one index per
/// corner for all three, counted from 1 over the file).
fn read_obj(path: &Path) -> Vec<Part> {
    let mut parts: Vec<Part> = Vec::new();
    let mut base = 0;
    for line in std::fs::read_to_string(path).unwrap().lines() {
        let mut w = line.split_whitespace();
        match w.next() {
            Some("o") => {
                base += parts.last().map_or(0, |p| p.positions.len());
                parts.push(Part {
                    name: w.next().unwrap().into(),
                    ..Part::default()
                });
            }
            Some("v") => parts.last_mut().unwrap().positions.push(floats(&mut w)),
            Some("vn") => parts.last_mut().unwrap().normals.push(floats(&mut w)),
            Some("vt") => parts.last_mut().unwrap().uvs.push(floats(&mut w)),
            Some("f") => {
                let face = std::array::from_fn(|_| {
                    let corner: Vec<u32> = w
                        .next()
                        .unwrap()
                        .split('/')
                        .map(|i| i.parse().unwrap())
                        .collect();
                    assert!(corner[0] == corner[1] && corner[1] == corner[2], "{line}");
                    corner[0] - 1 - base as u32
                });
                parts.last_mut().unwrap().faces.push(face);
            }
            Some("#") | None => {}
            Some(other) => panic!("unexpected OBJ line `{other}` in {}", path.display()),
        }
    }
    parts
}

/// Binary little-endian PLY with the header `write_ply` writes; one part named `ply`.
fn read_ply(path: &Path) -> Part {
    let bytes = std::fs::read(path).unwrap();
    let end = b"end_header\n";
    let at = bytes.windows(end.len()).position(|w| w == end).unwrap() + end.len();
    let header = std::str::from_utf8(&bytes[..at]).unwrap();
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    let count = |element: &str| -> usize {
        let line = header
            .lines()
            .find(|l| l.starts_with(&format!("element {element} ")))
            .unwrap();
        line.rsplit(' ').next().unwrap().parse().unwrap()
    };
    let props: Vec<&str> = header
        .lines()
        .filter_map(|l| l.strip_prefix("property float "))
        .collect();
    assert_eq!(props, ["x", "y", "z", "nx", "ny", "nz", "s", "t"]);
    assert!(header.contains("property list uchar int vertex_indices\n"));
    let (nv, nf) = (count("vertex"), count("face"));
    let mut body = &bytes[at..];
    let mut take = |n: usize| {
        let (head, rest) = body.split_at(n);
        body = rest;
        head
    };
    let mut part = Part {
        name: "ply".into(),
        ..Part::default()
    };
    let mut f32s = |n: usize| -> Vec<f32> {
        take(4 * n)
            .chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let mut vertex_data = Vec::with_capacity(nv);
    for _ in 0..nv {
        vertex_data.push(f32s(8));
    }
    for v in vertex_data {
        part.positions.push([v[0], v[1], v[2]]);
        part.normals.push([v[3], v[4], v[5]]);
        part.uvs.push([v[6], v[7]]);
    }
    for _ in 0..nf {
        assert_eq!(take(1), [3]);
        let ids = take(12);
        part.faces.push(std::array::from_fn(|k| {
            i32::from_le_bytes(ids[4 * k..4 * k + 4].try_into().unwrap()) as u32
        }));
    }
    assert!(body.is_empty(), "{} bytes after the faces", body.len());
    part
}

/// `x,y,z` lines after a header, as `run --dump-positions` writes them.
fn read_dump(path: &Path) -> Vec<[f64; 3]> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    names
}

#[test]
fn frames_hold_the_run_positions_unit_normals_and_the_grid_uvs_in_obj_and_ply() {
    let dir = tempfile::tempdir().unwrap();
    let (obj, ply, dump) = (
        dir.path().join("obj"),
        dir.path().join("ply"),
        dir.path().join("at.csv"),
    );
    let p2 = lab("pinned2.toml");
    let o = clothlab(&[
        "export",
        s(&p2),
        "--until",
        "0.2",
        "--obj",
        s(&obj),
        "--ply",
        s(&ply),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    // The lab's own 90 fps: frames at 0, 1/90, …, 18/90 = 0.2 s.
    let out = text(&o.stdout);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 2, "{out}");
    assert!(
        lines[0].starts_with(&format!(
            "wrote 19 OBJ frames (cloth_0000.obj … cloth_0018.obj, t = 0 to 0.2 s at 90 fps) to {}, ",
            obj.display()
        )),
        "{out}"
    );
    assert!(
        lines[1].starts_with("wrote 19 PLY frames (cloth_0000.ply"),
        "{out}"
    );
    let expect: Vec<String> = (0..19).map(|k| format!("cloth_{k:04}.obj")).collect();
    assert_eq!(
        names_in(&obj),
        expect,
        "pinned2 has no colliders, no temp files"
    );

    let r = clothlab(&[
        "run",
        s(&p2),
        "--seconds",
        "0.2",
        "--dump-positions",
        s(&dump),
    ]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r.stderr));
    let at = read_dump(&dump);
    let l = clothlab::lab::load(&p2).unwrap();
    let (nx, ny) = (l.cloth.nx, l.cloth.ny);
    assert_eq!(at.len(), nx * ny);

    let parts = read_obj(&obj.join("cloth_0018.obj"));
    assert_eq!(parts.len(), 1);
    let from_obj = &parts[0];
    assert_eq!(from_obj.name, "cloth");
    let from_ply = read_ply(&ply.join("cloth_0018.ply"));
    for m in [from_obj, &from_ply] {
        // Bit for bit: the file holds the run's f64 positions as the nearest f32.
        let want: Vec<[f32; 3]> = at.iter().map(|p| p.map(|x| x as f32)).collect();
        assert_eq!(m.positions, want);
        for n in &m.normals {
            let len = Vec3::from_array(*n).length();
            assert!((len - 1.0).abs() < 1e-5, "normal {n:?} has length {len}");
        }
        for (p, uv) in m.uvs.iter().enumerate() {
            let (i, j) = (p % nx, p / nx);
            let grid = [i as f32 / (nx - 1) as f32, 1.0 - j as f32 / (ny - 1) as f32];
            assert!((0.0..=1.0).contains(&uv[0]) && (0.0..=1.0).contains(&uv[1]));
            assert!(
                (uv[0] - grid[0]).abs() < 1e-6 && (uv[1] - grid[1]).abs() < 1e-6,
                "point {p}: uv {uv:?}, grid {grid:?}"
            );
        }
        assert_eq!(m.faces.len(), 2 * (nx - 1) * (ny - 1));
    }
    assert_eq!(from_obj.normals, from_ply.normals);
    assert_eq!(from_obj.uvs, from_ply.uvs);
    assert_eq!(from_obj.faces, from_ply.faces);
    let start = &read_obj(&obj.join("cloth_0000.obj"))[0];
    assert_ne!(
        start.positions, from_obj.positions,
        "the cloth moved by 0.2 s"
    );
}

#[test]
fn a_torn_cloth_exports_the_renderers_faces_only() {
    let dir = tempfile::tempdir().unwrap();
    let (obj, ply) = (dir.path().join("obj"), dir.path().join("ply"));
    let tear = lab("tear.toml");
    // tear.toml rips from about 0.3 s: 100 to 400 springs are broken by 0.5 s.
    let o = clothlab(&[
        "export",
        s(&tear),
        "--until",
        "0.5",
        "--fps",
        "10",
        "--obj",
        s(&obj),
        "--ply",
        s(&ply),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let mut expect: Vec<String> = (0..6).map(|k| format!("cloth_{k:04}.obj")).collect();
    expect.push("colliders.obj".into());
    assert_eq!(names_in(&obj), expect);

    let l = clothlab::lab::load(&tear).unwrap();
    let whole = 2 * (l.cloth.nx - 1) * (l.cloth.ny - 1);
    let first = &read_obj(&obj.join("cloth_0000.obj"))[0];
    assert_eq!(first.faces.len(), whole, "nothing is torn at the start");

    let run = simulate(&l, Duration::Seconds(0.5));
    assert!(
        run.stats.spring_breaks >= 100,
        "{} breaks",
        run.stats.spring_breaks
    );
    let drawn = cloth_mesh(&run.cloth);
    let want: Vec<[u32; 3]> = drawn
        .indices
        .chunks(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect();
    assert!(want.len() < whole, "the renderer leaves torn triangles out");
    let last = &read_obj(&obj.join("cloth_0005.obj"))[0];
    assert_eq!(last.faces, want);
    assert_eq!(read_ply(&ply.join("cloth_0005.ply")).faces, want);
}

#[test]
fn colliders_are_written_once_at_their_true_size() {
    let dir = tempfile::tempdir().unwrap();
    let (obj, ply) = (dir.path().join("obj"), dir.path().join("ply"));
    let sphere = lab("sphere.toml");
    let o = clothlab(&[
        "export",
        s(&sphere),
        "--until",
        "0",
        "--obj",
        s(&obj),
        "--ply",
        s(&ply),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains(" and colliders.obj to "),
        "{}",
        text(&o.stdout)
    );
    let parts = read_obj(&obj.join("colliders.obj"));
    assert_eq!(parts.len(), 1);
    assert_eq!(parts[0].name, "sphere_0");
    let l = clothlab::lab::load(&sphere).unwrap();
    let (lat, lon) = (l.view.sphere_lat as usize, l.view.sphere_lon as usize);
    assert_eq!(parts[0].positions.len(), (lat + 1) * (lon + 1));
    // The renderer draws the sphere a quarter of the grid spacing smaller; the export is the
    // collider itself.
    let ball = &l.shapes::<Sphere>()[0];
    let centre = DVec3::from_array(ball.origin);
    for p in &parts[0].positions {
        let r = (DVec3::from_array(p.map(f64::from)) - centre).length();
        assert!(
            (r - ball.radius).abs() < 1e-6,
            "vertex {p:?} at {r} from the centre, radius {}",
            ball.radius
        );
    }
    let from_ply = read_ply(&ply.join("colliders.ply"));
    assert_eq!(from_ply.positions, parts[0].positions);
    assert_eq!(from_ply.faces, parts[0].faces);

    // A box and a plane: every box vertex at ± its half extents, the plane's square on it.
    let boxed = dir.path().join("box");
    let box_lab = lab("box.toml");
    let o = clothlab(&["export", s(&box_lab), "--until", "0", "--obj", s(&boxed)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let l = clothlab::lab::load(&box_lab).unwrap();
    let (b, ground) = (&l.shapes::<OrientedBox>()[0], &l.shapes::<Plane>()[0]);
    assert_eq!(
        b.rotation, [0.0; 3],
        "the check below is for an unrotated box"
    );
    let parts = read_obj(&boxed.join("colliders.obj"));
    let names: Vec<&str> = parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["plane_0", "box_1"], "in the scene's order");
    let (plane, cube) = (&parts[0], &parts[1]);
    assert_eq!(cube.positions.len(), 24);
    for p in &cube.positions {
        let d = DVec3::from_array(p.map(f64::from)) - DVec3::from_array(b.center);
        for (x, h) in d.to_array().into_iter().zip(b.half_extents) {
            assert!((x.abs() - h).abs() < 1e-6, "box vertex {p:?}");
        }
    }
    // The infinite plane is cut to the renderer's square, under the cloth's middle.
    assert_eq!(plane.positions.len(), 4);
    let (point, normal) = (
        DVec3::from_array(ground.point),
        DVec3::from_array(ground.normal).normalize(),
    );
    for p in &plane.positions {
        let off = (DVec3::from_array(p.map(f64::from)) - point).dot(normal);
        assert!(
            off.abs() < 1e-6,
            "plane vertex {p:?} is {off} off the plane"
        );
    }
    let start = clothlab::sim::build::build_cloth(&l).pos;
    let above = start.iter().sum::<DVec3>() / start.len() as f64;
    let under = above - normal * (above - point).dot(normal);
    let mid = plane
        .positions
        .iter()
        .map(|p| DVec3::from_array(p.map(f64::from)))
        .sum::<DVec3>()
        / 4.0;
    assert!(
        (mid - under).length() < 1e-6,
        "square centred at {mid}, the cloth's middle is over {under}"
    );
}

#[test]
fn bad_arguments_say_why_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let sphere = lab("sphere.toml");
    let a_file = dir.path().join("a_file");
    std::fs::write(&a_file, "").unwrap();
    let cases: [(Vec<&str>, String); 5] = [
        (
            vec![s(&sphere)],
            "clothlab: export: nothing to write; give --obj DIR, --ply DIR or both\n".into(),
        ),
        (
            vec![s(&sphere), "--obj", s(&out), "--fps", "0"],
            "clothlab: --fps 0: must be > 0\n".into(),
        ),
        (
            vec![s(&sphere), "--ply", s(&out), "--fps", "-30"],
            "clothlab: --fps -30: must be > 0\n".into(),
        ),
        (
            vec![s(&sphere), "--obj", s(&out), "--until", "-1"],
            "clothlab: --until -1: must be a time ≥ 0 seconds\n".into(),
        ),
        (
            vec![s(&sphere), "--obj", s(&a_file)],
            format!("clothlab: {}: not a folder\n", a_file.display()),
        ),
    ];
    for (args, message) in cases {
        let mut all = vec!["export"];
        all.extend(args);
        let o = clothlab(&all);
        assert_eq!(o.status.code(), Some(2), "{all:?}");
        assert_eq!(text(&o.stderr), message, "{all:?}");
        assert!(o.stdout.is_empty());
    }
    assert_eq!(names_in(dir.path()), ["a_file"]);
}

#[test]
fn a_diverging_run_keeps_the_frames_before_it() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("obj");
    let o = clothlab(&[
        "export",
        s(&lab("stiff.toml")),
        "--fps",
        "30",
        "--obj",
        s(&obj),
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("stiff.toml: diverged at step "), "{err}");
    assert!(
        err.contains("kept the frames before it: wrote 1 OBJ frame (cloth_0000.obj, t = 0 s)"),
        "{err}"
    );
    assert_eq!(names_in(&obj), ["cloth_0000.obj"]);
    let first = &read_obj(&obj.join("cloth_0000.obj"))[0];
    assert!(first.positions.iter().flatten().all(|x| x.is_finite()));
}

#[test]
fn the_capsule_is_exported_at_its_true_size() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("obj");
    let path = lab("capsule.toml");
    let o = clothlab(&["export", s(&path), "--until", "0", "--obj", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let parts = read_obj(&out.join("colliders.obj"));
    let names: Vec<&str> = parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["capsule_0"]);
    let l = clothlab::lab::load(&path).unwrap();
    let c = l.shapes::<Capsule>()[0];
    let (a, b) = (DVec3::from_array(c.a), DVec3::from_array(c.b));
    // every vertex at the radius from the axis (the renderer's inset is not exported), and the
    // mesh reaching both poles, one radius past each end
    let mut reach = [f64::INFINITY, f64::NEG_INFINITY];
    for p in &parts[0].positions {
        let p = DVec3::from_array(p.map(f64::from));
        let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
        let d = p.distance(a + (b - a) * t);
        assert!(
            (d - c.radius).abs() < 1e-6,
            "vertex {p} at {d} from the axis"
        );
        let along = (p - a).dot((b - a).normalize());
        reach = [reach[0].min(along), reach[1].max(along)];
    }
    let len = (b - a).length();
    assert!((reach[0] + c.radius).abs() < 1e-6, "{reach:?}");
    assert!((reach[1] - len - c.radius).abs() < 1e-6, "{reach:?}");
    assert!(!parts[0].faces.is_empty());
}
