//! Raw lab: TOML text → typed values per schema field, each with its byte span, so every later
//! error can name file:line:column. Shapes, types and per-field limits are checked here; rules
//! between fields (pins inside the grid, ...) are checked in `validate`.

use std::collections::BTreeMap;
use std::ops::Range;

use toml_edit::{Item, TableLike, Value};

use super::error::LabError;
use super::schema::{self, array_tables, Field, Kind, Limits, TABLES};

/// Byte range in the lab text; None for values that did not come from it (defaults).
pub(crate) type Span = Option<Range<usize>>;

/// A field value after its shape and limits were checked.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Val {
    Float(f64),
    Int(i64),
    Bool(bool),
    /// choice, path, text
    Str(String),
    Vec3([f64; 3]),
    /// each pin with the span of its `[i, j]`
    Pins(Vec<([usize; 2], Span)>),
    Cubemap([String; 6]),
    /// seconds, or None for "rest"
    At(Option<f64>),
}

/// One table (`[cloth]`, or one `[[sphere]]`) as written.
#[derive(Clone, Debug, Default)]
pub(crate) struct RawTable {
    /// the table's header (for "missing key" errors)
    pub span: Span,
    /// key → (value, span of the value)
    pub values: BTreeMap<&'static str, (Val, Span)>,
}

/// A whole lab as written.
#[derive(Clone, Debug, Default)]
pub(crate) struct RawLab {
    pub tables: BTreeMap<&'static str, RawTable>,
    pub arrays: BTreeMap<&'static str, Vec<RawTable>>,
}

/// The text being read, for turning spans into positions.
pub(crate) struct Source<'a> {
    pub text: &'a str,
    pub file: &'a str,
}

impl Source<'_> {
    /// An error at `span` (1-based line and column, in characters).
    pub fn error(
        &self,
        span: &Span,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> LabError {
        let (line, column) = match span {
            Some(s) if s.start <= self.text.len() => position(self.text, s.start),
            _ => (0, 0),
        };
        LabError {
            file: self.file.to_string(),
            line,
            column,
            field: field.into(),
            message: message.into(),
        }
    }
}

/// 1-based line and column of a byte offset.
pub(crate) fn position(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
    (line, before[line_start..].chars().count() + 1)
}

/// Parses TOML text into a raw lab, checking keys, types and per-field limits.
pub(crate) fn parse(src: &Source) -> Result<RawLab, LabError> {
    let doc = toml_edit::Document::parse(src.text).map_err(|e| {
        let span = e.span();
        // toml's message can span lines; one line keeps `file:line:col: message` greppable
        let mut message = e.message().trim().replace('\n', "; ");
        if message == "duplicate key" {
            // toml names no key; the span does
            if let Some(key) = span.clone().and_then(|r| src.text.get(r)) {
                message = format!("duplicate key `{}`", key.trim());
            }
        }
        src.error(&span, "", message)
    })?;
    let root = doc.as_table();
    let mut raw = RawLab::default();
    for (name, item) in root.iter() {
        let key_span = root.key(name).and_then(|k| k.span());
        if let Some(&table) = TABLES.iter().find(|&&t| t == name) {
            let Some(t) = item.as_table_like() else {
                return Err(src.error(
                    &item.span().or(key_span),
                    table,
                    format!("expected a table [{table}], found {}", item.type_name()),
                ));
            };
            let span = item.span().or(key_span);
            raw.tables
                .insert(table, parse_table(src, t, table, table, span)?);
        } else if let Some(&table) = array_tables().iter().find(|&&t| t == name) {
            let mut list = Vec::new();
            match item {
                Item::ArrayOfTables(a) => {
                    for (i, t) in a.iter().enumerate() {
                        let shown = format!("{table}[{i}]");
                        list.push(parse_table(src, t, table, &shown, t.span())?);
                    }
                }
                Item::Value(Value::Array(a)) if a.iter().all(|v| v.is_inline_table()) => {
                    for (i, v) in a.iter().enumerate() {
                        let t = v.as_inline_table().expect("checked inline table");
                        let shown = format!("{table}[{i}]");
                        list.push(parse_table(src, t, table, &shown, t.span())?);
                    }
                }
                _ => {
                    return Err(src.error(
                        &item.span().or(key_span),
                        table,
                        format!(
                            "expected [[{table}]] (an array of tables), found {}",
                            item_kind(item)
                        ),
                    ))
                }
            }
            raw.arrays.insert(table, list);
        } else {
            let allowed = TABLES.iter().chain(array_tables()).copied();
            let hint = match schema::closest(name, allowed.clone()) {
                Some(c) => format!("did you mean `{c}`?"),
                None => format!("allowed: {}", allowed.collect::<Vec<_>>().join(", ")),
            };
            if item.is_table_like() || item.is_array_of_tables() {
                return Err(src.error(&key_span, name, format!("unknown table; {hint}")));
            }
            let homes: Vec<String> = schema::fields()
                .iter()
                .filter(|f| f.key() == name)
                .map(|f| format!("[{}]", f.table()))
                .collect();
            let message = if homes.is_empty() {
                format!("unknown top-level key; lab keys live in tables ({hint})")
            } else {
                format!(
                    "unknown top-level key; `{name}` belongs in a table: {}",
                    homes.join(" or ")
                )
            };
            return Err(src.error(&key_span, name, message));
        }
    }
    Ok(raw)
}

