//! The one table of lab fields: dotted path, unit, default, limits, documentation, and whether a
//! change applies live or rebuilds the cloth. Parsing, validation, `--set`, the TUI editor and
//! `labs/reference.toml` all read it. Each collider's fields are declared in its own file under
//! `sim/collide/` and joined in here.

use std::sync::LazyLock;

use crate::sim::Collider;

/// What changing a field does to a running simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Effect {
    /// applies without a reset (ks, damping, density, gravity, wind, friction, shader, camera...)
    Live,
    /// changes the cloth's structure (grid size, orientation, pins, spring types): rebuild
    Rebuild,
}

/// Allowed numeric range of a field (each component, for vectors). `(bound, inclusive)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub min: Option<(f64, bool)>,
    pub max: Option<(f64, bool)>,
}

impl Limits {
    /// any finite value
    pub const ANY: Limits = Limits {
        min: None,
        max: None,
    };
    /// > 0
    pub const POSITIVE: Limits = Limits {
        min: Some((0.0, false)),
        max: None,
    };
    /// >= 0
    pub const NON_NEGATIVE: Limits = Limits {
        min: Some((0.0, true)),
        max: None,
    };
    /// [0, 1]: friction coefficients, colours
    pub const UNIT: Limits = Limits::closed(0.0, 1.0);

    pub const fn at_least(min: f64) -> Limits {
        Limits {
            min: Some((min, true)),
            max: None,
        }
    }
    pub const fn above(min: f64) -> Limits {
        Limits {
            min: Some((min, false)),
            max: None,
        }
    }
    pub const fn closed(min: f64, max: f64) -> Limits {
        Limits {
            min: Some((min, true)),
            max: Some((max, true)),
        }
    }
    pub const fn open(min: f64, max: f64) -> Limits {
        Limits {
            min: Some((min, false)),
            max: Some((max, false)),
        }
    }

    /// None when `x` is inside; otherwise the rule it breaks, e.g. "must be > 0".
    pub fn violation(&self, x: f64) -> Option<String> {
        let low = self
            .min
            .filter(|&(m, inc)| if inc { x < m } else { x <= m });
        let high = self
            .max
            .filter(|&(m, inc)| if inc { x > m } else { x >= m });
        if low.is_none() && high.is_none() {
            return None;
        }
        Some(format!("must be {}", self.describe()))
    }

    /// "> 0", ">= 2", "in [0, 1]", "in (0, 180)"
    pub fn describe(&self) -> String {
        match (self.min, self.max) {
            (Some((a, ai)), Some((b, bi))) => format!(
                "in {}{}, {}{}",
                if ai { "[" } else { "(" },
                num(a),
                num(b),
                if bi { "]" } else { ")" }
            ),
            (Some((a, ai)), None) => format!("{} {}", if ai { ">=" } else { ">" }, num(a)),
            (None, Some((b, bi))) => format!("{} {}", if bi { "<=" } else { "<" }, num(b)),
            (None, None) => "finite".into(),
        }
    }
}

/// A number as a person writes it: 2 not 2.0, 0.5 as is.
pub fn num(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        format!("{}", x as i64)
    } else {
        format!("{x}")
    }
}

/// The TOML shape of a field's value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// a number (integers accepted)
    Float(Limits),
    /// an integer
    Int(Limits),
    Bool,
    /// one of the listed strings
    Choice(&'static [&'static str]),
    /// [x, y, z], each component within the limits
    Vec3(Limits),
    /// [[i, j], ...] grid indices
    Pins,
    /// a file path, resolved relative to the lab file
    Path,
    /// six file paths: +x, -x, +y, -y, +z, -z
    Cubemap,
    /// seconds (>= 0) or the string "rest"
    At,
    /// a non-empty string
    Text,
}

/// One field of the lab schema.
#[derive(Clone, Copy, Debug)]
pub struct Field {
    /// dotted path as used by `--set`, e.g. `cloth.ks`; array tables as `sphere.radius`
    pub path: &'static str,
    /// unit as shown to the user, e.g. "N/m"; "" when unitless
    pub unit: &'static str,
    /// default as TOML text, e.g. "5000.0"; "" when the field has no fixed default (the doc says
    /// what an absent field means)
    pub default: &'static str,
    pub doc: &'static str,
    pub effect: Effect,
    /// value shape and limits
    pub kind: Kind,
}

