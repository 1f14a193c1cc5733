//! The real `clothlab` binary on the shipped labs: exit codes, JSON keys, overrides, position
//! dumps, identical results on 1 and 2 threads, and `bench --json`. Runs are kept short.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

fn clothlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the clothlab binary runs")
}

fn json_of(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not JSON ({e}): {}\nstderr: {}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

#[test]
fn stiff_lab_exits_3_with_a_diverged_object() {
    let out = clothlab(&["run", "labs/stiff.toml", "--seconds", "0.05", "--json"]);
    assert_eq!(out.status.code(), Some(3));
    let v = json_of(&out);
    let d = &v["diverged"];
    assert!(d.is_object(), "diverged = {d}");
    assert!(d["step"].as_u64().unwrap() > 0);
    assert!(d["reason"].as_str().unwrap().contains("kinetic energy"));
}

#[test]
fn tear_lab_breaks_springs_and_pinned2_breaks_none() {
    // the tear lab starts to rip after 0.3 s
    let out = clothlab(&["run", "labs/tear.toml", "--seconds", "0.6", "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let v = json_of(&out);
    assert!(v["spring_breaks"].as_u64().unwrap() > 0, "{v}");
    assert_eq!(
        v["active_springs"].as_u64().unwrap() + v["spring_breaks"].as_u64().unwrap(),
        v["springs"].as_u64().unwrap()
    );

    let out = clothlab(&[
        "run",
        "labs/pinned2.toml",
        "--seconds",
        "0.05",
        "--set",
        "tear.enabled=true",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0));
    let v = json_of(&out);
    assert_eq!(v["spring_breaks"], 0, "{v}");
    assert_eq!(v["diverged"], false);
    for key in [
        "steps_per_s",
        "points",
        "springs",
        "max_strain",
        "kinetic_energy",
        "provot_sweeps_max",
        "provot_cap_hits",
        "stage_times_s",
    ] {
        assert!(!v[key].is_null(), "missing {key}");
    }
    assert_eq!(v["provot_cap_hits"], 0);
    // a pass checks every constrained spring at least once (14,502 on this 50² cloth)
    let checks = v["provot_spring_checks_mean"].as_f64().unwrap();
    assert!(checks >= 14_502.0, "{v}");
    // a fix follows a round's check of a spring, on top of the first check of all of them
    let fixes = v["provot_fixes_mean"].as_f64().unwrap();
    assert!((0.0..=checks - 14_502.0).contains(&fixes), "{v}");
}

#[test]
fn set_overrides_apply_and_a_bad_set_exits_2_naming_the_field() {
    let out = clothlab(&[
        "run",
        "labs/pinned2.toml",
        "--steps",
        "3",
        "--set",
        "cloth.nx=10",
        "--set",
        "cloth.ny=12",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0));
    let v = json_of(&out);
    assert_eq!(
        (v["points"].as_u64(), v["steps"].as_u64()),
        (Some(120), Some(3))
    );

    let out = clothlab(&["run", "labs/pinned2.toml", "--set", "cloth.nope=1"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).trim_end(),
        "clothlab: --set cloth.nope=1: --set cloth.nope: unknown field; see labs/reference.toml \
         for every field"
    );
    let out = clothlab(&["run", "labs/pinned2.toml", "--set", "cloth.nx"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).trim_end(),
        "clothlab: --set cloth.nx: expected FIELD=VALUE"
    );
}

fn dump(dir: &Path, threads: &str) -> String {
    let path = dir.join(format!("pos{threads}.csv"));
    let out = clothlab(&[
        "run",
        "labs/self_collision.toml",
        "--set",
        "cloth.nx=72",
        "--set",
        "cloth.ny=72",
        // keep the default 0.02 m spacing, wider than self-collision's 2 · thickness
        "--set",
        "cloth.width=1.5",
        "--set",
        "cloth.height=1.5",
        "--steps",
        "40",
        "--threads",
        threads,
        "--dump-positions",
        path.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn dumps_have_one_line_per_point_and_match_on_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let one = dump(dir.path(), "1");
    let lines: Vec<&str> = one.lines().collect();
    assert_eq!(lines[0], "x,y,z");
    assert_eq!(lines.len() - 1, 72 * 72);
    assert!(lines[1..].iter().all(|l| l.split(',').count() == 3
        && l.split(',').all(|x| x.parse::<f64>().unwrap().is_finite())));
    assert_eq!(one, dump(dir.path(), "2"), "1 and 2 threads differ");
}

#[test]
fn bench_json_has_one_row_per_size_and_thread_count() {
    let out = clothlab(&[
        "bench",
        "labs/warp_bench.toml",
        "--sizes",
        "8,12",
        "--threads",
        "1,2",
        "--steps",
        "20",
        "--repeats",
        "1",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    // stderr is a pipe here, not a terminal: no progress line in it
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
    let rows = json_of(&out);
    let rows = rows.as_array().unwrap();
    let cases: Vec<(u64, u64)> = rows
        .iter()
        .map(|r| (r["size"].as_u64().unwrap(), r["threads"].as_u64().unwrap()))
        .collect();
    assert_eq!(cases, [(8, 1), (8, 2), (12, 1), (12, 2)]);
    for r in rows {
        assert!(r["lab"].as_str().unwrap().ends_with("warp_bench.toml"));
        assert!(r["steps_per_s"].as_f64().unwrap() > 0.0);
        assert!(r["ns_per_spring_step"].as_f64().unwrap() > 0.0);
        assert_eq!(r["steps"], 20);
        // warp_bench runs no Provot pass
        assert_eq!(r["provot_sweeps_mean"], 0.0);
        assert_eq!(r["provot_fixes_mean"], 0.0);
        // what it ran on, so two machines' tables can be told apart
        let m = &r["machine"];
        assert!(!m["cpu"].as_str().unwrap().is_empty(), "{m}");
        assert!(m["cores"].as_u64().unwrap() >= 1, "{m}");
        let unit = m["vector_unit"].as_str().unwrap();
        assert!(["AVX-512", "AVX2", "portable"].contains(&unit), "{m}");
    }
    assert_eq!(rows[2]["points"], 144);
    // the table names the machine above its header
    let out = clothlab(&[
        "bench",
        "labs/warp_bench.toml",
        "--sizes",
        "8",
        "--threads",
        "1",
        "--steps",
        "20",
        "--repeats",
        "1",
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let table = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = table.lines().collect();
    assert!(
        lines[0].starts_with("machine: ") && lines[0].contains("kernels on "),
        "{table}"
    );
    assert!(
        lines[1].starts_with("lab ") && lines[2].starts_with("warp_bench.toml"),
        "{table}"
    );
    // the header's short names are explained under the table
    assert!(
        lines[3].starts_with("steps/s: ")
            && table.contains("ns/sp·st: nanoseconds per spring per step"),
        "{table}"
    );
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
    // --set reaches every lab timed: one Provot sweep a step instead of sweeps to the bound
    // (by 200 steps the hanging cloth stretches past the limit, so the exact pass sweeps more)
    let sweeps = |sets: &[&str]| {
        let mut args = vec!["bench", "labs/pinned2.toml", "--threads", "1"];
        args.extend(["--steps", "200", "--repeats", "1", "--json"]);
        args.extend(sets);
        let out = clothlab(&args);
        assert_eq!(out.status.code(), Some(0), "{out:?}");
        json_of(&out)[0]["provot_sweeps_mean"].as_f64().unwrap()
    };
    let (exact, one) = (sweeps(&[]), sweeps(&["--set", "sim.provot_sweeps=1"]));
    assert!(
        exact > 1.0 && one <= 1.0,
        "exact bound {exact}, one sweep {one}"
    );
    let out = clothlab(&["bench", "--threads", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--threads 0: must be at least 1"));
}

#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_a_command_quietly_instead_of_panicking() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    // as `clothlab run ... | head -0`: the reader is gone before the summary is printed
    let mut child = Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args(["run", "labs/pinned2.toml", "--steps", "200"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the clothlab binary runs");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("clothlab ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "stderr: {stderr}");
    assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{out:?}");
}

#[test]
fn a_negative_number_gets_the_command_s_own_message_not_clap_s() {
    let cases: [(&[&str], &str); 3] = [
        (
            &["run", "labs/pinned2.toml", "--seconds", "-1"],
            "clothlab: --seconds -1: must be a number ≥ 0\n",
        ),
        (
            &["study", "labs/pinned2.toml", "--until", "-0.5"],
            "clothlab: --until -0.5: must be > 0\n",
        ),
        (
            &["tune", "labs/pinned2.toml", "--tolerance", "-1e-3"],
            "clothlab: --tolerance -0.001: must be > 0\n",
        ),
    ];
    for (args, message) in cases {
        let out = clothlab(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert_eq!(String::from_utf8_lossy(&out.stderr), message, "{args:?}");
    }
    // an integer option says what is wrong with the value, not that the argument is unknown
    let out = clothlab(&["run", "labs/pinned2.toml", "--steps", "-3"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("error: invalid value '-3' for '--steps <STEPS>'"),
        "{err}"
    );
}

/// `clothlab ARGS` with `CLOTHLAB_SIMD` set to `level`.
fn clothlab_at(level: &str, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args(args)
        .env("CLOTHLAB_SIMD", level)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn a_forced_vector_level_runs_reports_itself_and_gives_the_same_cloth() {
    use clothlab::sim::kernels::Level;
    let dir = tempfile::tempdir().unwrap();
    // a moving cloth with wind; a cloth in contact with itself and the ground
    for lab in ["labs/wind.toml", "labs/self_collision.toml"] {
        let run = |level: Level| {
            let csv = dir.path().join(format!("{}.csv", level.name()));
            let csv_arg = csv.to_str().unwrap();
            let args = ["run", lab, "--seconds", "0.1", "--dump-positions", csv_arg];
            let out = clothlab_at(level.name(), &args);
            assert_eq!(out.status.code(), Some(0), "{lab} {level:?}: {out:?}");
            std::fs::read_to_string(csv).unwrap()
        };
        let portable = run(Level::Portable);
        for level in [Level::Avx2, Level::Avx512]
            .into_iter()
            .filter(|l| l.supported())
        {
            let got = run(level);
            if level == Level::Avx2 {
                // the AVX2 kernels do the portable operations in the same order
                assert!(got == portable, "{lab}: AVX2 and portable differ");
                continue;
            }
            // AVX-512's inverse square root rounds differently: within 1e-9 m
            let coords =
                |l: &str| -> Vec<f64> { l.split(',').map(|v| v.parse().unwrap()).collect() };
            for (a, b) in got.lines().zip(portable.lines()).skip(1) {
                for (x, y) in coords(a).iter().zip(coords(b)) {
                    assert!((x - y).abs() < 1e-9, "{lab} {level:?}: {a} vs {b}");
                }
            }
        }
    }
    for level in Level::ALL.into_iter().filter(|l| l.supported()) {
        let args = [
            "bench",
            "labs/warp_bench.toml",
            "--sizes",
            "8",
            "--threads",
            "1",
            "--steps",
            "5",
            "--repeats",
            "1",
            "--json",
        ];
        let out = clothlab_at(level.name(), &args);
        let rows = json_of(&out);
        let unit = &rows[0]["machine"]["vector_unit"];
        assert_eq!(unit.as_str(), Some(level.label()), "{out:?}");
    }
}

#[test]
fn a_vector_level_the_cpu_lacks_or_an_unknown_one_is_refused_with_the_reason() {
    let out = clothlab_at("sse9", &["run", "labs/pinned2.toml", "--seconds", "0.01"]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "clothlab: CLOTHLAB_SIMD=\"sse9\" is not a vector level: use one of portable, avx2, avx512\n"
    );
    if clothlab::sim::kernels::Level::parse("avx512").is_err() {
        let out = clothlab_at("avx512", &["run", "labs/pinned2.toml", "--seconds", "0.01"]);
        assert_eq!(out.status.code(), Some(2), "{out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.starts_with(
                "clothlab: CLOTHLAB_SIMD=avx512: this CPU lacks AVX-512 (it has portable"
            ),
            "{err}"
        );
    }
}
