//! One table of a lab being read: its values as written, falling back to the schema's defaults
//! (the validator and each collider's reader take their fields through it).

use super::raw::{default_val, RawTable, Span, Val};
use super::schema;

/// One table being read: its values as written, falling back to the schema's defaults.
pub(crate) struct Section<'a> {
    pub(super) table: &'static str,
    /// `sphere[1]` for array tables
    pub(super) shown: String,
    pub(super) raw: Option<&'a RawTable>,
}

impl Section<'_> {
    pub(crate) fn val(&self, key: &str) -> Option<Val> {
        if let Some((v, _)) = self.raw.and_then(|r| r.values.get(key)) {
            return Some(v.clone());
        }
        let path = format!("{}.{key}", self.table);
        default_val(schema::field(&path).unwrap_or_else(|| panic!("no schema field {path}")))
    }
    pub(crate) fn span(&self, key: &str) -> Span {
        self.raw
            .and_then(|r| r.values.get(key))
            .and_then(|(_, s)| s.clone())
    }
    pub(crate) fn given(&self, key: &str) -> bool {
        self.raw.is_some_and(|r| r.values.contains_key(key))
    }
    pub(crate) fn path(&self, key: &str) -> String {
        format!("{}.{key}", self.shown)
    }
    pub(crate) fn f64(&self, key: &str) -> f64 {
        self.opt_f64(key)
            .unwrap_or_else(|| panic!("{}.{key} has no default", self.table))
    }
    pub(crate) fn opt_f64(&self, key: &str) -> Option<f64> {
        match self.val(key)? {
            Val::Float(x) => Some(x),
            other => panic!("{}.{key}: schema says number, got {other:?}", self.table),
        }
    }
    pub(crate) fn int(&self, key: &str) -> i64 {
        match self.val(key) {
            Some(Val::Int(i)) => i,
            other => panic!("{}.{key}: schema says integer, got {other:?}", self.table),
        }
    }
    pub(crate) fn bool(&self, key: &str) -> bool {
        match self.val(key) {
            Some(Val::Bool(b)) => b,
            other => panic!("{}.{key}: schema says bool, got {other:?}", self.table),
        }
    }
    pub(crate) fn str(&self, key: &str) -> Option<String> {
        match self.val(key)? {
            Val::Str(s) => Some(s),
            other => panic!("{}.{key}: schema says string, got {other:?}", self.table),
        }
    }
    pub(crate) fn vec3(&self, key: &str) -> [f64; 3] {
        match self.val(key) {
            Some(Val::Vec3(v)) => v,
            other => panic!("{}.{key}: schema says vec3, got {other:?}", self.table),
        }
    }
}
