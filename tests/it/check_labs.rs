//! `clothlab check` through the real binary: the shipped labs' checks pass, a false check fails
//! with its exact line, a bad expectation is a lab error, and the JUnit report is well-formed XML.

use std::process::Command;

fn clothlab() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_clothlab"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn every_shipped_lab_passes_its_checks() {
    let dir = tempfile::tempdir().unwrap();
    let junit = dir.path().join("labs.xml");
    let out = clothlab()
        .args(["check", "labs/", "--junit"])
        .arg(&junit)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "stdout:\n{stdout}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // every lab but reference.toml states its intent in checks
    for lab in std::fs::read_dir("labs").unwrap() {
        let name = lab.unwrap().path().display().to_string();
        if !name.ends_with("reference.toml") {
            assert!(
                stdout.contains(&format!("PASS {name} check[0]")),
                "{name} has no passing check:\n{stdout}"
            );
        }
    }
    assert!(!stdout.contains("FAIL"));
    // stiff.toml diverges on purpose: its note reads as expected, not as a failure
    let stiff: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains("labs/stiff.toml") && !l.starts_with("PASS "))
        .collect();
    assert_eq!(stiff.len(), 1, "{stdout}");
    assert!(
        stiff[0].starts_with("     labs/stiff.toml: diverged at step ")
            && stiff[0].contains(" as its check expects: "),
        "{}",
        stiff[0]
    );
    assert!(!stdout.contains("----"), "{stdout}");
    // no progress line when stderr is not a terminal
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");

    // the JUnit report: one suite per lab, one case per check, no failures
    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "testsuites");
    let suites: Vec<_> = root
        .children()
        .filter(|n| n.has_tag_name("testsuite"))
        .collect();
    // every shipped lab but reference.toml, which has no checks
    let with_checks = std::fs::read_dir("labs")
        .unwrap()
        .filter(|e| {
            let name = e.as_ref().unwrap().file_name();
            let name = name.to_string_lossy();
            name.ends_with(".toml") && name != "reference.toml"
        })
        .count();
    assert_eq!(suites.len(), with_checks);
    let cases: usize = suites
        .iter()
        .map(|s| s.children().filter(|n| n.has_tag_name("testcase")).count())
        .sum();
    assert_eq!(root.attribute("tests"), Some(cases.to_string().as_str()));
    assert_eq!(root.attribute("failures"), Some("0"));
    assert_eq!(
        stdout.lines().filter(|l| l.starts_with("PASS ")).count(),
        cases
    );
    // the closing tally
    assert_eq!(
        stdout.lines().last().unwrap(),
        format!("{with_checks} labs, {cases} checks: {cases} passed, 0 failed, 0 errors")
    );
}

#[test]
fn a_false_check_exits_1_with_its_line_and_a_junit_failure() {
    let dir = tempfile::tempdir().unwrap();
    let junit = dir.path().join("false.xml");
    let out = clothlab()
        .args(["check", "tests/false_checks/false_strain.toml", "--junit"])
        .arg(&junit)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        lines,
        [
            "PASS tests/false_checks/false_strain.toml check[0] at 0.1 s: spring_breaks == 0: measured 0, bound == 0",
            "FAIL tests/false_checks/false_strain.toml check[1] at 0.1 s: point[0,7].y < 0.5: measured 1, bound < 0.5",
            "1 lab, 2 checks: 1 passed, 1 failed, 0 errors",
        ]
    );

    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let suite = doc
        .descendants()
        .find(|n| n.has_tag_name("testsuite"))
        .unwrap();
    assert_eq!(
        suite.attribute("name"),
        Some("tests/false_checks/false_strain.toml")
    );
    assert_eq!(suite.attribute("tests"), Some("2"));
    assert_eq!(suite.attribute("failures"), Some("1"));
    let cases: Vec<_> = suite
        .children()
        .filter(|n| n.has_tag_name("testcase"))
        .collect();
    assert_eq!(cases.len(), 2);
    assert!(cases[0].children().all(|n| !n.has_tag_name("failure")));
    let failure = cases[1]
        .children()
        .find(|n| n.has_tag_name("failure"))
        .unwrap();
    assert_eq!(
        cases[1].attribute("name"),
        Some("check[1] at 0.1 s: point[0,7].y < 0.5")
    );
    assert_eq!(
        failure.attribute("message"),
        Some("measured 1, bound < 0.5")
    );
}

#[test]
fn a_bad_expectation_exits_2_naming_file_line_column_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let junit = dir.path().join("bad.xml");
    let out = clothlab()
        .args(["check", "tests/false_checks/bad_expect.toml", "--junit"])
        .arg(&junit)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "clothlab: tests/false_checks/bad_expect.toml:8:22: check[0].expect: `=` is not a comparison; write `==`\n"
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        "1 lab, 0 checks: 0 passed, 0 failed, 1 error\n"
    );
    // the report still says what went wrong, as an <error>
    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let error = doc.descendants().find(|n| n.has_tag_name("error")).unwrap();
    assert!(error
        .attribute("message")
        .unwrap()
        .contains("8:22: check[0].expect"));
}

#[test]
fn json_output_carries_every_verdict() {
    let out = clothlab()
        .args(["check", "tests/false_checks/false_strain.toml", "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    // stdout is the JSON alone (no tally), stderr holds no progress line
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
    let outcomes = v[0]["outcomes"].as_array().unwrap();
    assert_eq!(outcomes.len(), 2);
    assert_eq!(outcomes[1]["pass"], false);
    assert_eq!(outcomes[1]["measured"], "1");
    assert_eq!(v[0]["run"]["diverged"], serde_json::Value::Null);
}
