//! `clothlab sweep` through the real binary: a 3 × 3 sweep gives a 9-panel sheet of the right size
//! whose panels differ and whose captions are the combinations, and a CSV of 9 rows.

use std::process::Command;

use clothlab::sweep::sheet::{caption_px, caption_strip, CAPTION_HEIGHT};

const LAB: &str =
    "[cloth]\nnx = 10\nny = 10\norientation = \"vertical\"\npinned = [[0, 9], [9, 9]]\n\n\
                   [view]\nshader = \"normal\"\n";

#[test]
fn a_3_by_3_sweep_makes_nine_captioned_panels_and_nine_csv_rows() {
    let dir = tempfile::tempdir().unwrap();
    let lab = dir.path().join("small.toml");
    std::fs::write(&lab, LAB).unwrap();
    let (png, csv) = (dir.path().join("sheet.png"), dir.path().join("sheet.csv"));
    let xdg = dir.path().join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .env("XDG_RUNTIME_DIR", &xdg)
        .arg("sweep")
        .arg(&lab)
        .args([
            "--vary",
            "cloth.ks=100,5000,20000",
            "--vary",
            "cloth.density=1,15,100",
        ])
        .args(["--at", "0.2", "--size", "96x64", "--png"])
        .arg(&png)
        .arg("--csv")
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let sheet = image::open(&png).unwrap().to_rgba8();
    let (w, h) = (96, 64);
    assert_eq!(sheet.dimensions(), (3 * w, 3 * (h + CAPTION_HEIGHT)));
    let panel = |k: u32| {
        image::imageops::crop_imm(&sheet, (k % 3) * w, (k / 3) * (h + CAPTION_HEIGHT), w, h)
            .to_image()
    };
    let panels: Vec<_> = (0..9).map(panel).collect();
    for a in 0..9 {
        for b in a + 1..9 {
            assert_ne!(panels[a], panels[b], "panels {a} and {b} are identical");
        }
    }
    // captions: row = ks, column = density (the last --vary)
    let ks = ["100", "5000", "20000"];
    let density = ["1", "15", "100"];
    let texts: Vec<String> = (0..9)
        .map(|k| format!("ks={} density={}", ks[k / 3], density[k % 3]))
        .collect();
    // Every caption of the sheet at the one size that fits the longest.
    let px = caption_px(texts.iter().map(String::as_str), w);
    for k in 0..9u32 {
        let text = format!(
            "ks={} density={}",
            ks[(k / 3) as usize],
            density[(k % 3) as usize]
        );
        let strip = image::imageops::crop_imm(
            &sheet,
            (k % 3) * w,
            (k / 3) * (h + CAPTION_HEIGHT) + h,
            w,
            CAPTION_HEIGHT,
        )
        .to_image();
        assert_eq!(
            strip,
            caption_strip(&text, w, px, false),
            "caption of panel {k}: {text}"
        );
    }

    let csv = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 1 + 9);
    assert!(rows[0].starts_with("cloth.ks,cloth.density,diverged,steps,sim_time_s,max_strain"));
    // a calm run says so: `false`, not an empty cell
    assert!(rows[1].starts_with("100,1,false,540,"), "{}", rows[1]);
    assert!(rows[9].starts_with("20000,100,false,540,"), "{}", rows[9]);
    assert!(!csv.to_lowercase().contains("nan"));
    // stderr is not a terminal here: no progress line, no output at all from a calm sweep
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
}

#[test]
fn sweep_values_are_validated_like_the_file() {
    let out = Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args([
            "sweep",
            "labs/pinned2.toml",
            "--vary",
            "cloth.ks=100,-5",
            "--png",
        ])
        .arg(std::env::temp_dir().join("never-written.png"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.starts_with("clothlab: --vary cloth.ks=-5: "), "{err}");
    assert!(err.contains("> 0"), "{err}");
}

#[test]
fn a_sheet_over_the_pixel_limit_is_refused_with_how_to_raise_it() {
    let out = Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args([
            "sweep",
            "labs/pinned2.toml",
            "--vary",
            "cloth.ks=100,5000",
            "--size",
            "1000x1000",
        ])
        .args(["--png", "/nonexistent/never.png"])
        .env("CLOTHLAB_MAX_PIXELS", "100000")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "clothlab: the contact sheet would be 2000 × 1024 = 2048000 pixels (2 panels of 1000x1000), \
         over the limit of 100000; raise it with CLOTHLAB_MAX_PIXELS=2048000\n"
    );
}
