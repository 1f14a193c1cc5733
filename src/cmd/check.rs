//! `clothlab check`: runs every lab's `[[check]]`s headless (labs in parallel, each lab's own run
//! deterministic) and prints one verdict line per check; optional JSON and JUnit XML.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::check::{self, junit, run::Outcome, run::RunSummary};
use crate::lab;
use crate::out::atomic::write_atomic;
use crate::out::num::fmt_num;
use crate::out::progress::Progress;

/// Arguments of `clothlab check`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Lab files or folders of labs (every .toml and .json in a folder, reference.toml excepted)
    #[arg(required = true)]
    pub labs: Vec<PathBuf>,
    /// Print the verdicts as JSON instead of lines
    #[arg(long)]
    pub json: bool,
    /// Also write a JUnit XML report to FILE
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
}

/// One lab's verdicts, or why it could not be checked.
#[derive(Debug, Serialize)]
pub struct LabReport {
    pub lab: String,
    pub outcomes: Vec<Outcome>,
    pub run: Option<RunSummary>,
    pub error: Option<String>,
    pub wall_time_s: f64,
}

/// The labs named by the arguments, folders expanded in name order.
pub fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, super::CmdError> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| super::CmdError(format!("{}: cannot read folder: {e}", p.display())))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    let ext = f.extension().and_then(|e| e.to_str()).unwrap_or("");
                    (ext == "toml" || ext == "json")
                        && f.file_name().is_some_and(|n| n != "reference.toml")
                })
                .collect();
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// Checks one lab file.
pub fn check_lab(path: &Path) -> LabReport {
    let start = Instant::now();
    let name = path.display().to_string();
    let result = lab::load(path).map_err(|e| e.to_string()).and_then(|lab| {
        let checks = check::parse_checks(&lab).map_err(|e| e.to_string())?;
        check::run::run_checks(&lab, &checks)
    });
    let wall_time_s = start.elapsed().as_secs_f64();
    match result {
        Ok((outcomes, run)) => LabReport {
            lab: name,
            outcomes,
            run: Some(run),
            error: None,
            wall_time_s,
        },
        Err(e) => LabReport {
            lab: name,
            outcomes: Vec::new(),
            run: None,
            error: Some(e),
            wall_time_s,
        },
    }
}

/// The verdict line of one check.
pub fn line(lab: &str, o: &Outcome) -> String {
    format!(
        "{} {lab} check[{}] at {}: {}: measured {}, bound {}",
        if o.pass { "PASS" } else { "FAIL" },
        o.index,
        o.when,
        o.expect,
        o.measured,
        o.bound
    )
}

/// The divergence note printed under a lab's verdicts: an expected one says so, an unexpected
/// one names its likely cause.
pub fn divergence_note(lab: &str, run: &RunSummary) -> Option<String> {
    let d = run.diverged.as_ref()?;
    let at = format!("step {} ({} s)", d.step, fmt_num(d.time_s));
    Some(if run.divergence_expected {
        format!(
            "     {lab}: diverged at {at} as its check expects: {}",
            d.reason
        )
    } else {
        let cause = run.likely_cause.as_deref().unwrap_or("unknown");
        format!(
            "---- {lab}: diverged at {at}: {}; likely cause: {cause}",
            d.reason
        )
    })
}

/// The closing line: `12 labs, 57 checks: 56 passed, 1 failed, 0 errors` (errors: labs that
/// could not be checked).
pub fn tally(reports: &[LabReport]) -> String {
    let labs = reports.len();
    let checks: usize = reports.iter().map(|r| r.outcomes.len()).sum();
    let passed: usize = reports
        .iter()
        .map(|r| r.outcomes.iter().filter(|o| o.pass).count())
        .sum();
    let errors = reports.iter().filter(|r| r.error.is_some()).count();
    let plural =
        |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    format!(
        "{}, {}: {passed} passed, {} failed, {}",
        plural(labs, "lab", "labs"),
        plural(checks, "check", "checks"),
        checks - passed,
        plural(errors, "error", "errors"),
    )
}

pub fn main(args: Args) -> super::CmdResult {
    let paths = expand(&args.labs)?;
    let progress = Progress::new("check", paths.len() as u64);
    let reports: Vec<LabReport> = paths
        .par_iter()
        .map(|p| {
            progress.set_message(p.display().to_string());
            let r = check_lab(p);
            progress.tick();
            r
        })
        .collect();
    progress.finish();

    if args.json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else {
        for r in &reports {
            if let Some(e) = &r.error {
                eprintln!("clothlab: {e}");
            }
            if r.outcomes.is_empty() && r.error.is_none() {
                println!("---- {}: no checks", r.lab);
            }
            for o in &r.outcomes {
                println!("{}", line(&r.lab, o));
            }
            if let Some(note) = r.run.as_ref().and_then(|run| divergence_note(&r.lab, run)) {
                println!("{note}");
            }
        }
        println!("{}", tally(&reports));
    }
    if let Some(file) = &args.junit {
        let suites: Vec<junit::Suite> = reports
            .iter()
            .map(|r| junit::Suite {
                name: &r.lab,
                cases: &r.outcomes,
                error: r.error.as_deref(),
                time_s: r.wall_time_s,
            })
            .collect();
        write_atomic(file, junit::to_xml(&suites).as_bytes())
            .map_err(|e| super::CmdError(format!("{}: cannot write: {e}", file.display())))?;
    }

    let failed = reports.iter().any(|r| r.outcomes.iter().any(|o| !o.pass));
    Ok(if reports.iter().any(|r| r.error.is_some()) {
        super::exit::ERROR
    } else if failed {
        super::exit::CHECK_FAILED
    } else {
        super::exit::OK
    })
}