impl Field {
    /// A field row (the colliders' files declare theirs with it).
    pub const fn new(
        path: &'static str,
        unit: &'static str,
        default: &'static str,
        kind: Kind,
        effect: Effect,
        doc: &'static str,
    ) -> Field {
        f(path, unit, default, kind, effect, doc)
    }
    /// The table part of the path: `cloth` for `cloth.ks`.
    pub fn table(&self) -> &'static str {
        self.path.split_once('.').map(|(t, _)| t).unwrap_or("")
    }
    /// The key part of the path: `ks` for `cloth.ks`.
    pub fn key(&self) -> &'static str {
        self.path
            .split_once('.')
            .map(|(_, k)| k)
            .unwrap_or(self.path)
    }
}

/// Tables that appear once (`[cloth]`), in file order.
pub const TABLES: &[&str] = &["cloth", "sim", "self_collision", "wind", "tear", "view"];
/// Array tables (`[[sphere]]`), in file order: the colliders' (their registry,
/// `sim::collide::Collider`), then `check`.
pub fn array_tables() -> &'static [&'static str] {
    static TABLES: LazyLock<Vec<&'static str>> =
        LazyLock::new(|| Collider::TABLES.iter().copied().chain(["check"]).collect());
    &TABLES
}
/// Names accepted for `cloth.orientation`.
pub const ORIENTATIONS: &[&str] = &["horizontal", "vertical"];
/// Names accepted for `sim.provot_velocity` (same order as `ProvotVelocity::ALL`).
pub const PROVOT_VELOCITIES: &[&str] = &["course", "keep"];
/// Names accepted for `sim.integrator` (same order as `Integrator::ALL`).
pub const INTEGRATORS: &[&str] = &[
    "verlet",
    "symplectic_euler",
    "rk4",
    "implicit_euler",
    "xpbd",
    "vbd",
];
/// Names accepted for `view.shader` (same order as `Shader::ALL`).
pub const SHADERS: &[&str] = &[
    "wireframe",
    "normal",
    "diffuse",
    "blinn_phong",
    "texture",
    "bump",
    "displacement",
    "mirror",
    "comic",
];

/// Default limit on cloth points (nx · ny); `CLOTHLAB_MAX_POINTS` overrides it.
pub const DEFAULT_MAX_POINTS: usize = 4_194_304;

use Effect::{Live, Rebuild};
use Kind::*;

const fn f(
    path: &'static str,
    unit: &'static str,
    default: &'static str,
    kind: Kind,
    effect: Effect,
    doc: &'static str,
) -> Field {
    Field {
        path,
        unit,
        default,
        doc,
        effect,
        kind,
    }
}