fn item_kind(item: &Item) -> &'static str {
    match item {
        Item::Table(_) => "table",
        Item::ArrayOfTables(_) => "array of tables",
        Item::Value(v) => v.type_name(),
        Item::None => "nothing",
    }
}

/// One table's keys → typed values. `shown` names it in messages (`sphere[1]`).
fn parse_table(
    src: &Source,
    t: &dyn TableLike,
    table: &'static str,
    shown: &str,
    span: Span,
) -> Result<RawTable, LabError> {
    let mut out = RawTable {
        span,
        values: BTreeMap::new(),
    };
    for (key, item) in t.iter() {
        let key_span = t.key(key).and_then(|k| k.span());
        let Some(field) = schema::fields_of(table).find(|f| f.key() == key) else {
            let keys = schema::fields_of(table).map(|f| f.key());
            let hint = match schema::closest(key, keys.clone()) {
                Some(c) => format!("did you mean `{c}`?"),
                None => format!("allowed: {}", keys.collect::<Vec<_>>().join(", ")),
            };
            return Err(src.error(
                &key_span,
                format!("{shown}.{key}"),
                format!("unknown key; {hint}"),
            ));
        };
        let path = format!("{shown}.{key}");
        let Item::Value(v) = item else {
            return Err(src.error(
                &item.span().or(key_span),
                path,
                format!("expected {}, found {}", expected(field), item_kind(item)),
            ));
        };
        let val = convert(src, field, &path, v)?;
        out.values.insert(field.key(), (val, v.span()));
    }
    Ok(out)
}

/// What a field's value should look like, for "expected ..., found ..." messages.
fn expected(field: &Field) -> &'static str {
    match field.kind {
        Kind::Float(_) => "a number",
        Kind::Int(_) => "an integer",
        Kind::Bool => "true or false",
        Kind::Choice(_) => "a string",
        Kind::Vec3(_) => "an array of 3 numbers",
        Kind::Pins => "an array of [i, j] pairs",
        Kind::Path => "a file path string",
        Kind::Cubemap => "an array of 6 file paths (+x, -x, +y, -y, +z, -z)",
        Kind::At => "seconds (a number) or \"rest\"",
        Kind::Text => "a string",
    }
}

/// A number from a float or integer value.
fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Float(x) => Some(*x.value()),
        Value::Integer(i) => Some(*i.value() as f64),
        _ => None,
    }
}

fn check_number(x: f64, limits: &Limits, what: &str) -> Result<f64, String> {
    if !x.is_finite() {
        return Err(format!("{what}must be finite, got {x}"));
    }
    match limits.violation(x) {
        Some(rule) => Err(format!("{what}{rule}, got {}", schema::num(x))),
        None => Ok(x),
    }
}

