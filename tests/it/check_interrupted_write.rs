//! Killing clothlab while it writes leaves the old file intact: whenever the kill lands, the sheet
//! is either the old bytes or a complete new PNG, never a torn one (`out::atomic::write_atomic`).

use std::process::Command;
use std::time::Duration;

#[test]
fn a_killed_sweep_leaves_the_old_sheet_or_a_whole_new_one() {
    let dir = tempfile::tempdir().unwrap();
    let lab = dir.path().join("tiny.toml");
    std::fs::write(&lab, "[cloth]\nnx = 4\nny = 4\n").unwrap();
    let sheet = dir.path().join("sheet.png");
    let xdg = dir.path().join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let old = b"the previous sheet".to_vec();
    let mut saw_new = false;
    // kills at several moments, so some land during the big PNG's encoding and writing
    for delay_ms in [50, 200, 400, 700, 1000, 1500, 2500, 60_000] {
        std::fs::write(&sheet, &old).unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_clothlab"))
            .env("XDG_RUNTIME_DIR", &xdg)
            .arg("sweep")
            .arg(&lab)
            .args([
                "--vary",
                "cloth.ks=100,200",
                "--at",
                "0.01",
                "--size",
                "1200x1200",
                "--png",
            ])
            .arg(&sheet)
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let step = Duration::from_millis(10);
        let mut waited = 0;
        let finished = loop {
            if child.try_wait().unwrap().is_some() {
                break true;
            }
            if waited >= delay_ms {
                break false;
            }
            std::thread::sleep(step);
            waited += 10;
        };
        if !finished {
            child.kill().unwrap();
        }
        child.wait().unwrap();
        let now = std::fs::read(&sheet).unwrap();
        if now != old {
            let img = image::load_from_memory(&now).expect("a changed sheet is a whole PNG");
            assert_eq!((img.width(), img.height()), (2400, 1200 + 24));
            saw_new = true;
        }
        if finished {
            break;
        }
    }
    // the last try waits for the end, so the new sheet must have landed at least once
    assert!(saw_new);
}