/// The fields before the colliders' tables.
static HEAD_FIELDS: &[Field] = &[
    // [cloth]
    f("cloth.width", "m", "1.0", Float(Limits::POSITIVE), Rebuild, "extent along i"),
    f("cloth.height", "m", "1.0", Float(Limits::POSITIVE), Rebuild, "extent along j"),
    f("cloth.nx", "", "50", Int(Limits::at_least(2.0)), Rebuild, "points along the width"),
    f("cloth.ny", "", "50", Int(Limits::at_least(2.0)), Rebuild, "points along the height"),
    f("cloth.orientation", "", "\"vertical\"", Choice(ORIENTATIONS), Rebuild,
        "horizontal: xz plane at y = 1; vertical: xy plane, jittered in z by the seed"),
    f("cloth.pinned", "", "", Pins, Rebuild,
        "grid indices [i, j] that never move; when absent, the top row's corners [0, ny-1] and [nx-1, ny-1]"),
    f("cloth.thickness", "m", "0.0095", Float(Limits::POSITIVE), Live,
        "self-collision offset when [self_collision] gives none"),
    f("cloth.ks", "N/m", "5000.0", Float(Limits::POSITIVE), Live, "spring constant"),
    f("cloth.bending_scale", "", "0.2", Float(Limits::NON_NEGATIVE), Live,
        "bending springs use ks times this"),
    f("cloth.density", "g/cm^2", "15.0", Float(Limits::POSITIVE), Live,
        "mass per point = width * height * density * 10 / (nx * ny) kg"),
    f("cloth.point_mass", "kg", "", Float(Limits::POSITIVE), Live,
        "mass of each point; overrides density when set"),
    f("cloth.damping", "%", "0.2", Float(Limits::closed(0.0, 100.0)), Live,
        "percent of velocity removed each step at the lab's dt; every integrator applies it as the drag rate c = -ln(1 - damping/100) / dt (1/s), so a smaller step keeps the same physics"),
    f("cloth.spring_damping", "N*s/m", "0.0", Float(Limits::NON_NEGATIVE), Live,
        "damping along each spring, force kd * dot(dir, relative velocity) (every integrator)"),
    f("cloth.structural", "", "true", Bool, Rebuild, "springs to the left and upper neighbours"),
    f("cloth.shearing", "", "true", Bool, Rebuild, "springs to the diagonal neighbours"),
    f("cloth.bending", "", "true", Bool, Rebuild, "springs to the points two left and two above"),
    f("cloth.offset", "m", "[0.0, 0.0, 0.0]", Vec3(Limits::ANY), Rebuild,
        "added to every point's initial position"),
    // [sim]
    f("sim.fps", "1/s", "90.0", Float(Limits::POSITIVE), Live, "frames per second"),
    f("sim.steps_per_frame", "", "30", Int(Limits::at_least(1.0)), Live,
        "steps per frame; dt = 1 / (fps * steps_per_frame)"),
    f("sim.duration", "s", "2.0", Float(Limits::POSITIVE), Live,
        "time simulated by `run` without --seconds or --steps"),
    f("sim.gravity", "m/s^2", "[0.0, -9.8, 0.0]", Vec3(Limits::ANY), Live, "acceleration of gravity"),
    f("sim.integrator", "", "\"verlet\"", Choice(INTEGRATORS), Live,
        "time integration method; xpbd splits each step into sim.substeps substeps, vbd sweeps sim.iterations times per step"),
    f("sim.substeps", "", "1", Int(Limits::closed(1.0, 1000.0)), Live,
        "xpbd only: substeps per step (Macklin et al. 2019, one constraint iteration each); other integrators ignore it"),
    f("sim.iterations", "", "10", Int(Limits::closed(1.0, 1000.0)), Live,
        "vbd only: Gauss-Seidel sweeps over the points per step; other integrators ignore it"),
    f("sim.provot", "", "true", Bool, Live, "Provot's pass: springs at most 10 % over rest length"),
    f("sim.provot_sweeps", "", "0", Int(Limits::closed(0.0, 2000.0)), Live,
        "Provot's Gauss-Seidel sweeps per step at most; 0 sweeps until every spring is within the bound (guaranteed), 1 is the course's single pass (the bound then reached or not: see max_strain)"),
    f("sim.provot_velocity", "", "\"course\"", Choice(PROVOT_VELOCITIES), Live,
        "course: Provot's corrections become velocity at the next step, as in the course; keep: the previous position moves with them, so they add none"),
    f("sim.seed", "", "1", Int(Limits::NON_NEGATIVE), Rebuild, "seed of the vertical orientation's jitter"),
];

