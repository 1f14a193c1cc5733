//! Parameter sweeps: every combination of `--vary FIELD=V1,V2,...` applied through `Lab::set`
//! (the file's own validation), simulated in parallel, rendered through one `Renderer` at a
//! moment, laid out as a captioned contact sheet, with one CSV row of statistics per combination.

pub mod sheet;

use rayon::prelude::*;

use crate::lab::Lab;
use crate::out::num::fmt_num;
use crate::out::progress::Progress;
use crate::sim::run::{simulate, Duration, Run};

/// One `--vary`: a field path and the values it takes, as written.
#[derive(Clone, Debug, PartialEq)]
pub struct Vary {
    pub field: String,
    pub values: Vec<String>,
}

/// Splits `FIELD=V1,V2,...`; commas inside `[...]` belong to a vector value.
pub fn parse_vary(s: &str) -> Result<Vary, String> {
    let (field, list) = s.split_once('=').ok_or_else(|| {
        format!("--vary {s}: expected FIELD=V1,V2,..., e.g. cloth.ks=100,5000,20000")
    })?;
    let mut values = Vec::new();
    let (mut depth, mut cur) = (0i32, String::new());
    for ch in list.chars() {
        match ch {
            '[' => depth += 1,
            ']' => depth -= 1,
            ',' if depth == 0 => {
                values.push(cur.trim().to_string());
                cur.clear();
                continue;
            }
            _ => {}
        }
        cur.push(ch);
    }
    values.push(cur.trim().to_string());
    if values.iter().any(String::is_empty) {
        return Err(format!("--vary {s}: an empty value; write FIELD=V1,V2,..."));
    }
    Ok(Vary {
        field: field.trim().to_string(),
        values,
    })
}

/// One combination: the (field, value) pairs and the lab they make.
#[derive(Clone, Debug)]
pub struct Combination {
    pub settings: Vec<(String, String)>,
    pub lab: Lab,
    /// fields given a single value: the same in every panel, so left out of captions
    pub constant: Vec<bool>,
}

impl Combination {
    /// `ks=100 density=15`: the last part of each varying field's path, for captions.
    pub fn caption(&self) -> String {
        self.settings
            .iter()
            .zip(&self.constant)
            .filter(|(_, &constant)| !constant)
            .map(|((f, v), _)| format!("{}={v}", f.rsplit('.').next().unwrap_or(f)))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// Every combination, the last `--vary` fastest; each value validated by `Lab::set`.
pub fn combinations(base: &Lab, varies: &[Vary]) -> Result<Vec<Combination>, String> {
    let constant: Vec<bool> = varies.iter().map(|v| v.values.len() == 1).collect();
    let mut out = vec![Combination {
        settings: Vec::new(),
        lab: base.clone(),
        constant: constant.clone(),
    }];
    for v in varies {
        let mut next = Vec::with_capacity(out.len() * v.values.len());
        for c in &out {
            for value in &v.values {
                let mut lab = c.lab.clone();
                lab.set(&v.field, value)
                    .map_err(|e| format!("--vary {}={value}: {e}", v.field))?;
                let mut settings = c.settings.clone();
                settings.push((v.field.clone(), value.clone()));
                next.push(Combination {
                    settings,
                    lab,
                    constant: constant.clone(),
                });
            }
        }
        out = next;
    }
    Ok(out)
}

/// Statistics columns of the CSV, after one column per varied field.
pub const CSV_STATS: &[&str] = &[
    "steps",
    "sim_time_s",
    "max_strain",
    "kinetic_energy",
    "potential_energy",
    "max_speed",
    "min_y",
    "spring_breaks",
    "pinned_drift",
    "self_collision_pairs_peak",
];

/// Runs every combination to `at` seconds, in parallel (each run is deterministic on its own),
/// ticking `progress` as each ends.
pub fn run_all(combos: &[Combination], at: f64, progress: &Progress) -> Vec<Run> {
    combos
        .par_iter()
        .map(|c| {
            let run = simulate(&c.lab, Duration::Seconds(at));
            progress.tick();
            run
        })
        .collect()
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The CSV: a header, then one row per combination. The `diverged` column is `false`, or where
/// and why the run diverged; a non-finite number is written as an empty cell (never NaN).
pub fn csv(varies: &[Vary], combos: &[Combination], runs: &[Run]) -> String {
    let mut out: Vec<String> = varies.iter().map(|v| csv_field(&v.field)).collect();
    out.push("diverged".into());
    out.extend(CSV_STATS.iter().map(|s| s.to_string()));
    let mut text = out.join(",") + "\n";
    for (c, r) in combos.iter().zip(runs) {
        let mut row: Vec<String> = c.settings.iter().map(|(_, v)| csv_field(v)).collect();
        row.push(match &r.stats.diverged {
            Some(d) => csv_field(&format!(
                "step {} ({} s): {}",
                d.step,
                fmt_num(d.time_s),
                d.reason
            )),
            None => "false".into(),
        });
        let json = crate::out::record::run_json(&c.lab, &r.stats, 1);
        for s in CSV_STATS {
            row.push(match json.get(*s).and_then(|v| v.as_f64()) {
                Some(x) if x.is_finite() => format!("{x}"),
                _ => String::new(),
            });
        }
        text += &(row.join(",") + "\n");
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vary_lists_split_on_top_level_commas() {
        assert_eq!(
            parse_vary("cloth.ks=100,5000, 20000").unwrap(),
            Vary {
                field: "cloth.ks".into(),
                values: vec!["100".into(), "5000".into(), "20000".into()]
            }
        );
        assert_eq!(
            parse_vary("sphere.origin=[0.5,0.2,0.5],[0.5,0.4,0.5]")
                .unwrap()
                .values,
            ["[0.5,0.2,0.5]", "[0.5,0.4,0.5]"]
        );
        assert!(parse_vary("cloth.ks")
            .unwrap_err()
            .contains("expected FIELD=V1,V2"));
        assert!(parse_vary("cloth.ks=1,,2")
            .unwrap_err()
            .contains("an empty value"));
    }

    #[test]
    fn combinations_go_through_lab_set_validation() {
        let lab = Lab::default();
        let v = [
            parse_vary("cloth.ks=100,5000").unwrap(),
            parse_vary("cloth.damping=0,0.8").unwrap(),
        ];
        let combos = combinations(&lab, &v).unwrap();
        assert_eq!(combos.len(), 4);
        assert_eq!(combos[1].caption(), "ks=100 damping=0.8");
        // a single-valued --vary acts as a setting and stays out of captions
        let one = [
            parse_vary("cloth.orientation=horizontal").unwrap(),
            v[1].clone(),
        ];
        let set = combinations(&lab, &one).unwrap();
        assert_eq!(set[0].caption(), "damping=0");
        assert_eq!(
            set[0].lab.cloth.orientation,
            crate::lab::Orientation::Horizontal
        );
        assert_eq!(
            (combos[2].lab.cloth.ks, combos[2].lab.cloth.damping),
            (5000.0, 0.0)
        );
        let e = combinations(&lab, &[parse_vary("cloth.ks=100,-1").unwrap()]).unwrap_err();
        assert!(e.starts_with("--vary cloth.ks=-1: "), "{e}");
        let e = combinations(&lab, &[parse_vary("cloth.kss=1").unwrap()]).unwrap_err();
        assert!(e.contains("did you mean `cloth.ks`"), "{e}");
    }
}
