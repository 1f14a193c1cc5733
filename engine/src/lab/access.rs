//! Field access by dotted path: `Lab::get`, `Lab::set` (`--set`, the TUI editor, sweeps) and the
//! lab written back as TOML text (`Lab::to_toml`, used by `convert` and by `set` itself).

use toml_edit::{Array, ArrayOfTables, DocumentMut, Item, Table, Value};

use super::raw::Source;
use super::schema::{self, array_tables, Field, Kind, TABLES};
use super::*;

/// A parsed field path: `sphere[1].radius` → field `sphere.radius`, index Some(1).
#[derive(Clone, Debug)]
pub struct FieldPath {
    pub field: &'static Field,
    /// index into an array table; `sphere.radius` means `sphere[0].radius`
    pub index: Option<usize>,
}

impl FieldPath {
    /// Parses `table.key` or `table[i].key`; the error names the closest known path.
    pub fn parse(path: &str) -> Result<FieldPath, String> {
        let unknown = || {
            let all = schema::fields().iter().map(|f| f.path);
            match schema::closest(path, all) {
                Some(c) => format!("unknown field; did you mean `{c}`?"),
                None => "unknown field; see labs/reference.toml for every field".to_string(),
            }
        };
        let (table, key) = path.split_once('.').ok_or_else(unknown)?;
        let (table, index) = match table.split_once('[') {
            Some((t, rest)) => {
                let i = rest
                    .strip_suffix(']')
                    .and_then(|n| n.parse::<usize>().ok())
                    .ok_or_else(|| format!("bad index in `{table}`; write e.g. `{t}[0]`"))?;
                (t, Some(i))
            }
            None => (table, None),
        };
        let field = schema::field(&format!("{table}.{key}")).ok_or_else(unknown)?;
        let is_array = array_tables().contains(&field.table());
        if index.is_some() && !is_array {
            return Err(format!(
                "[{table}] is not an array table; write `{table}.{key}`"
            ));
        }
        let index = if is_array {
            Some(index.unwrap_or(0))
        } else {
            None
        };
        Ok(FieldPath { field, index })
    }

    /// As shown in messages: `cloth.ks`, `sphere[0].radius`.
    pub fn shown(&self) -> String {
        match self.index {
            Some(i) => format!("{}[{i}].{}", self.field.table(), self.field.key()),
            None => self.field.path.to_string(),
        }
    }
}

fn float(x: f64) -> Value {
    Value::from(x)
}
fn vec3(v: [f64; 3]) -> Value {
    Value::Array(v.iter().copied().collect::<Array>())
}
fn path_text(p: &std::path::Path) -> Value {
    Value::from(p.to_string_lossy().into_owned())
}