/// The fields after the colliders' tables.
#[rustfmt::skip]
static TAIL_FIELDS: &[Field] = &[
    // [self_collision]
    f("self_collision.enabled", "", "false", Bool, Live, "points of the cloth repel each other"),
    f("self_collision.thickness", "m", "", Float(Limits::POSITIVE), Live,
        "points closer than 2 * thickness repel; when absent, cloth.thickness"),
    // [wind]
    f("wind.enabled", "", "false", Bool, Live, "time-varying wind on every triangle"),
    f("wind.strength", "", "500.0", Float(Limits::NON_NEGATIVE), Live, "scale of the wind direction"),
    // [tear]
    f("tear.enabled", "", "false", Bool, Live, "springs stretched past the threshold break"),
    f("tear.threshold", "", "2.0", Float(Limits::above(1.0)), Live,
        "a spring longer than threshold * rest breaks"),
    // [view]
    f("view.shader", "", "\"blinn_phong\"", Choice(SHADERS), Live, "the look"),
    f("view.yaw", "deg", "30.0", Float(Limits::ANY), Live, "camera angle around +y"),
    f("view.pitch", "deg", "20.0", Float(Limits::closed(-89.0, 89.0)), Live, "camera angle above the horizon"),
    f("view.fit", "", "true", Bool, Live,
        "frame the scene: place the camera (target and distance) so cloth and colliders fill the frame from yaw and pitch; a lab that sets distance and not fit is not framed"),
    f("view.distance", "m", "2.2", Float(Limits::POSITIVE), Live, "camera distance from the target (when fit is false)"),
    f("view.target", "m", "[0.5, 0.5, 0.0]", Vec3(Limits::ANY), Live, "point the camera orbits (when fit is false)"),
    f("view.fov", "deg", "50.0", Float(Limits::open(0.0, 180.0)), Live, "vertical field of view"),
    f("view.light_position", "m", "[0.5, 2.0, 2.0]", Vec3(Limits::ANY), Live, "point light position"),
    f("view.light_intensity", "", "[3.0, 3.0, 3.0]", Vec3(Limits::NON_NEGATIVE), Live, "point light RGB intensity"),
    f("view.cloth_color", "", "[0.8, 0.3, 0.3]", Vec3(Limits::UNIT), Live, "linear RGB"),
    f("view.background", "", "[0.08, 0.08, 0.1]", Vec3(Limits::UNIT), Live, "linear RGB"),
    f("view.collider_color", "", "[0.6, 0.6, 0.65]", Vec3(Limits::UNIT), Live, "linear RGB"),
    f("view.ka", "", "0.1", Float(Limits::NON_NEGATIVE), Live, "Blinn-Phong ambient coefficient"),
    f("view.ia", "", "1.0", Float(Limits::NON_NEGATIVE), Live, "Blinn-Phong ambient intensity"),
    f("view.kd", "", "1.0", Float(Limits::NON_NEGATIVE), Live, "Blinn-Phong diffuse coefficient"),
    f("view.ks", "", "0.8", Float(Limits::NON_NEGATIVE), Live, "Blinn-Phong specular coefficient"),
    f("view.shininess", "", "32.0", Float(Limits::POSITIVE), Live, "Blinn-Phong exponent"),
    f("view.show_ambient", "", "true", Bool, Live, "Blinn-Phong ambient term on"),
    f("view.show_diffuse", "", "true", Bool, Live, "Blinn-Phong diffuse term on"),
    f("view.show_specular", "", "true", Bool, Live, "Blinn-Phong specular term on"),
    f("view.normal_scale", "", "2.0", Float(Limits::NON_NEGATIVE), Live, "bump mapping strength"),
    f("view.height_scale", "", "0.1", Float(Limits::NON_NEGATIVE), Live, "displacement mapping strength"),
    f("view.sphere_lat", "", "32", Int(Limits::closed(3.0, 1024.0)), Live, "sphere mesh latitude bands"),
    f("view.sphere_lon", "", "32", Int(Limits::closed(3.0, 1024.0)), Live, "sphere mesh longitude bands"),
    f("view.texture", "", "", Path, Live, "image for the texture shader; when absent, a procedural one"),
    f("view.height_map", "", "", Path, Live,
        "image for bump and displacement; when absent, a procedural one"),
    f("view.cubemap", "", "", Cubemap, Live,
        "six images +x, -x, +y, -y, +z, -z for mirror; when absent, a procedural sky"),
    // [[check]]
    f("check.at", "s", "\"rest\"", At, Live, "when to check: seconds, or \"rest\""),
    f("check.expect", "", "", Text, Live, "the expectation, e.g. \"max_strain < 0.1\" (required)"),
];

/// Every field of the lab format, in file order: the colliders' fields come from their own files
/// (`sim/collide/`), in the registry's order.
pub fn fields() -> &'static [Field] {
    static FIELDS: LazyLock<Vec<Field>> = LazyLock::new(|| {
        HEAD_FIELDS
            .iter()
            .chain(Collider::fields())
            .chain(TAIL_FIELDS)
            .copied()
            .collect()
    });
    &FIELDS
}

/// The field at a dotted path without index (`cloth.ks`, `sphere.radius`).
pub fn field(path: &str) -> Option<&'static Field> {
    fields().iter().find(|f| f.path == path)
}

