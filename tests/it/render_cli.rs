//! `clothlab render` end to end through the real binary: PNG, GIF and terminal output, bad
//! arguments (exit 2 with the message) and a diverging lab (exit 3, nothing written).
//!
//! The image tests need a graphics adapter; Mesa's software one is enough
//! (`apt-get install mesa-vulkan-drivers`, or the GL route with libegl1-mesa). Without one they
//! fail with the renderer's "no graphics adapter" message in the command's stderr.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A small, quick version of the course's first scene.
const SMALL: [&str; 4] = ["--set", "cloth.nx=16", "--set", "cloth.ny=16"];

fn lab(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("labs")
        .join(name)
}

fn clothlab(args: &[&str], dir: &Path) -> Output {
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args(args)
        .env("XDG_RUNTIME_DIR", &xdg)
        .env("COLORTERM", "truecolor")
        .output()
        .expect("run clothlab")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Files in `dir` other than the xdg folder: what the command left behind.
fn written(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "xdg")
        .collect();
    names.sort();
    names
}

/// Distinct colours in an image: a blank or one-colour frame has one or two.
fn colours(img: &image::RgbaImage) -> usize {
    let mut seen: Vec<[u8; 4]> = img.pixels().map(|p| p.0).collect();
    seen.sort();
    seen.dedup();
    seen.len()
}

#[test]
fn png_has_the_requested_size_and_shows_the_cloth() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cloth.png");
    let p2 = lab("pinned2.toml");
    let mut args = vec!["render", p2.to_str().unwrap(), "--at", "0.05"];
    args.extend(SMALL);
    args.extend(["--size", "96x72", "--png", out.to_str().unwrap()]);
    let o = clothlab(&args, dir.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let img = image::open(&out).unwrap().to_rgba8();
    assert_eq!(img.dimensions(), (96, 72));
    assert!(
        colours(&img) > 50,
        "a lit cloth has shades, got {}",
        colours(&img)
    );
    // The cloth (reddish, view.cloth_color = 0.8, 0.3, 0.3) covers a real part of the frame
    // and the background the rest.
    let red = img
        .pixels()
        .filter(|p| p[0] as u16 > p[2] as u16 + 30)
        .count();
    let share = red as f64 / (96.0 * 72.0);
    assert!((0.05..0.9).contains(&share), "cloth covers {share:.3}");
    // Written atomically: just the image, no temp file beside it.
    assert_eq!(written(dir.path()), vec!["cloth.png"]);
    // and it says what it wrote
    let bytes = std::fs::metadata(&out).unwrap().len();
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        format!(
            "wrote {} (96×72, t = 0.05 s, {})\n",
            out.display(),
            clothlab::out::num::fmt_bytes(bytes)
        )
    );
}

#[test]
fn gif_has_the_requested_frame_count() {
    use image::AnimationDecoder;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("clip.gif");
    let p2 = lab("pinned2.toml");
    let mut args = vec!["render", p2.to_str().unwrap()];
    args.extend(SMALL);
    args.extend(["--size", "48x36", "--gif", out.to_str().unwrap()]);
    args.extend(["--frames", "5", "--fps", "30"]);
    let o = clothlab(&args, dir.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let file = std::io::BufReader::new(std::fs::File::open(&out).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), 5);
    assert_eq!(frames[0].buffer().dimensions(), (48, 36));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        said.starts_with(&format!(
            "wrote {} (48×36, 5 frames at 30 fps, ",
            out.display()
        )),
        "{said}"
    );
    // The cloth falls: the first and last frames differ.
    assert_ne!(frames[0].buffer(), frames[4].buffer());
}

#[test]
fn term_prints_half_block_rows_with_colour_escapes() {
    let dir = tempfile::tempdir().unwrap();
    let p2 = lab("pinned2.toml");
    let mut args = vec!["render", p2.to_str().unwrap(), "--at", "0"];
    args.extend(SMALL);
    args.extend(["--size", "24x10", "--term"]);
    let o = clothlab(&args, dir.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // 10 pixel rows make 5 cell rows, each 24 half blocks, 24-bit colour, reset at the end.
    assert_eq!(lines.len(), 5, "{text}");
    for l in &lines {
        assert_eq!(l.matches('▀').count(), 24, "{l:?}");
        assert!(l.starts_with("\x1b[38;2;"), "{l:?}");
        assert!(l.ends_with("\x1b[0m"), "{l:?}");
    }
    assert!(written(dir.path()).is_empty());
}

#[test]
fn an_unknown_shader_exits_2_naming_the_choices() {
    let dir = tempfile::tempdir().unwrap();
    let p2 = lab("pinned2.toml");
    let o = clothlab(
        &[
            "render",
            p2.to_str().unwrap(),
            "--shader",
            "phong",
            "--term",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("unknown shader `phong`; one of: wireframe, normal, diffuse, blinn_phong,"),
        "{e}"
    );
}

#[test]
fn a_bad_size_exits_2_saying_the_format() {
    let dir = tempfile::tempdir().unwrap();
    let p2 = lab("pinned2.toml");
    let png = dir.path().join("x.png");
    for (size, why) in [
        ("320", "size `320` is not WIDTHxHEIGHT, e.g. 320x240"),
        ("0x10", "size `0x10`: width and height must be at least 1"),
    ] {
        let o = clothlab(
            &[
                "render",
                p2.to_str().unwrap(),
                "--size",
                size,
                "--png",
                png.to_str().unwrap(),
            ],
            dir.path(),
        );
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains(why), "{}", stderr(&o));
    }
    assert!(written(dir.path()).is_empty());
}

#[test]
fn rendering_past_a_divergence_exits_3_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let p2 = lab("pinned2.toml");
    let png = dir.path().join("nan.png");
    let gif = dir.path().join("nan.gif");
    // Far too stiff for the time step, and nothing to tame it: blows up within a frame.
    let unstable = [
        "--set",
        "cloth.ks=1e7",
        "--set",
        "sim.provot=false",
        "--size",
        "32x24",
    ];
    for out in [
        ["--png", png.to_str().unwrap()],
        ["--gif", gif.to_str().unwrap()],
    ] {
        let mut args = vec!["render", p2.to_str().unwrap(), "--at", "0.5"];
        args.extend(SMALL);
        args.extend(unstable);
        args.extend(out);
        let o = clothlab(&args, dir.path());
        assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
        assert!(stderr(&o).contains("diverged at step"), "{}", stderr(&o));
    }
    assert!(written(dir.path()).is_empty(), "{:?}", written(dir.path()));
}