impl Lab {
    /// The value of `field` (in table element `index`) as TOML; None when it is unset.
    pub(crate) fn value_of(&self, field: &Field, index: Option<usize>) -> Option<Value> {
        let i = index.unwrap_or(0);
        if Collider::TABLES.contains(&field.table()) {
            let c = self.colliders_of(field.table()).nth(i)?;
            return c.shape().value(field.key());
        }
        let (c, s, v) = (&self.cloth, &self.sim, &self.view);
        Some(match field.path {
            "cloth.width" => float(c.width),
            "cloth.height" => float(c.height),
            "cloth.nx" => Value::from(c.nx as i64),
            "cloth.ny" => Value::from(c.ny as i64),
            "cloth.orientation" => Value::from(match c.orientation {
                Orientation::Horizontal => "horizontal",
                Orientation::Vertical => "vertical",
            }),
            "cloth.pinned" => Value::Array(
                c.pinned
                    .iter()
                    .map(|&[i, j]| Value::Array([i as i64, j as i64].into_iter().collect()))
                    .collect(),
            ),
            "cloth.thickness" => float(c.thickness),
            "cloth.ks" => float(c.ks),
            "cloth.bending_scale" => float(c.bending_scale),
            "cloth.density" => float(c.density),
            "cloth.point_mass" => float(c.point_mass?),
            "cloth.damping" => float(c.damping),
            "cloth.spring_damping" => float(c.spring_damping),
            "cloth.structural" => Value::from(c.structural),
            "cloth.shearing" => Value::from(c.shearing),
            "cloth.bending" => Value::from(c.bending),
            "cloth.offset" => vec3(c.offset),
            "sim.fps" => float(s.fps),
            "sim.steps_per_frame" => Value::from(s.steps_per_frame as i64),
            "sim.duration" => float(s.duration),
            "sim.gravity" => vec3(s.gravity),
            "sim.integrator" => Value::from(s.integrator.name()),
            "sim.substeps" => Value::from(s.substeps as i64),
            "sim.iterations" => Value::from(s.iterations as i64),
            "sim.provot" => Value::from(s.provot),
            "sim.provot_sweeps" => Value::from(s.provot_sweeps as i64),
            "sim.provot_velocity" => Value::from(s.provot_velocity.name()),
            "sim.seed" => Value::from(s.seed as i64),
            "self_collision.enabled" => Value::from(self.self_collision.enabled),
            "self_collision.thickness" => float(self.self_collision.thickness),
            "wind.enabled" => Value::from(self.wind.enabled),
            "wind.strength" => float(self.wind.strength),
            "tear.enabled" => Value::from(self.tear.enabled),
            "tear.threshold" => float(self.tear.threshold),
            "view.shader" => Value::from(v.shader.name()),
            "view.yaw" => float(v.yaw),
            "view.pitch" => float(v.pitch),
            "view.fit" => Value::from(v.fit),
            "view.distance" => float(v.distance),
            "view.target" => vec3(v.target),
            "view.fov" => float(v.fov),
            "view.light_position" => vec3(v.light_position),
            "view.light_intensity" => vec3(v.light_intensity),
            "view.cloth_color" => vec3(v.cloth_color),
            "view.background" => vec3(v.background),
            "view.collider_color" => vec3(v.collider_color),
            "view.ka" => float(v.ka),
            "view.ia" => float(v.ia),
            "view.kd" => float(v.kd),
            "view.ks" => float(v.ks),
            "view.shininess" => float(v.shininess),
            "view.show_ambient" => Value::from(v.show_ambient),
            "view.show_diffuse" => Value::from(v.show_diffuse),
            "view.show_specular" => Value::from(v.show_specular),
            "view.normal_scale" => float(v.normal_scale),
            "view.height_scale" => float(v.height_scale),
            "view.sphere_lat" => Value::from(v.sphere_lat as i64),
            "view.sphere_lon" => Value::from(v.sphere_lon as i64),
            "view.texture" => path_text(v.texture.as_deref()?),
            "view.height_map" => path_text(v.height_map.as_deref()?),
            "view.cubemap" => {
                Value::Array(v.cubemap.as_ref()?.iter().map(|p| path_text(p)).collect())
            }
            "check.at" => match self.checks.get(i)?.at {
                Some(t) => float(t),
                None => Value::from("rest"),
            },
            "check.expect" => Value::from(self.checks.get(i)?.expect.as_str()),
            other => panic!("schema field {other} has no accessor"),
        })
    }

