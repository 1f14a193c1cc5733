//! Scripted checks: the `[[check]]` expectations of a lab, parsed ([`expr`]), run in one headless
//! simulation per lab and judged at their times ([`run`]), reported as lines, JSON or JUnit XML.

pub mod expr;
pub mod fuzz;
pub mod junit;
pub mod run;
pub mod stability;

use serde_json::Value;

use crate::lab::{Lab, LabError};
use crate::sim::{Cloth, Collider, Stats};
pub use expr::{Expectation, Op, Stat};

/// Statistics computed here from the cloth and its colliders, on top of the `Stats` keys.
pub const DERIVED_STATS: &[&str] = &["points_inside"];

/// How deep a point must be inside a collider to count in `points_inside`, metres: resting
/// contacts sit on the surface (the plane keeps 0.0001 m off it), so a hair inside is not a failure.
pub const INSIDE_TOLERANCE: f64 = 1e-3;

/// A point is "at rest" speed-wise below this RMS speed, m/s; see [`rest_threshold`].
pub const REST_SPEED: f64 = 0.01;

/// The cloth must stay below the rest threshold this long, seconds, for "rest" to count (a swing's
/// turning point is not rest).
pub const REST_WINDOW: f64 = 0.1;

/// The default kinetic energy below which a lab's cloth is at rest: ½ · total mass · REST_SPEED², J.
pub fn rest_threshold(lab: &Lab) -> f64 {
    0.5 * lab.point_mass() * (lab.cloth.nx * lab.cloth.ny) as f64 * REST_SPEED * REST_SPEED
}

/// A check of a lab, parsed.
#[derive(Clone, Debug, PartialEq)]
pub struct ParsedCheck {
    /// position among the lab's `[[check]]` tables
    pub index: usize,
    /// seconds, or None for "rest"
    pub at: Option<f64>,
    pub expect: Expectation,
    /// the expectation as written
    pub text: String,
}

/// Every statistic path an expectation may name: the numeric leaves of `clothlab run --json`
/// (nested objects by `.`, arrays by `[k]`) and [`DERIVED_STATS`].
pub fn known_stats() -> Vec<String> {
    let mut out = Vec::new();
    let json = crate::out::record::run_json(&Lab::default(), &Stats::default(), 1);
    flatten("", &json, &mut out);
    out.extend(DERIVED_STATS.iter().map(|s| s.to_string()));
    out
}

fn flatten(prefix: &str, v: &Value, out: &mut Vec<String>) {
    match v {
        Value::Number(_) => out.push(prefix.to_string()),
        Value::Object(map) => {
            for (k, v) in map {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&p, v, out);
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                flatten(&format!("{prefix}[{i}]"), v, out);
            }
        }
        _ => {}
    }
}

/// The value at a statistic path (`stage.forces`, `spring_breaks_by_kind[0]`) of a JSON record.
pub fn lookup(record: &Value, path: &str) -> Option<f64> {
    let mut v = record;
    for part in path.split('.') {
        let (name, indices) = match part.find('[') {
            Some(b) => (&part[..b], &part[b..]),
            None => (part, ""),
        };
        v = v.get(name)?;
        for idx in indices.split('[').skip(1) {
            let k: usize = idx.strip_suffix(']')?.parse().ok()?;
            v = v.get(k)?;
        }
    }
    v.as_f64()
}

/// Parses every `[[check]]` of `lab`. Errors name the lab file, the line and column inside the
/// `expect` string where the problem is, and `check[i].expect`.
pub fn parse_checks(lab: &Lab) -> Result<Vec<ParsedCheck>, LabError> {
    let known = known_stats();
    let file = lab
        .source
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "<lab>".to_string());
    let text = lab
        .source
        .as_ref()
        .and_then(|p| std::fs::read_to_string(p).ok());
    lab.checks
        .iter()
        .enumerate()
        .map(|(index, c)| {
            let expect =
                expr::parse(&c.expect, &known, [lab.cloth.nx, lab.cloth.ny]).map_err(|e| {
                    let (line, column) = text
                        .as_deref()
                        .and_then(|t| locate_in_expect(t, index, &c.expect, e.offset))
                        .unwrap_or((0, 0));
                    LabError {
                        file: file.clone(),
                        line,
                        column,
                        field: format!("check[{index}].expect"),
                        message: e.message,
                    }
                })?;
            Ok(ParsedCheck {
                index,
                at: c.at,
                expect,
                text: c.expect.clone(),
            })
        })
        .collect()
}

