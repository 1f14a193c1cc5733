//! Write-back for the TUI editor: edits change only their values; every comment, key order and
//! blank line elsewhere stays byte-identical, and the file is saved atomically.

use clothlab::lab::{self, edit, Sphere};

const COMMENTED: &str = r#"# A heavily commented lab: every line below that is a comment must survive edits.
#
# cloth -----------------------------------------------------------------
[cloth]                       # the grid
orientation = "horizontal"    # lies flat at y = 1
ks    = 5000.0                # N/m   (aligned on purpose)
# damping is in percent
damping = 0.2
pinned = [
    [0, 0],     # corner
    [49, 0],    # corner
]

# sim -------------------------------------------------------------------
[sim]
fps = 90.0 # frames
  # an indented comment
steps_per_frame = 30

# objects ---------------------------------------------------------------
[[sphere]]   # first
radius = 0.2

[[sphere]]   # second
radius = 0.1 # small
# trailing comment at the end of the file
"#;

fn comments(text: &str) -> Vec<&str> {
    text.lines().filter(|l| l.contains('#')).collect()
}

#[test]
fn edits_keep_every_comment_line_byte_identical() {
    let edits = [
        ("cloth.damping", "0.5"),
        ("sim.steps_per_frame", "60"),
        ("sphere[1].friction", "0.9"),
        ("wind.enabled", "true"),
    ]
    .map(|(p, v)| (p.to_string(), v.to_string()));
    let out = edit::apply_edits(COMMENTED, "lab.toml", &edits).unwrap();
    // every comment line untouched, none lost, in order
    let before = comments(COMMENTED);
    let after: Vec<&str> = comments(&out)
        .into_iter()
        .filter(|l| before.contains(l))
        .collect();
    assert_eq!(after, before, "{out}");
    let lab = lab::parse_toml(&out, "lab.toml").unwrap();
    assert_eq!(lab.cloth.damping, 0.5);
    assert_eq!(lab.sim.steps_per_frame, 60);
    assert_eq!(lab.shapes::<Sphere>()[1].friction, 0.9);
    assert_eq!(lab.shapes::<Sphere>()[0].friction, 0.3);
    assert!(lab.wind.enabled);
    // lines not edited are byte-identical, in the same order
    let edited = ["damping = 0.2", "steps_per_frame = 30"];
    let kept: Vec<&str> = COMMENTED.lines().filter(|l| !edited.contains(l)).collect();
    let out_lines: Vec<&str> = out.lines().collect();
    let mut at = 0;
    for line in kept {
        let found = out_lines[at..].iter().position(|l| *l == line);
        at += found.unwrap_or_else(|| panic!("lost line {line:?}:\n{out}")) + 1;
    }
}

#[test]
fn an_edited_value_keeps_its_alignment_and_comment() {
    let edits = [("cloth.ks".to_string(), "6000.0".to_string())];
    let out = edit::apply_edits(COMMENTED, "lab.toml", &edits).unwrap();
    assert_eq!(out, COMMENTED.replace("ks    = 5000.0", "ks    = 6000.0"));
}

#[test]
fn an_invalid_edit_is_refused() {
    let edits = [("cloth.nx".to_string(), "10".to_string())];
    let e = edit::apply_edits(COMMENTED, "lab.toml", &edits).unwrap_err();
    assert_eq!(
        e.to_string(),
        "lab.toml:11:5: cloth.pinned: pin [49, 0] is outside the 10 × 50 grid (i in 0..=9, j in 0..=49)"
    );
}

#[test]
fn save_writes_the_whole_text_atomically() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lab.toml");
    std::fs::write(&path, "old").unwrap();
    edit::save(&path, COMMENTED).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), COMMENTED);
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["lab.toml"], "no temp file left behind");
    assert_eq!(lab::load(&path).unwrap().shapes::<Sphere>().len(), 2);
}
