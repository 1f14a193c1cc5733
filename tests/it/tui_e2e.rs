//! End to end: the real binary in a 200 × 60 tmux pane; keys in, the captured screen out.
//! Skips (saying why) when tmux or the shipped labs are missing.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

struct Tmux {
    session: String,
}

impl Tmux {
    fn run(args: &[&str]) -> String {
        let out = Command::new("tmux").args(args).output().expect("run tmux");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
    fn keys(&self, keys: &[&str]) {
        let mut args = vec!["send-keys", "-t", &self.session];
        args.extend_from_slice(keys);
        Tmux::run(&args);
    }
    fn capture(&self) -> String {
        Tmux::run(&["capture-pane", "-p", "-t", &self.session])
    }
    /// Polls the pane until `ok` holds (bounded; the machine is slow and shared).
    fn wait_for(&self, what: &str, ok: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let screen = self.capture();
            if ok(&screen) {
                return screen;
            }
            assert!(
                Instant::now() < deadline,
                "waited 60 s for {what}; screen:\n{screen}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        Tmux::run(&["kill-session", "-t", &self.session]);
    }
}

/// The number after `label` on the side panel, e.g. "sim time    1.234 s" → 1.234.
fn panel_number(screen: &str, label: &str) -> Option<f64> {
    let line = screen.lines().find(|l| l.contains(label))?;
    let rest = &line[line.find(label)? + label.len()..];
    rest.split_whitespace().next()?.parse().ok()
}

/// The editor's selected field, from its prompt line (the line under the editor's inner rule):
/// "│ cloth.ks: spring constant │" → "cloth.ks".
fn selected_field(screen: &str) -> Option<String> {
    let mut lines = screen.lines();
    lines.find(|l| l.starts_with("│──"))?;
    let prompt = lines.next()?.trim_start_matches('│').trim_start();
    Some(prompt.split(':').next()?.trim().to_string())
}

/// The editor's prompt line: "cloth.ks = 80█" while typing, "cloth.ks: spring constant" else.
fn prompt_line(screen: &str) -> Option<String> {
    let mut lines = screen.lines();
    lines.find(|l| l.starts_with("│──"))?;
    Some(lines.next()?.trim_start_matches('│').trim().to_string())
}

#[test]
fn keys_drive_the_lab_and_the_terminal_is_restored() {
    if Command::new("tmux").arg("-V").output().is_err() {
        eprintln!("SKIPPED tui_e2e: tmux is not installed");
        return;
    }
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("labs/pinned2.toml");
    if !shipped.exists() {
        eprintln!("SKIPPED tui_e2e: labs/pinned2.toml is missing");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let lab = dir.path().join("pinned2.toml");
    std::fs::copy(&shipped, &lab).unwrap();
    let xdg = dir.path().join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let session = format!("clothlab-e2e-{}", std::process::id());
    let cmd = format!(
        "env XDG_RUNTIME_DIR={} {} {}; echo CLOTHLAB-EXITED:$?; sleep 60",
        xdg.display(),
        env!("CARGO_BIN_EXE_clothlab"),
        lab.display()
    );
    Tmux::run(&[
        "new-session",
        "-d",
        "-s",
        &session,
        "-x",
        "200",
        "-y",
        "60",
        &cmd,
    ]);
    let t = Tmux { session };

    // Running: simulated time advances.
    let s0 = t.wait_for("the side panel", |s| {
        panel_number(s, "sim time").is_some_and(|x| x > 0.0)
    });
    assert!(s0.contains(" running "), "{s0}");
    let first = panel_number(&s0, "sim time").unwrap();
    t.wait_for("time to advance", |s| {
        panel_number(s, "sim time").is_some_and(|x| x > first)
    });

    // Pause: time stands still.
    t.keys(&["Space"]);
    let p = t.wait_for("pause", |s| s.contains(" paused "));
    let frozen = panel_number(&p, "sim time").unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let later = t.capture();
    assert_eq!(panel_number(&later, "sim time"), Some(frozen), "{later}");
    // One frame: exactly steps_per_frame (30 in pinned2) more steps.
    let steps = panel_number(&later, "steps ").unwrap();
    t.keys(&["n"]);
    let stepped = t.wait_for("one frame", |s| {
        panel_number(s, "steps ").is_some_and(|x| x > steps)
    });
    assert_eq!(panel_number(&stepped, "steps "), Some(steps + 30.0));
    assert!(stepped.contains(" paused "));
    let margin = panel_number(&stepped, "stability").unwrap();
    assert!(margin > 0.0 && margin < 1.0, "{stepped}");

    // Wind on.
    assert!(later.contains("wind        off"), "{later}");
    t.keys(&["w"]);
    t.wait_for("wind on", |s| s.contains("wind        on"));

    // Edit ks: open the editor, walk down to cloth.ks, type a value.
    t.keys(&["e"]);
    t.wait_for("the editor", |s| s.contains(" parameters "));
    // One Down at a time, each waiting for the selection to move, so none is lost or extra.
    let mut at = selected_field(&t.capture());
    for _ in 0..200 {
        if at.as_deref() == Some("cloth.ks") {
            break;
        }
        t.keys(&["Down"]);
        let moved = t.wait_for("the selection to move", |s| selected_field(s) != at);
        at = selected_field(&moved);
    }
    assert_eq!(at.as_deref(), Some("cloth.ks"));
    t.keys(&["Enter"]);
    t.wait_for("the value prompt", |s| s.contains("cloth.ks = "));
    for _ in 0..24 {
        t.keys(&["BSpace"]);
    }
    t.keys(&["8", "0", "0", "Enter"]);
    // The editor covers the preview only: the side panel shows the edit count meanwhile.
    let edited = t.wait_for("the edit applied", |s| {
        s.contains("cloth.ks = 800 (live)") && s.contains("2 unsaved")
    });
    assert!(edited.contains("800.0 *"), "{edited}");
    // A live edit keeps the cloth (same step count) and the stability margin follows the new ks:
    // the panel shows dt over the engine's critical step, or over the cheap bound while that is
    // still being computed in the background; both are computed here for ks = 800 N/m.
    let (exact, cheap) = {
        let mut l = clothlab::lab::load(&lab).unwrap();
        l.cloth.ks = 800.0;
        let run = clothlab::sim::run::Run::new(&l);
        let dt = run.scene.dt;
        (
            dt / clothlab::sim::integrate::critical_dt(&run.cloth, &run.scene).dt,
            dt / clothlab::sim::integrate::cheap_critical_dt(&run.cloth, &run.scene),
        )
    };
    assert!(
        exact < margin && cheap < margin,
        "a softer cloth is further from its limit"
    );
    let after = t.wait_for("the new stability margin", |s| {
        panel_number(s, "stability")
            .is_some_and(|m| (m - exact).abs() <= 0.0015 || (m - cheap).abs() <= 0.0015)
    });
    assert_eq!(
        panel_number(&after, "steps "),
        panel_number(&stepped, "steps ")
    );
    // Esc, then wait: an Esc written together with the next key reads as Alt+that key.
    t.keys(&["Escape"]);
    t.wait_for("the editor to close", |s| !s.contains(" parameters "));
    t.keys(&["C-s"]);
    t.wait_for("the save", |s| s.contains("saved 2 edit(s)"));
    let text = std::fs::read_to_string(&lab).unwrap();
    let saved = clothlab::lab::load(&lab).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(saved.cloth.ks, 800.0, "{text}");
    assert!(saved.wind.enabled, "{text}");
    // The rest of the file (its comment first) is kept.
    assert!(text.starts_with("# The course's first scene"), "{text}");

    // A double Esc (tmux sends a fast one as one `ESC ESC` key) backs out of the value prompt
    // only, never further: the editor stays open and the UI runs on.
    t.keys(&["e"]);
    t.wait_for("the editor", |s| s.contains(" parameters "));
    t.keys(&["Enter"]);
    let typing = |s: &str| prompt_line(s).is_some_and(|p| p.contains(" = "));
    t.wait_for("the value prompt", typing);
    t.keys(&["Escape", "Escape"]);
    t.wait_for("the prompt to close", |s| {
        !typing(s) && prompt_line(s).is_some()
    });
    std::thread::sleep(Duration::from_millis(800));
    let still = t.capture();
    assert!(
        still.contains(" parameters "),
        "the editor stays open:\n{still}"
    );
    assert!(!still.contains("CLOTHLAB-EXITED"), "{still}");
    // The same double Esc sent as two keys (as a terminal without tmux, or tmux with
    // escape-time 0, delivers it) does the same: one level, not two.
    t.keys(&["Enter"]);
    t.wait_for("the value prompt again", typing);
    t.keys(&["Escape"]);
    std::thread::sleep(Duration::from_millis(100));
    t.keys(&["Escape"]);
    t.wait_for("the prompt to close again", |s| {
        !typing(s) && prompt_line(s).is_some()
    });
    std::thread::sleep(Duration::from_millis(800));
    let still = t.capture();
    assert!(
        still.contains(" parameters "),
        "the editor stays open:\n{still}"
    );
    assert!(!still.contains("CLOTHLAB-EXITED"), "{still}");
    // A later Esc closes the editor.
    t.keys(&["Escape"]);
    t.wait_for("the editor to close", |s| !s.contains(" parameters "));

    // Graphics: `g` asks for kitty, which tmux does not answer: half-blocks, and the reason.
    t.keys(&["g"]);
    let g = t.wait_for("the graphics answer", |s| s.contains("graphics: kitty"));
    assert!(g.contains("half-blocks"), "{g}");
    assert!(g.contains("graphics    half-blocks (asked kitty)"), "{g}");

    // The study pane runs a work-precision study of the lab as it is now, in the background (the
    // simulation keeps running); closing it cancels the study. (Its finished chart is checked
    // on a small lab in tui_app and tui_snapshots: a 50² study in a debug build takes a while.)
    t.keys(&["Space"]);
    t.wait_for("running again", |s| s.contains(" running "));
    t.keys(&["v"]);
    let pane = t.wait_for("the study pane", |s| {
        s.contains("work-precision of") && s.contains("run ")
    });
    assert!(pane.contains("studying the lab as it is now"), "{pane}");
    let before = panel_number(&pane, "sim time").unwrap();
    t.wait_for("the simulation to go on meanwhile", |s| {
        panel_number(s, "sim time").is_some_and(|x| x > before)
    });
    t.keys(&["v"]);
    t.wait_for("the pane to close", |s| !s.contains("work-precision of"));

    // Quit: exit code 0 and the alternate screen is gone.
    t.keys(&["q"]);
    let done = t.wait_for("exit", |s| s.contains("CLOTHLAB-EXITED:"));
    assert!(done.contains("CLOTHLAB-EXITED:0"), "{done}");
    assert!(!done.contains("sim time"), "UI left on screen:\n{done}");
    let alt = Tmux::run(&["display-message", "-p", "-t", &t.session, "#{alternate_on}"]);
    assert_eq!(alt.trim(), "0");
}

#[test]
fn the_graphics_flag_is_checked_and_named_on_screen() {
    // A wrong value is a usage error (exit 2) that lists the right ones.
    let out = Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args(["--graphics", "ascii"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("invalid value 'ascii' for '--graphics <GRAPHICS>'")
            && err.contains("auto, halfblock, kitty, sixel"),
        "{err}"
    );
    if Command::new("tmux").arg("-V").output().is_err() {
        eprintln!("SKIPPED the tmux half of the graphics flag test: tmux is not installed");
        return;
    }
    // In tmux, `--graphics sixel` asks the terminal, which answers (tmux does), and the UI
    // names what it got and why: sixel where tmux was built with it, else half-blocks.
    let dir = tempfile::tempdir().unwrap();
    let xdg = dir.path().join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let session = format!("clothlab-e2e-graphics-{}", std::process::id());
    let cmd = format!(
        "env XDG_RUNTIME_DIR={} {} --graphics sixel; echo CLOTHLAB-EXITED:$?; sleep 60",
        xdg.display(),
        env!("CARGO_BIN_EXE_clothlab"),
    );
    Tmux::run(&[
        "new-session",
        "-d",
        "-s",
        &session,
        "-x",
        "120",
        "-y",
        "40",
        &cmd,
    ]);
    let t = Tmux { session };
    let s = t.wait_for("the graphics line", |s| s.contains("graphics: sixel"));
    if s.contains("graphics: sixel (the terminal answered it)") {
        assert!(s.contains("graphics    sixel"), "{s}");
    } else {
        assert!(s.contains("half-blocks"), "{s}");
        assert!(s.contains("graphics    half-blocks (asked sixel)"), "{s}");
    }
    t.keys(&["q"]);
    let done = t.wait_for("exit", |s| s.contains("CLOTHLAB-EXITED:"));
    assert!(done.contains("CLOTHLAB-EXITED:0"), "{done}");
}

/// A copy of a shipped lab in a fresh folder, and the session's command line running the lab in
/// it (`wrap` gets the clothlab command and makes the pane's command).
struct Lab {
    dir: tempfile::TempDir,
    lab: std::path::PathBuf,
}

impl Lab {
    /// None (after saying why) where tmux or the shipped lab is missing.
    fn copy(name: &str) -> Option<Lab> {
        if Command::new("tmux").arg("-V").output().is_err() {
            eprintln!("SKIPPED: tmux is not installed");
            return None;
        }
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("labs")
            .join(name);
        if !shipped.exists() {
            eprintln!("SKIPPED: labs/{name} is missing");
            return None;
        }
        let dir = tempfile::tempdir().unwrap();
        let lab = dir.path().join(name);
        std::fs::copy(&shipped, &lab).unwrap();
        std::fs::create_dir_all(dir.path().join("xdg")).unwrap();
        Some(Lab { dir, lab })
    }

    /// The clothlab command opening this lab.
    fn command(&self) -> String {
        format!(
            "env XDG_RUNTIME_DIR={} {} {}",
            self.dir.path().join("xdg").display(),
            env!("CARGO_BIN_EXE_clothlab"),
            self.lab.display()
        )
    }

    /// A detached tmux session of `w` × `h` running `cmd`.
    fn session(&self, tag: &str, w: u16, h: u16, cmd: &str) -> Tmux {
        let session = format!("clothlab-e2e-{tag}-{}", std::process::id());
        let (w, h) = (w.to_string(), h.to_string());
        Tmux::run(&["new-session", "-d", "-s", &session, "-x", &w, "-y", &h, cmd]);
        Tmux { session }
    }
}

/// The pid the pane's inner shell wrote before it became the lab, checked to be a clothlab.
fn lab_pid(pid_file: &std::path::Path) -> String {
    let pid = std::fs::read_to_string(pid_file)
        .unwrap()
        .trim()
        .to_string();
    assert!(
        is_clothlab(&pid),
        "pid {pid:?} from {} is not a clothlab",
        pid_file.display()
    );
    pid
}

/// Whether `pid` is a running clothlab process (by its command name).
fn is_clothlab(pid: &str) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/comm")).is_ok_and(|c| c.trim() == "clothlab")
}

/// Whether the lab's error banner is on screen.
fn error_banner(screen: &str) -> bool {
    screen.contains("┌ error ")
}

#[test]
fn a_file_put_back_as_it_was_clears_its_error() {
    let Some(l) = Lab::copy("pinned2.toml") else {
        return;
    };
    let cmd = format!("{}; echo CLOTHLAB-EXITED:$?; sleep 60", l.command());
    let t = l.session("putback", 160, 48, &cmd);
    t.wait_for("the side panel", |s| {
        panel_number(s, "sim time").is_some_and(|x| x > 0.0)
    });
    let original = std::fs::read_to_string(&l.lab).unwrap();
    let break_it = || {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&l.lab)
            .unwrap();
        f.write_all(b"[cloth").unwrap();
    };
    // Appended `[cloth`: the error, with the file's name and line.
    break_it();
    let broken = t.wait_for("the error banner", error_banner);
    let lines = original.lines().count() + 1;
    assert!(broken.contains(&format!(":{lines}:")), "{broken}");
    // Put back in place, byte for byte: the error goes, and the status line says why.
    std::fs::write(&l.lab, &original).unwrap();
    // Waited for together: a status line may show a passing warning first, the message after it.
    t.wait_for("the error to clear with the reason", |s| {
        !error_banner(s) && s.contains("is valid again (as before the error)")
    });
    // Broken again, then put back by renaming a new file over it (as many editors save).
    break_it();
    t.wait_for("the error banner again", error_banner);
    let fresh = l.dir.path().join("pinned2.toml.new");
    std::fs::write(&fresh, &original).unwrap();
    std::fs::rename(&fresh, &l.lab).unwrap();
    let fixed = t.wait_for("the error to clear again with the reason", |s| {
        !error_banner(s) && s.contains("is valid again")
    });
    assert!(fixed.contains(" running "), "{fixed}");
    t.keys(&["q"]);
    let done = t.wait_for("exit", |s| s.contains("CLOTHLAB-EXITED:"));
    assert!(done.contains("CLOTHLAB-EXITED:0"), "{done}");
}

#[test]
fn the_value_prompt_replaces_the_old_value_and_edits_like_a_shell() {
    let Some(l) = Lab::copy("pinned2.toml") else {
        return;
    };
    let cmd = format!("{}; echo CLOTHLAB-EXITED:$?; sleep 60", l.command());
    let t = l.session("prompt", 160, 48, &cmd);
    t.wait_for("the side panel", |s| panel_number(s, "sim time").is_some());
    t.keys(&["e"]);
    t.wait_for("the editor", |s| s.contains(" parameters "));
    let mut at = selected_field(&t.capture());
    for _ in 0..200 {
        if at.as_deref() == Some("cloth.bending_scale") {
            break;
        }
        t.keys(&["Down"]);
        let moved = t.wait_for("the selection to move", |s| selected_field(s) != at);
        at = selected_field(&moved);
    }
    assert_eq!(at.as_deref(), Some("cloth.bending_scale"));
    let prompt_is = |want: &str| {
        let want = format!("cloth.bending_scale = {want}");
        move |s: &str| prompt_line(s).is_some_and(|p| p.starts_with(&want))
    };
    // Enter, then typing: the selected old value is replaced, 20000 and not 0.220000.
    t.keys(&["Enter"]);
    t.wait_for("the prompt with the old value", prompt_is("0.2 "));
    t.keys(&["2", "0", "0", "0", "0"]);
    t.wait_for("the typed value", prompt_is("20000 "));
    t.keys(&["Enter"]);
    t.wait_for("the value set", |s| {
        s.contains("cloth.bending_scale = 20000 (live)")
    });
    // An arrow keeps the old value; Home, Delete and End edit it in place.
    t.keys(&["Enter"]);
    t.wait_for("the prompt", prompt_is("20000.0 "));
    t.keys(&["Left"]);
    t.keys(&["5"]);
    t.wait_for("a digit before the last", prompt_is("20000.50 "));
    t.keys(&["Home"]);
    t.keys(&["DC"]);
    t.wait_for("Delete at the start", prompt_is("0000.50 "));
    t.keys(&["End"]);
    t.keys(&["M-BSpace"]);
    t.wait_for("Alt-Backspace to the point", prompt_is("0000. "));
    t.keys(&["C-w"]);
    t.wait_for("Ctrl-W to the start", prompt_is(" "));
    t.keys(&["1", "2", "3", "Left", "C-u"]);
    t.wait_for("Ctrl-U before the cursor", prompt_is("3 "));
    t.keys(&["Enter"]);
    t.wait_for("the value set", |s| {
        s.contains("cloth.bending_scale = 3 (live)")
    });
    t.keys(&["q"]);
    let done = t.wait_for("exit", |s| s.contains("CLOTHLAB-EXITED:"));
    assert!(done.contains("CLOTHLAB-EXITED:0"), "{done}");
}

/// The pane after the lab ended: back at the shell, nothing of the lab left, the terminal in
/// line mode with its cursor.
fn assert_restored(t: &Tmux, screen: &str) {
    assert!(
        !screen.contains("sim time"),
        "the lab left on screen:\n{screen}"
    );
    assert!(
        !screen.contains("▀"),
        "the preview left on screen:\n{screen}"
    );
    let flags = Tmux::run(&[
        "display-message",
        "-p",
        "-t",
        &t.session,
        "#{alternate_on} #{cursor_flag}",
    ]);
    assert_eq!(flags.trim(), "0 1", "main screen, cursor shown");
    // `stty` (run by the pane's shell after the lab) lists icanon and echo, not -icanon / -echo.
    assert!(screen.contains("LINE-MODE: icanon echo"), "{screen}");
}

#[test]
fn signals_and_ctrl_c_restore_the_terminal_with_the_documented_status() {
    let Some(l) = Lab::copy("pinned2.toml") else {
        return;
    };
    for (how, status) in [("TERM", 143), ("HUP", 129), ("INT", 130), ("C-c", 0)] {
        let pid_file = l.dir.path().join(format!("pid-{how}"));
        // The inner shell writes its pid and becomes clothlab (exec), so the pid is the lab's.
        let cmd = format!(
            "sh -c 'echo $$ > {}; exec {}'; echo CLOTHLAB-EXITED:$?; \
             echo LINE-MODE: $(stty -a | tr ' ;' '\\n\\n' | grep -x -e icanon -e echo | tr '\\n' ' '); \
             sleep 60",
            pid_file.display(),
            l.command()
        );
        let t = l.session(&format!("sig{how}"), 120, 36, &cmd);
        t.wait_for("the side panel", |s| {
            panel_number(s, "sim time").is_some_and(|x| x > 0.0)
        });
        if how == "C-c" {
            t.keys(&["C-c"]);
        } else {
            let pid = lab_pid(&pid_file);
            let ok = Command::new("kill")
                .args([&format!("-{how}"), pid.trim()])
                .status()
                .unwrap();
            assert!(ok.success());
        }
        let done = t.wait_for("exit", |s| s.contains("LINE-MODE:"));
        assert!(
            done.contains(&format!("CLOTHLAB-EXITED:{status}\n")),
            "{how}: exit status {status}\n{done}"
        );
        assert_restored(&t, &done);
    }
    let text = std::fs::read_to_string(&l.lab).unwrap();
    assert!(clothlab::lab::load(&l.lab).is_ok(), "{text}");
}

#[test]
fn closing_the_terminal_ends_the_lab_with_129_and_a_whole_file() {
    let Some(l) = Lab::copy("pinned2.toml") else {
        return;
    };
    let label = l.lab.display().to_string();
    // Closed without a SIGHUP reaching the lab (its shell ignores SIGHUP and so passes none on),
    // then closed and SIGHUP sent after (as an interactive shell passes it to its jobs).
    for (round, hup) in [(0, false), (1, true)] {
        let before = std::fs::read_to_string(&l.lab).unwrap();
        let pid_file = l.dir.path().join(format!("pid-{round}"));
        let status_file = l.dir.path().join(format!("status-{round}"));
        // The wrapping shell ignores SIGHUP so that it outlives the pane and records the
        // status; the inner one writes its pid and becomes the lab.
        let cmd = format!(
            "sh -c 'trap \"\" HUP; sh -c \"echo \\$\\$ > {}; exec {}\"; echo $? > {}'",
            pid_file.display(),
            l.command(),
            status_file.display()
        );
        let t = l.session(&format!("hangup{round}"), 120, 36, &cmd);
        t.wait_for("the side panel", |s| {
            panel_number(s, "sim time").is_some_and(|x| x > 0.0)
        });
        // An edit and a save just before the terminal goes: the file is the saved one, whole.
        t.keys(&["w"]);
        t.wait_for("the wind to change", |s| s.contains("wind.enabled = "));
        t.keys(&["C-s"]);
        t.wait_for("the save", |s| s.contains("saved 1 edit(s)"));
        let wind = clothlab::lab::load(&l.lab).unwrap().wind.enabled;
        let pid = lab_pid(&pid_file);
        Tmux::run(&["kill-session", "-t", &t.session]);
        // It may have ended already (the closed terminal); its pid may then be another
        // process's (pid_max is 32768 here), so the signal goes only to a clothlab.
        if hup && is_clothlab(&pid) {
            let _ = Command::new("kill").args(["-HUP", &pid]).status();
        }
        let deadline = Instant::now() + Duration::from_secs(60);
        let status = loop {
            match std::fs::read_to_string(&status_file) {
                Ok(s) if s.ends_with('\n') => break s,
                _ => {}
            }
            assert!(Instant::now() < deadline, "the lab did not end within 60 s");
            std::thread::sleep(Duration::from_millis(100));
        };
        assert_eq!(status.trim(), "129", "round {round} (SIGHUP sent: {hup})");
        let want = clothlab::lab::edit::apply_edits(
            &before,
            &label,
            &[("wind.enabled".to_string(), wind.to_string())],
        )
        .unwrap();
        assert_eq!(std::fs::read_to_string(&l.lab).unwrap(), want);
        let names: Vec<_> = std::fs::read_dir(l.dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(!names.iter().any(|n| n.contains(".tmp-")), "{names:?}");
    }
}
