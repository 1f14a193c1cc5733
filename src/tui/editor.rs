//! The parameter editor: the lab's fields (from the schema table) with units and current values,
//! a cursor, a value prompt, and the live-vs-rebuild classification of a change.

use crate::lab::schema::{Effect, Field};
use crate::lab::{Collider, Lab};
use crate::tui::prompt::LineInput;

/// One line of the editor: a concrete path (array tables indexed, `sphere[0].radius`).
#[derive(Clone, Debug, PartialEq)]
pub struct FieldRow {
    pub path: String,
    pub unit: String,
    pub doc: String,
    pub effect: Effect,
    /// current value as TOML text
    pub value: String,
}

/// Editor state: the rows, which one is selected, and the value being typed (if any).
#[derive(Clone, Debug, PartialEq)]
pub struct Editor {
    pub rows: Vec<FieldRow>,
    pub selected: usize,
    /// Some while the user types a new value for the selected row
    pub input: Option<LineInput>,
}

impl Editor {
    pub fn with_rows(rows: Vec<FieldRow>) -> Editor {
        Editor {
            rows,
            selected: 0,
            input: None,
        }
    }

    pub fn move_by(&mut self, delta: i32) {
        if self.rows.is_empty() {
            return;
        }
        let last = self.rows.len() as i64 - 1;
        self.selected = (self.selected as i64 + delta as i64).clamp(0, last) as usize;
    }

    pub fn selected_row(&self) -> Option<&FieldRow> {
        self.rows.get(self.selected)
    }

    /// Starts the prompt with the current value selected: typing replaces it, an arrow key keeps
    /// it to change it in place.
    pub fn begin_input(&mut self) {
        self.input = self
            .selected_row()
            .map(|r| LineInput::with_selected(&r.value));
    }

    /// Re-reads every value from `lab` after a change, keeping the cursor.
    pub fn refresh(&mut self, lab: &Lab) {
        for row in &mut self.rows {
            if let Some(v) = lab.get(&row.path) {
                row.value = v;
            }
        }
    }
}

/// The schema path of a concrete path: `sphere[1].radius` → `sphere.radius`.
pub fn schema_path(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    let mut in_index = false;
    for ch in path.chars() {
        match ch {
            '[' => in_index = true,
            ']' => in_index = false,
            _ if !in_index => out.push(ch),
            _ => {}
        }
    }
    out
}

/// Whether changing `path` applies live or rebuilds the cloth; None for a path not in the schema.
pub fn effect_of(fields: &[Field], path: &str) -> Option<Effect> {
    let key = schema_path(path);
    fields.iter().find(|f| f.path == key).map(|f| f.effect)
}

/// How many entries of an array table the lab has (`sphere`, `plane`, `box`); None for a plain
/// table. `check` entries are scripted expectations, not parameters, so the editor skips them.
fn array_len(lab: &Lab, table: &str) -> Option<usize> {
    match table {
        "check" => Some(0),
        t if Collider::TABLES.contains(&t) => Some(lab.count(t)),
        _ => None,
    }
}

/// The concrete paths of every schema field present in `lab`, in schema order.
pub fn concrete_paths(lab: &Lab, fields: &[Field]) -> Vec<(String, Field)> {
    let mut out = Vec::new();
    for f in fields {
        let (table, rest) = f.path.split_once('.').unwrap_or((f.path, ""));
        match array_len(lab, table) {
            Some(n) => {
                for i in 0..n {
                    out.push((format!("{table}[{i}].{rest}"), *f));
                }
            }
            None => out.push((f.path.to_string(), *f)),
        }
    }
    out
}

/// The editor rows for `lab`: every field with its current value (fields the lab cannot report,
/// e.g. optional ones left unset, show as empty).
pub fn rows_for(lab: &Lab, fields: &[Field]) -> Vec<FieldRow> {
    concrete_paths(lab, fields)
        .into_iter()
        .map(|(path, f)| FieldRow {
            value: lab.get(&path).unwrap_or_default(),
            path,
            unit: f.unit.to_string(),
            doc: f.doc.to_string(),
            effect: f.effect,
        })
        .collect()
}

/// What going from `old` to `new` needs: None when no field differs, Rebuild when any structural
/// field (or the number of colliders) differs, else Live.
pub fn classify_change(old: &Lab, new: &Lab, fields: &[Field]) -> Option<Effect> {
    let mut effect = None;
    if Collider::TABLES
        .iter()
        .any(|t| old.count(t) != new.count(t))
    {
        // Colliders live in the scene, so adding one is still live.
        effect = Some(Effect::Live);
    }
    for (path, f) in concrete_paths(new, fields) {
        if old.get(&path) != new.get(&path) {
            if f.effect == Effect::Rebuild {
                return Some(Effect::Rebuild);
            }
            effect = Some(Effect::Live);
        }
    }
    effect
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn live_and_rebuild_fields_are_told_apart() {
        assert_eq!(
            effect_of(crate::lab::schema::fields(), "cloth.ks"),
            Some(Effect::Live)
        );
        assert_eq!(
            effect_of(crate::lab::schema::fields(), "cloth.nx"),
            Some(Effect::Rebuild)
        );
        assert_eq!(
            effect_of(crate::lab::schema::fields(), "sphere[3].radius"),
            Some(Effect::Live)
        );
        assert_eq!(effect_of(crate::lab::schema::fields(), "cloth.nope"), None);
    }

    #[test]
    fn array_tables_expand_per_entry() {
        let fields = crate::lab::schema::fields();
        let mut lab = Lab::default();
        let paths = |lab: &Lab| -> Vec<String> {
            concrete_paths(lab, fields)
                .into_iter()
                .map(|(p, _)| p)
                .collect()
        };
        assert!(paths(&lab).iter().any(|p| p == "cloth.ks"));
        assert!(!paths(&lab).iter().any(|p| p.starts_with("sphere")));
        let s = crate::lab::Sphere {
            origin: [0.0; 3],
            radius: 0.2,
            friction: 0.3,
        };
        lab.colliders = vec![s.clone().into(), s.into()];
        let with_spheres = paths(&lab);
        assert!(with_spheres.iter().any(|p| p == "sphere[0].radius"));
        assert!(with_spheres.iter().any(|p| p == "sphere[1].radius"));
        assert!(!with_spheres.iter().any(|p| p == "sphere[2].radius"));
    }

    #[test]
    fn cursor_stays_on_the_list() {
        let row = |p: &str| FieldRow {
            path: p.into(),
            unit: String::new(),
            doc: String::new(),
            effect: Effect::Live,
            value: "1".into(),
        };
        let mut e = Editor::with_rows(vec![row("a.b"), row("a.c"), row("a.d")]);
        e.move_by(-5);
        assert_eq!(e.selected, 0);
        e.move_by(10);
        assert_eq!(e.selected, 2);
        e.begin_input();
        let input = e.input.as_ref().unwrap();
        assert_eq!(input.text(), "1");
        assert!(input.is_selected());
    }
}