/// Checks one value against its field's shape and limits. `path` names it (`sphere[0].radius`).
pub(crate) fn convert(src: &Source, field: &Field, path: &str, v: &Value) -> Result<Val, LabError> {
    let span = v.span();
    let wrong = || {
        src.error(
            &span,
            path,
            format!("expected {}, found {}", expected(field), v.type_name()),
        )
    };
    let bad = |message: String| src.error(&span, path, message);
    match field.kind {
        Kind::Float(limits) => {
            let x = number(v).ok_or_else(wrong)?;
            check_number(x, &limits, "").map(Val::Float).map_err(bad)
        }
        Kind::Int(limits) => {
            let i = v.as_integer().ok_or_else(wrong)?;
            check_number(i as f64, &limits, "").map_err(bad)?;
            Ok(Val::Int(i))
        }
        Kind::Bool => v.as_bool().map(Val::Bool).ok_or_else(wrong),
        Kind::Choice(names) => {
            let s = v.as_str().ok_or_else(wrong)?;
            if names.contains(&s) {
                Ok(Val::Str(s.to_string()))
            } else {
                Err(bad(format!(
                    "unknown {} \"{s}\"; valid: {}",
                    field.key(),
                    names.join(", ")
                )))
            }
        }
        Kind::Vec3(limits) => {
            let a = v.as_array().ok_or_else(wrong)?;
            if a.len() != 3 {
                return Err(bad(format!("expected 3 numbers, found {}", a.len())));
            }
            let mut out = [0.0; 3];
            for (o, c) in out.iter_mut().zip(a.iter()) {
                let x = number(c).ok_or_else(|| {
                    bad(format!(
                        "each component must be a number, found {}",
                        c.type_name()
                    ))
                })?;
                *o = check_number(x, &limits, "each component ").map_err(bad)?;
            }
            Ok(Val::Vec3(out))
        }
        Kind::Pins => {
            let a = v.as_array().ok_or_else(wrong)?;
            let mut pins = Vec::new();
            for p in a.iter() {
                let ij: Option<Vec<i64>> = p
                    .as_array()
                    .filter(|q| q.len() == 2)
                    .and_then(|q| q.iter().map(|c| c.as_integer()).collect());
                match ij.as_deref() {
                    Some(&[i, j]) if i >= 0 && j >= 0 => {
                        pins.push(([i as usize, j as usize], p.span()));
                    }
                    _ => {
                        return Err(src.error(
                            &p.span(),
                            path,
                            format!(
                                "expected a pin [i, j] of two integers >= 0, found {}",
                                p.to_string().trim()
                            ),
                        ))
                    }
                }
            }
            Ok(Val::Pins(pins))
        }
        Kind::Path | Kind::Text => {
            let s = v.as_str().ok_or_else(wrong)?;
            if s.trim().is_empty() {
                return Err(bad("must not be empty".into()));
            }
            Ok(Val::Str(s.to_string()))
        }
        Kind::Cubemap => {
            let a = v.as_array().ok_or_else(wrong)?;
            if a.len() != 6 {
                return Err(bad(format!(
                    "expected 6 file paths (+x, -x, +y, -y, +z, -z), found {}",
                    a.len()
                )));
            }
            let names: Option<Vec<String>> = a
                .iter()
                .map(|s| {
                    s.as_str()
                        .filter(|s| !s.trim().is_empty())
                        .map(String::from)
                })
                .collect();
            let names =
                names.ok_or_else(|| bad("each image must be a non-empty path string".into()))?;
            Ok(Val::Cubemap(names.try_into().expect("six names")))
        }
        Kind::At => match v {
            Value::String(s) if s.value() == "rest" => Ok(Val::At(None)),
            _ => {
                let x = number(v).ok_or_else(wrong)?;
                check_number(x, &Limits::NON_NEGATIVE, "")
                    .map(|x| Val::At(Some(x)))
                    .map_err(bad)
            }
        },
    }
}

/// A field's default as a value; None when the field has no fixed default.
pub(crate) fn default_val(field: &Field) -> Option<Val> {
    if field.default.is_empty() {
        return None;
    }
    let v: Value = field
        .default
        .parse()
        .unwrap_or_else(|e| panic!("schema default of {} is not TOML: {e}", field.path));
    let src = Source {
        text: "",
        file: "schema",
    };
    Some(
        convert(&src, field, field.path, &v)
            .unwrap_or_else(|e| panic!("schema default of {} is invalid: {e}", field.path)),
    )
}