    /// The colliders of one table (`sphere`), in file order.
    fn colliders_of<'a>(&'a self, table: &'a str) -> impl Iterator<Item = &'a Collider> + 'a {
        self.colliders
            .iter()
            .filter(move |c| c.shape().table() == table)
    }

    /// How many elements an array table has (`sphere` → number of spheres).
    pub fn count(&self, table: &str) -> usize {
        match table {
            "check" => self.checks.len(),
            _ => self.colliders_of(table).count(),
        }
    }

    /// The whole lab as a TOML document: every set field, explicit, in schema order.
    pub fn to_document(&self) -> DocumentMut {
        let mut doc = DocumentMut::new();
        for &table in TABLES {
            let mut t = Table::new();
            for field in schema::fields_of(table) {
                if let Some(v) = self.value_of(field, None) {
                    t.insert(field.key(), Item::Value(v));
                }
            }
            doc.insert(table, Item::Table(t));
        }
        for &table in array_tables() {
            let n = self.count(table);
            if n == 0 {
                continue;
            }
            let mut list = ArrayOfTables::new();
            for i in 0..n {
                let mut t = Table::new();
                for field in schema::fields_of(table) {
                    if let Some(v) = self.value_of(field, Some(i)) {
                        t.insert(field.key(), Item::Value(v));
                    }
                }
                list.push(t);
            }
            doc.insert(table, Item::ArrayOfTables(list));
        }
        doc
    }

    /// The whole lab as TOML text; parsing it gives this lab back.
    pub fn to_toml(&self) -> String {
        self.to_document().to_string()
    }

    /// The value of a schema field as TOML text (`cloth.ks` → "5000.0"); `sphere.radius` style
    /// paths take an index, `sphere[0].radius` (no index means 0). None for an unknown path, an
    /// index past the end, or an optional field that is unset.
    pub fn get(&self, path: &str) -> Option<String> {
        let p = FieldPath::parse(path).ok()?;
        self.value_of(p.field, p.index)
            .map(|v| v.to_string().trim().to_string())
    }

    /// Sets a field from TOML text with the same validation as the file (`--set`, the TUI editor,
    /// sweeps). On error the lab is unchanged; errors are located at `--set PATH`. Strings of
    /// choice, path and text fields may be given without quotes (`--set view.shader=comic`).
    /// Values that follow others when absent keep following: pins at the grid's top corners follow
    /// nx and ny, a self-collision thickness equal to the cloth's follows `cloth.thickness`.
    pub fn set(&mut self, path: &str, value: &str) -> Result<(), LabError> {
        let location = format!("--set {path}");
        let fail = |message: String| LabError {
            file: location.clone(),
            line: 0,
            column: 0,
            field: String::new(),
            message,
        };
        let p = FieldPath::parse(path).map_err(fail)?;
        let value = parse_value(p.field, value).map_err(fail)?;
        let mut doc = self.to_document();
        if matches!(p.field.path, "cloth.nx" | "cloth.ny") {
            let c = &self.cloth;
            if c.pinned == [[0, c.ny - 1], [c.nx - 1, c.ny - 1]] {
                doc["cloth"]
                    .as_table_mut()
                    .expect("cloth table")
                    .remove("pinned");
            }
        }
        // A distance given is a camera placed by hand: it stops the framing.
        if p.field.path == "view.distance" {
            doc["view"]["fit"] = toml_edit::value(false);
        }
        if p.field.path == "cloth.thickness"
            && self.self_collision.thickness == self.cloth.thickness
        {
            doc["self_collision"]
                .as_table_mut()
                .expect("self_collision table")
                .remove("thickness");
        }
        let table = p.field.table();
        let target = match p.index {
            None => doc[table].as_table_mut(),
            Some(i) => doc
                .get_mut(table)
                .and_then(|t| t.as_array_of_tables_mut())
                .and_then(|a| a.get_mut(i)),
        };
        let Some(target) = target else {
            return Err(fail(format!(
                "the lab has {} [[{table}]] table(s); indices start at 0",
                self.count(table)
            )));
        };
        target.insert(p.field.key(), Item::Value(value));
        let text = doc.to_string();
        let base = self.source.as_deref().and_then(Path::parent);
        let mut lab = parse_with_base(&text, &location, base).map_err(|mut e| {
            // positions point into generated text: meaningless to the user
            e.line = 0;
            e.column = 0;
            if e.field == p.shown() {
                e.field.clear();
            }
            e
        })?;
        lab.source = self.source.clone();
        *self = lab;
        Ok(())
    }
}

/// A value typed by a person for `field`: TOML, or a bare word for string fields.
pub(crate) fn parse_value(field: &Field, text: &str) -> Result<Value, String> {
    match text.trim().parse::<Value>() {
        Ok(v) => Ok(v.decorated("", "")),
        Err(_) if matches!(field.kind, Kind::Choice(_) | Kind::Path | Kind::Text) => {
            Ok(Value::from(text.trim()))
        }
        Err(e) => Err(format!(
            "`{text}` is not a TOML value: {}",
            e.message().trim().replace('\n', "; ")
        )),
    }
}

/// Parses and validates TOML lab text, resolving relative paths against `base`.
pub(crate) fn parse_with_base(
    text: &str,
    file: &str,
    base: Option<&Path>,
) -> Result<Lab, LabError> {
    let src = Source { text, file };
    let raw = super::raw::parse(&src)?;
    super::validate::build(&raw, &src, base)
}
