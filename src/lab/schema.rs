//! The one table of lab fields: dotted path, unit, default, limits, documentation, and whether a
//! change applies live or rebuilds the cloth. Parsing, validation, `--set`, the TUI editor and
//! `labs/reference.toml` all read it.

/// What changing a field does to a running simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Effect {
    /// applies without a reset (ks, damping, density, gravity, wind, friction, shader, camera...)
    Live,
    /// changes the cloth's structure (grid size, orientation, pins, spring types): rebuild
    Rebuild,
}

/// One field of the lab schema.
#[derive(Clone, Copy, Debug)]
pub struct Field {
    /// dotted path as used by `--set`, e.g. `cloth.ks`; array tables as `sphere.radius`
    pub path: &'static str,
    /// unit as shown to the user, e.g. "N/m"; "" when unitless
    pub unit: &'static str,
    /// default as TOML text, e.g. "5000.0"
    pub default: &'static str,
    pub doc: &'static str,
    pub effect: Effect,
}

/// Every field of the lab format, in file order.
pub fn fields() -> &'static [Field] {
    todo!("schema::fields")
}