/// The fields of one table, in file order.
pub fn fields_of(table: &str) -> impl Iterator<Item = &'static Field> + Clone + '_ {
    fields().iter().filter(move |f| f.table() == table)
}

/// The allowed name closest to `name` (edit distance at most 2, or a prefix), for "did you mean".
pub fn closest<'a>(name: &str, allowed: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    allowed
        .into_iter()
        .map(|a| (edit_distance(name, a), a))
        .filter(|&(d, a)| {
            d <= 2.min(a.len() / 2).max(1) || (a.starts_with(name) && name.len() >= 3)
        })
        .min_by_key(|&(d, _)| d)
        .map(|(_, a)| a)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

/// `labs/reference.toml`: every field with its default, unit and doc, generated from this table.
pub fn reference_toml() -> String {
    let mut out = String::from(
        "# Every lab field with its default value, unit and meaning.\n\
         # GENERATED from engine/src/lab/schema.rs by `CLOTHLAB_BLESS=1 cargo test --test it lab_reference`;\n\
         # do not edit by hand. A commented-out key has no fixed default: its comment says what\n\
         # leaving it out means.\n",
    );
    for &table in TABLES.iter().chain(array_tables()) {
        let is_array = array_tables().contains(&table);
        out.push('\n');
        if table == "check" {
            // a check has no default expectation, so the example stays a comment
            out.push_str("# zero or more; evaluated by `clothlab check`\n# [[check]]\n");
        } else if is_array {
            out.push_str(&format!("# zero or more\n[[{table}]]\n"));
        } else {
            out.push_str(&format!("[{table}]\n"));
        }
        for field in fields_of(table) {
            let unit = if field.unit.is_empty() {
                String::new()
            } else {
                format!("{}; ", field.unit)
            };
            let limits = match field.kind {
                Float(l) | Int(l) | Vec3(l) if l != Limits::ANY => format!("; {}", l.describe()),
                Choice(names) => format!("; one of {}", names.join(", ")),
                _ => String::new(),
            };
            let comment = format!("# {unit}{}{limits}", field.doc);
            if field.default.is_empty() {
                out.push_str(&format!("# {} = ...  {comment}\n", field.key()));
            } else if table == "check" {
                out.push_str(&format!(
                    "# {} = {}  {comment}\n",
                    field.key(),
                    field.default
                ));
            } else {
                out.push_str(&format!("{} = {}  {comment}\n", field.key(), field.default));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_path_is_table_dot_key_and_unique() {
        let all = fields();
        for (i, f) in all.iter().enumerate() {
            assert!(
                TABLES.contains(&f.table()) || array_tables().contains(&f.table()),
                "{}",
                f.path
            );
            assert!(all[..i].iter().all(|g| g.path != f.path), "{}", f.path);
        }
    }

    #[test]
    fn name_lists_match_the_enums() {
        let integrators: Vec<_> = crate::lab::Integrator::ALL
            .iter()
            .map(|m| m.name())
            .collect();
        assert_eq!(integrators, INTEGRATORS);
        let shaders: Vec<_> = crate::lab::Shader::ALL.iter().map(|s| s.name()).collect();
        assert_eq!(shaders, SHADERS);
        let velocities: Vec<_> = crate::lab::ProvotVelocity::ALL
            .iter()
            .map(|v| v.name())
            .collect();
        assert_eq!(velocities, PROVOT_VELOCITIES);
    }

    #[test]
    fn limits_describe_and_reject() {
        assert_eq!(Limits::POSITIVE.violation(0.0).unwrap(), "must be > 0");
        assert_eq!(Limits::POSITIVE.violation(1e-9), None);
        assert_eq!(Limits::UNIT.violation(1.5).unwrap(), "must be in [0, 1]");
        assert_eq!(Limits::above(1.0).violation(1.0).unwrap(), "must be > 1");
        assert_eq!(Limits::open(0.0, 180.0).describe(), "in (0, 180)");
    }

    #[test]
    fn closest_suggests_typos_only() {
        let keys = ["ks", "width", "height", "density", "damping"];
        assert_eq!(closest("widht", keys), Some("width"));
        assert_eq!(closest("densty", keys), Some("density"));
        assert_eq!(closest("colour", keys), None);
    }
}
