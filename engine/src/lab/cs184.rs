//! CS184 ClothSim JSON scenes (PHYSICS.md, "Defaults of the course's scenes"): read as the course
//! runs them (Verlet at 90 × 30 steps, self-collision at the cloth's thickness, Provot on), by
//! turning them into the equivalent TOML lab, which `clothlab convert` prints.

use serde::Deserialize;
use toml_edit::{value, Array, ArrayOfTables, DocumentMut, Item, Table, Value};

use super::LabError;

/// The course's `orientation`: 0 horizontal, 1 vertical.
#[derive(Debug)]
struct Orientation(&'static str);

impl<'de> Deserialize<'de> for Orientation {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match i64::deserialize(d)? {
            0 => Ok(Orientation("horizontal")),
            1 => Ok(Orientation("vertical")),
            n => Err(serde::de::Error::custom(format!(
                "orientation must be 0 (horizontal) or 1 (vertical), got {n}"
            ))),
        }
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct Scene {
    cloth: Cloth,
    sphere: Option<Sphere>,
    plane: Option<Plane>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct Cloth {
    width: f64,
    height: f64,
    num_width_points: usize,
    num_height_points: usize,
    thickness: f64,
    orientation: Orientation,
    pinned: Option<Vec<[usize; 2]>>,
    enable_structural: bool,
    enable_shearing: bool,
    enable_bending: bool,
    /// percent
    damping: f64,
    /// kg/m² (ten times the UI's g/cm²)
    density: f64,
    ks: f64,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct Sphere {
    origin: [f64; 3],
    radius: f64,
    friction: f64,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct Plane {
    point: [f64; 3],
    normal: [f64; 3],
    friction: f64,
}

/// The fields each object of a scene must have (docs/cs184-format.md); `cloth.pinned` and the
/// `sphere` and `plane` objects are optional.
const REQUIRED: &[(&str, &[&str])] = &[
    ("", &["cloth"]),
    (
        "cloth",
        &[
            "width",
            "height",
            "num_width_points",
            "num_height_points",
            "thickness",
            "orientation",
            "enable_structural",
            "enable_shearing",
            "enable_bending",
            "damping",
            "density",
            "ks",
        ],
    ),
    ("sphere", &["origin", "radius", "friction"]),
    ("plane", &["point", "normal", "friction"]),
];

/// Every required field the scene lacks, as dotted paths in the format's order (serde stops at
/// the first, so a scene missing several would be fixed one run at a time).
fn missing_fields(json: &str) -> Vec<String> {
    let Ok(root) = serde_json::from_str::<serde_json::Value>(json) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (object, fields) in REQUIRED {
        let o = if object.is_empty() {
            Some(&root)
        } else {
            root.get(object)
        };
        let Some(map) = o.and_then(|o| o.as_object()) else {
            continue;
        };
        for f in *fields {
            if !map.contains_key(*f) {
                out.push(if object.is_empty() {
                    f.to_string()
                } else {
                    format!("{object}.{f}")
                });
            }
        }
    }
    out
}

fn vec3(v: [f64; 3]) -> Item {
    value(v.iter().copied().collect::<Array>())
}

/// The TOML lab equivalent to a CS184 JSON scene. Errors carry serde_json's line:column.
pub fn to_toml(json: &str, file: &str) -> Result<String, LabError> {
    let scene: Scene = serde_json::from_str(json).map_err(|e| {
        let message = e.to_string();
        // serde_json appends " at line L column C"; the position goes in front instead
        let message = match message.rfind(" at line ") {
            Some(i) => message[..i].to_string(),
            None => message,
        };
        // all the missing fields at once, at the position of the first object lacking one
        let missing = missing_fields(json);
        let message = match missing.len() {
            _ if !message.starts_with("missing field") => message,
            0 => message,
            1 => format!(
                "missing field `{}` (the format: docs/cs184-format.md)",
                missing[0]
            ),
            _ => format!(
                "missing fields {} (the format: docs/cs184-format.md)",
                missing
                    .iter()
                    .map(|f| format!("`{f}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
        LabError {
            file: file.to_string(),
            line: e.line(),
            column: e.column(),
            field: String::new(),
            message,
        }
    })?;
    let c = &scene.cloth;
    let mut doc = DocumentMut::new();
    let mut cloth = Table::new();
    cloth.insert("width", value(c.width));
    cloth.insert("height", value(c.height));
    cloth.insert("nx", value(c.num_width_points as i64));
    cloth.insert("ny", value(c.num_height_points as i64));
    cloth.insert("orientation", value(c.orientation.0));
    let pins: Array = c
        .pinned
        .iter()
        .flatten()
        .map(|&[i, j]| Value::Array([i as i64, j as i64].into_iter().collect()))
        .collect();
    cloth.insert("pinned", value(pins));
    cloth.insert("thickness", value(c.thickness));
    cloth.insert("ks", value(c.ks));
    cloth.insert("density", value(c.density / 10.0));
    cloth
        .key_mut("density")
        .expect("just inserted")
        .leaf_decor_mut()
        .set_prefix("# g/cm^2: the scene's kg/m^2 divided by 10\n");
    cloth.insert("damping", value(c.damping));
    cloth.insert("structural", value(c.enable_structural));
    cloth.insert("shearing", value(c.enable_shearing));
    cloth.insert("bending", value(c.enable_bending));
    doc.insert("cloth", Item::Table(cloth));

    let mut sim = Table::new();
    sim.decor_mut()
        .set_prefix("\n# how the course runs every scene\n");
    sim.insert("fps", value(90.0));
    sim.insert("steps_per_frame", value(30));
    sim.insert("integrator", value("verlet"));
    sim.insert("provot", value(true));
    doc.insert("sim", Item::Table(sim));
    let mut sc = Table::new();
    sc.insert("enabled", value(true));
    sc.insert("thickness", value(c.thickness));
    doc.insert("self_collision", Item::Table(sc));

    if let Some(s) = &scene.sphere {
        let mut t = Table::new();
        t.insert("origin", vec3(s.origin));
        t.insert("radius", value(s.radius));
        t.insert("friction", value(s.friction));
        let mut a = ArrayOfTables::new();
        a.push(t);
        doc.insert("sphere", Item::ArrayOfTables(a));
    }
    if let Some(p) = &scene.plane {
        let mut t = Table::new();
        t.insert("point", vec3(p.point));
        t.insert("normal", vec3(p.normal));
        t.insert("friction", value(p.friction));
        let mut a = ArrayOfTables::new();
        a.push(t);
        doc.insert("plane", Item::ArrayOfTables(a));
    }
    Ok(format!(
        "# CS184 ClothSim scene {file}, as a clothlab lab\n{doc}"
    ))
}

/// Reads a CS184 JSON scene as a lab. Values out of range are reported with the lab's field
/// names (`cloth.nx` for `num_width_points`) and no position: they were checked after JSON parsing.
pub fn parse_json(json: &str, file: &str) -> Result<super::Lab, LabError> {
    let text = to_toml(json, file)?;
    super::parse_toml(&text, file).map_err(|mut e| {
        e.line = 0;
        e.column = 0;
        e
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENE: &str = r#"{"cloth": {"width": 1.0, "height": 1.0, "num_width_points": 50,
 "num_height_points": 50, "thickness": 0.0095, "orientation": 1, "pinned": [[0, 49], [49, 49]],
 "enable_structural": true, "enable_shearing": true, "enable_bending": true,
 "damping": 0.2, "density": 150, "ks": 5000}}"#;

    #[test]
    fn course_scene_runs_as_the_course() {
        let lab = parse_json(SCENE, "s.json").unwrap();
        assert_eq!(lab.point_mass(), 0.06);
        assert_eq!(lab.sim.dt(), 1.0 / 2700.0);
        assert!(lab.self_collision.enabled && lab.sim.provot);
        assert_eq!(lab.self_collision.thickness, 0.0095);
        assert_eq!(lab.cloth.pinned, vec![[0, 49], [49, 49]]);
    }

    #[test]
    fn unknown_keys_and_bad_orientation_have_positions() {
        let e = parse_json(&SCENE.replace("\"ks\"", "\"kss\""), "s.json").unwrap_err();
        assert!(e.to_string().starts_with("s.json:4:"), "{e}");
        assert!(
            e.message
                .starts_with("unknown field `kss`, expected one of"),
            "{e}"
        );
        let e = parse_json(
            &SCENE.replace("\"orientation\": 1", "\"orientation\": 2"),
            "s.json",
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.json:2:63: orientation must be 0 (horizontal) or 1 (vertical), got 2"
        );
    }

    #[test]
    fn every_missing_field_is_reported_at_once() {
        let scene = SCENE
            .replace(" \"damping\": 0.2,", "")
            .replace(", \"ks\": 5000", "")
            .replace("\"thickness\": 0.0095, ", "");
        let with_sphere = scene.replacen('}', "}, \"sphere\": {\"origin\": [0, 0, 0]}", 1);
        let e = parse_json(&with_sphere, "s.json").unwrap_err();
        assert_eq!(
            e.message,
            "missing fields `cloth.thickness`, `cloth.damping`, `cloth.ks`, `sphere.radius`, \
             `sphere.friction` (the format: docs/cs184-format.md)"
        );
        assert!(e.line > 0 && e.column > 0, "{e}");
        let e = parse_json(&SCENE.replace(", \"ks\": 5000", ""), "s.json").unwrap_err();
        assert_eq!(
            e.message,
            "missing field `cloth.ks` (the format: docs/cs184-format.md)"
        );
    }

    #[test]
    fn the_required_list_is_what_the_parser_requires() {
        // dropping any listed cloth field is an error naming it; the scene has every one
        let v: serde_json::Value = serde_json::from_str(SCENE).unwrap();
        let cloth = v["cloth"].as_object().unwrap();
        let (_, fields) = REQUIRED[1];
        for f in fields {
            assert!(cloth.contains_key(*f), "{f}");
            let mut less = v.clone();
            less["cloth"].as_object_mut().unwrap().remove(*f);
            let e = parse_json(&less.to_string(), "s.json").unwrap_err();
            assert!(e.message.contains(&format!("`cloth.{f}`")), "{f}: {e}");
        }
        // and nothing else is required: pinned may go
        let mut less = v.clone();
        less["cloth"].as_object_mut().unwrap().remove("pinned");
        parse_json(&less.to_string(), "s.json").unwrap();
    }
}