#[test]
fn a_missing_lab_exits_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = clothlab(&["render", "no/such/lab.toml", "--term"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no/such/lab.toml"), "{}", stderr(&o));
}

/// Runs clothlab without a desktop session: no XDG_RUNTIME_DIR, no display.
fn clothlab_without_desktop(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args(args)
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("DISPLAY")
        .env_remove("NODEVICE_SELECT")
        .output()
        .expect("run clothlab")
}

/// Lines of stderr that clothlab did not mean to print: the graphics stack's own complaints.
fn stray_lines(o: &Output) -> Vec<String> {
    stderr(o)
        .lines()
        .filter(|l| !l.starts_with("clothlab") && !l.trim().is_empty())
        .map(str::to_string)
        .collect()
}

#[test]
fn headless_commands_print_no_stray_lines_without_a_desktop_session() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("sphere.png");
    let sphere = lab("sphere.toml");
    let mut render = vec!["render", sphere.to_str().unwrap(), "--at", "0.05"];
    render.extend(SMALL);
    render.extend(["--size", "64x48", "--png", png.to_str().unwrap()]);
    let o = clothlab_without_desktop(&render);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(stray_lines(&o), Vec::<String>::new(), "render");
    assert!(png.exists());

    let sheet = dir.path().join("sheet.png");
    let mut sweep = vec!["sweep", sphere.to_str().unwrap(), "--at", "0.05"];
    sweep.extend(["--vary", "cloth.nx=8", "--vary", "cloth.ny=8"]);
    sweep.extend([
        "--vary",
        "cloth.ks=500,5000",
        "--png",
        sheet.to_str().unwrap(),
    ]);
    let o = clothlab_without_desktop(&sweep);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(stray_lines(&o), Vec::<String>::new(), "sweep");
}

#[test]
fn a_backend_name_wgpu_does_not_know_is_an_error_naming_the_variable() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("x.png");
    let p2 = lab("pinned2.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args(["render", p2.to_str().unwrap(), "--size", "8x8", "--png"])
        .arg(&png)
        .env("WGPU_BACKEND", "glide")
        .env("XDG_RUNTIME_DIR", dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        stderr(&o).trim_end(),
        "clothlab: graphics device: WGPU_BACKEND=glide names no graphics backend; \
         use vulkan, gl or a comma list"
    );
}

/// The cloth's pixels: view.cloth_color is reddish (0.8, 0.3, 0.3), colliders and background grey.
fn is_cloth(p: &image::Rgba<u8>) -> bool {
    p[0] as u16 > p[2] as u16 + 30
}

#[test]
fn every_shipped_lab_frames_its_cloth_at_the_default_view() {
    let dir = tempfile::tempdir().unwrap();
    let labs = Path::new(env!("CARGO_MANIFEST_DIR")).join("labs");
    let mut names: Vec<String> = std::fs::read_dir(&labs)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml") && n != "reference.toml")
        .collect();
    names.sort();
    assert!(names.len() >= 10, "{names:?}");
    let (w, h) = (120u32, 90u32);
    for name in &names {
        let png = dir.path().join(format!("{name}.png"));
        let lab = labs.join(name);
        let size = format!("{w}x{h}");
        let args = [
            "render",
            lab.to_str().unwrap(),
            "--size",
            &size,
            "--png",
            png.to_str().unwrap(),
        ];
        let o = clothlab(&args, dir.path());
        if o.status.code() == Some(3) {
            continue; // a lab that diverges on purpose (stiff.toml) has no picture at its end
        }
        assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
        let img = image::open(&png).unwrap().to_rgba8();
        let (mut x0, mut x1, mut y0, mut y1) = (w, 0, h, 0);
        for (x, y, p) in img.enumerate_pixels() {
            if is_cloth(p) {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
        }
        let span = (x1.saturating_sub(x0) + 1).max(y1.saturating_sub(y0) + 1) as f64;
        assert!(
            span >= 0.5 * h.min(w) as f64,
            "{name}: the cloth spans {span} px of the frame's {h}"
        );
    }
}
