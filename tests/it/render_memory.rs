//! The renderer's memory does not grow with the frames it makes (issue 23: on lavapipe each frame
//! once kept about 1 MB). Resident memory is a bound, not a timing, so these are stable; each
//! measurement runs in a process of its own so that no other test's allocations count.

use std::path::{Path, PathBuf};
use std::process::Command;

use clothlab::lab::{self, Shader};
use clothlab::render::{FrameInput, Renderer};
use clothlab::sim::run::Run;
use clothlab::tui::preview::{draw_half_blocks, frame_size};
use ratatui::buffer::Buffer;
use ratatui::layout::Rect;

/// Frames before the first reading: pipelines compile and pools fill on the first frames.
const WARM_FRAMES: usize = 20;
/// Frames after it: at the old rate (about 1 MB a frame) these would add hundreds of MB.
const FRAMES: usize = 300;
/// What the process may gain over those frames: allocator noise, not a per-frame cost.
const SLACK_MB: f64 = 8.0;

fn resident_mb() -> f64 {
    let statm = std::fs::read_to_string("/proc/self/statm").expect("/proc/self/statm");
    let pages: f64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .expect("resident pages");
    // SAFETY: sysconf has no preconditions.
    pages * unsafe { libc::sysconf(libc::_SC_PAGESIZE) } as f64 / 1e6
}

fn labs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("labs")
}

/// Runs the test named `child` of this module in a fresh process of this test binary.
fn in_own_process(child: &str) {
    let module = module_path!();
    // In a test crate of one file the module path is the crate; in a crate of modules, the
    // crate comes first and the harness names the test from the module on.
    let name = match module.split_once("::") {
        Some((_, rest)) => format!("{rest}::{child}"),
        None => child.to_string(),
    };
    let out = Command::new(std::env::current_exe().unwrap())
        .args([
            name.as_str(),
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("CLOTHLAB_MEMORY_CHILD", "1")
        .output()
        .expect("run the test binary");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{text}");
    assert!(out.status.success(), "{child} failed:\n{text}");
    assert!(text.contains("1 passed"), "{child} did not run:\n{text}");
}

#[test]
fn tui_preview_frames_keep_memory_flat_on_every_look() {
    in_own_process("child_tui_preview_frames");
}

/// The TUI's path: the lab's cloth as it moves, rendered at the preview's size and drawn into a
/// buffer as half blocks, frame after frame, through every look.
#[test]
#[ignore = "run in its own process by tui_preview_frames_keep_memory_flat_on_every_look"]
fn child_tui_preview_frames() {
    assert!(
        std::env::var_os("CLOTHLAB_MEMORY_CHILD").is_some(),
        "run by its parent test"
    );
    let lab = lab::load(&labs().join("sphere.toml")).unwrap();
    let mut run = Run::new(&lab);
    let mut renderer = match Renderer::new() {
        Ok(r) => r,
        Err(e) => panic!("{e}"),
    };
    let area = Rect::new(0, 0, 120, 40);
    let (w, h) = frame_size(area);
    let mut buf = Buffer::empty(area);
    let mut view = lab.view.clone();
    let mut frame = |run: &mut Run, k: usize| {
        view.shader = Shader::ALL[k % Shader::ALL.len()];
        run.run_for(2, |_, _| std::ops::ControlFlow::Continue(()));
        let img = renderer
            .render(&FrameInput {
                cloth: &run.cloth,
                colliders: &run.scene.colliders,
                view: &view,
                width: w,
                height: h,
            })
            .expect("frame");
        draw_half_blocks(&img, area, &mut buf);
    };
    for k in 0..WARM_FRAMES {
        frame(&mut run, k);
    }
    let warm = resident_mb();
    for k in 0..FRAMES {
        frame(&mut run, k);
    }
    let last = resident_mb();
    println!(
        "{} ({w}×{h}): {warm:.1} MB after {WARM_FRAMES} frames, {last:.1} MB after {} more",
        renderer.adapter(),
        FRAMES
    );
    assert!(
        last - warm <= SLACK_MB,
        "resident memory grew {:.1} MB over {FRAMES} frames ({warm:.1} → {last:.1} MB)",
        last - warm
    );
}

/// Peak resident memory of `clothlab render --gif` for `frames` frames, from the kernel's
/// accounting of the child.
fn gif_peak_kb(frames: u32, dir: &Path) -> i64 {
    // reaped by wait4 below, which also reports its peak memory
    #[allow(clippy::zombie_processes)]
    let child = Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args(["render", labs().join("sphere.toml").to_str().unwrap()])
        .args([
            "--set",
            "cloth.nx=12",
            "--set",
            "cloth.ny=12",
            "--size",
            "160x120",
        ])
        .args(["--frames", &frames.to_string(), "--gif"])
        .arg(dir.join(format!("{frames}.gif")))
        .env("XDG_RUNTIME_DIR", dir)
        .spawn()
        .expect("run clothlab");
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value, and wait4 only writes through the pointers.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as i32, "wait4");
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "status {status}"
    );
    usage.ru_maxrss
}

#[test]
fn a_long_gif_needs_no_more_memory_than_a_short_one() {
    let dir = tempfile::tempdir().unwrap();
    let short = gif_peak_kb(20, dir.path());
    let long = gif_peak_kb(200, dir.path());
    println!("render --gif: {short} kB at 20 frames, {long} kB at 200");
    assert!(
        (long as f64) <= 1.2 * short as f64,
        "200 frames peaked at {long} kB, 20 frames at {short} kB"
    );
    let decoded = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
        std::fs::File::open(dir.path().join("200.gif")).unwrap(),
    ))
    .unwrap();
    use image::AnimationDecoder;
    assert_eq!(decoded.into_frames().count(), 200);
}