/// 1-based line and column (in characters) of byte `offset` of check `index`'s `expect` string in
/// the lab text. The lab parser keeps no spans for checks, so the TOML is read again here; when the
/// string holds escapes (its source differs from its value) the position is the string's start.
pub fn locate_in_expect(
    toml_text: &str,
    index: usize,
    expect: &str,
    offset: usize,
) -> Option<(usize, usize)> {
    let doc = toml_edit::Document::parse(toml_text).ok()?;
    let table = doc.get("check")?.as_array_of_tables()?.get(index)?;
    let span = table.get("expect")?.span()?;
    let raw = toml_text.get(span.clone())?;
    let quote = if raw.starts_with("\"\"\"") || raw.starts_with("'''") {
        3
    } else {
        1
    };
    let inner = raw.get(quote..raw.len().saturating_sub(quote));
    let at = if inner == Some(expect) {
        span.start + quote + offset.min(expect.len())
    } else {
        span.start
    };
    Some(position(toml_text, at))
}

fn position(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().unwrap_or("").chars().count() + 1;
    (line, column)
}

/// Number of cloth points deeper than [`INSIDE_TOLERANCE`] inside any collider.
pub fn points_inside(cloth: &Cloth, colliders: &[Collider]) -> usize {
    let t = INSIDE_TOLERANCE;
    cloth
        .pos
        .iter()
        .filter(|&&p| colliders.iter().any(|c| c.shape().penetration(p) > t))
        .count()
}

/// The record expectations read: what `clothlab run --json` prints plus the derived statistics.
pub fn record(lab: &Lab, stats: &Stats, cloth: &Cloth, colliders: &[Collider]) -> Value {
    let mut v = crate::out::record::run_json(lab, stats, rayon::current_num_threads());
    if let Value::Object(map) = &mut v {
        map.insert(
            "points_inside".into(),
            points_inside(cloth, colliders).into(),
        );
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn known_stats_are_the_numeric_json_keys_of_stats() {
        let k = known_stats();
        for name in [
            "max_strain",
            "spring_breaks",
            "kinetic_energy",
            "stage_times_s.forces",
            "spring_breaks_by_kind.bending",
            "dt_s",
            "points_inside",
            "min_y",
        ] {
            assert!(k.iter().any(|s| s == name), "{name} missing from {k:?}");
        }
        // not numbers: never comparable
        assert!(!k.iter().any(|s| s == "diverged" || s == "last_break"));
    }

    #[test]
    fn lookup_follows_dots_and_indices() {
        let v = serde_json::json!({"a": 1.5, "stage": {"forces": 2}, "k": [0, 7, 9]});
        assert_eq!(lookup(&v, "a"), Some(1.5));
        assert_eq!(lookup(&v, "stage.forces"), Some(2.0));
        assert_eq!(lookup(&v, "k[1]"), Some(7.0));
        assert_eq!(lookup(&v, "k[3]"), None);
        assert_eq!(lookup(&v, "b"), None);
    }

    #[test]
    fn parse_errors_point_into_the_expect_string() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.toml");
        let text = "[cloth]\nnx = 10\nny = 10\n\n[[check]]\nat = 1.0\nexpect = \"max_strain < 0.1\"\n\n[[check]]\nexpect = \"spring_breaks =< 2\"\n";
        std::fs::write(&path, text).unwrap();
        let lab = crate::lab::load(&path).unwrap();
        let e = parse_checks(&lab).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "{}:10:25: check[1].expect: `=` is not a comparison; write `==`",
                path.display()
            )
        );
    }

    #[test]
    fn points_inside_counts_only_points_deeper_than_the_tolerance() {
        let mut lab = Lab::default();
        lab.cloth.nx = 2;
        lab.cloth.ny = 2;
        lab.cloth.pinned.clear();
        let mut cloth = crate::sim::build::build_cloth(&lab);
        cloth.pos = vec![
            DVec3::new(0.0, 0.0, 0.0),       // on the plane and at the box's face
            DVec3::new(0.0, -0.01, 0.0),     // under the plane
            DVec3::new(5.0, 0.5, 0.0),       // inside the box
            DVec3::new(5.0, 0.5 + 0.6, 0.0), // above the box
        ];
        let colliders = [
            crate::lab::Plane {
                point: [0.0; 3],
                normal: [0.0, 1.0, 0.0],
                friction: 0.5,
            }
            .into(),
            crate::lab::OrientedBox {
                center: [5.0, 0.5, 0.0],
                half_extents: [0.5; 3],
                rotation: [0.0; 3],
                friction: 0.5,
            }
            .into(),
        ];
        assert_eq!(points_inside(&cloth, &colliders), 2);
    }
}
