//! Raw lab → validated [`Lab`]: fills defaults from the schema table, resolves units and paths, and
//! checks the rules between fields (pins inside the grid, grid size limit, plane normals, ...).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::raw::{default_val, RawLab, RawTable, Source, Span, Val};
use super::schema::{self, DEFAULT_MAX_POINTS};
use super::*;

/// One table being read: its values as written, falling back to the schema's defaults.
pub(crate) struct Section<'a> {
    table: &'static str,
    /// `sphere[1]` for array tables
    shown: String,
    raw: Option<&'a RawTable>,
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

/// The largest grid allowed, in points: `CLOTHLAB_MAX_POINTS` or 4,194,304.
pub fn max_points() -> usize {
    std::env::var("CLOTHLAB_MAX_POINTS")
        .ok()
        .and_then(|s| s.trim().replace('_', "").parse().ok())
        .unwrap_or(DEFAULT_MAX_POINTS)
}

/// Builds the validated lab. `base` is the folder relative paths are resolved against.
pub(crate) fn build(raw: &RawLab, src: &Source, base: Option<&Path>) -> Result<Lab, LabError> {
    let single = |table: &'static str| Section {
        table,
        shown: table.to_string(),
        raw: raw.tables.get(table),
    };
    let many = |table: &'static str| -> Vec<Section> {
        raw.arrays
            .get(table)
            .map(|list| {
                list.iter()
                    .enumerate()
                    .map(|(i, t)| Section {
                        table,
                        shown: format!("{table}[{i}]"),
                        raw: Some(t),
                    })
                    .collect()
            })
            .unwrap_or_default()
    };
    let resolve = |p: String| -> PathBuf {
        match base {
            Some(dir) => dir.join(p),
            None => PathBuf::from(p),
        }
    };

    let c = single("cloth");
    let (nx, ny) = (c.int("nx") as usize, c.int("ny") as usize);
    let limit = max_points();
    if nx.checked_mul(ny).is_none_or(|n| n > limit) {
        let key = if c.given("nx") { "nx" } else { "ny" };
        return Err(src.error(
            &c.span(key),
            c.path(key),
            format!(
                "a {nx} × {ny} grid has {} points, over the limit of {limit}; \
                 set CLOTHLAB_MAX_POINTS to raise it",
                nx as u128 * ny as u128
            ),
        ));
    }
    let pinned = match c.val("pinned") {
        Some(Val::Pins(pins)) => {
            let mut seen = HashSet::new();
            for ([i, j], span) in &pins {
                if *i >= nx || *j >= ny {
                    return Err(src.error(
                        span,
                        c.path("pinned"),
                        format!(
                            "pin [{i}, {j}] is outside the {nx} × {ny} grid \
                             (i in 0..={}, j in 0..={})",
                            nx - 1,
                            ny - 1
                        ),
                    ));
                }
                if !seen.insert([*i, *j]) {
                    return Err(src.error(
                        span,
                        c.path("pinned"),
                        format!("pin [{i}, {j}] is listed twice"),
                    ));
                }
            }
            pins.into_iter().map(|(p, _)| p).collect()
        }
        // the schema's documented default: the top row's two corners
        _ => vec![[0, ny - 1], [nx - 1, ny - 1]],
    };
    let orientation = match c.str("orientation").as_deref() {
        Some("horizontal") => Orientation::Horizontal,
        _ => Orientation::Vertical,
    };
    let cloth = ClothSpec {
        width: c.f64("width"),
        height: c.f64("height"),
        nx,
        ny,
        orientation,
        pinned,
        thickness: c.f64("thickness"),
        ks: c.f64("ks"),
        bending_scale: c.f64("bending_scale"),
        density: c.f64("density"),
        point_mass: c.opt_f64("point_mass"),
        damping: c.f64("damping"),
        spring_damping: c.f64("spring_damping"),
        structural: c.bool("structural"),
        shearing: c.bool("shearing"),
        bending: c.bool("bending"),
        offset: c.vec3("offset"),
    };

    let s = single("sim");
    let sim = SimSpec {
        fps: s.f64("fps"),
        steps_per_frame: u32::try_from(s.int("steps_per_frame")).map_err(|_| {
            src.error(
                &s.span("steps_per_frame"),
                s.path("steps_per_frame"),
                format!("must be <= {}", u32::MAX),
            )
        })?,
        duration: s.f64("duration"),
        gravity: s.vec3("gravity"),
        integrator: Integrator::from_name(&s.str("integrator").unwrap_or_default())
            .expect("schema lists the integrators"),
        // the schema caps both at 1000, so the casts are exact
        substeps: s.int("substeps") as u32,
        iterations: s.int("iterations") as u32,
        provot: s.bool("provot"),
        // the schema caps it at 2000, so the cast is exact
        provot_sweeps: s.int("provot_sweeps") as u32,
        provot_velocity: ProvotVelocity::from_name(&s.str("provot_velocity").unwrap_or_default())
            .expect("schema lists the Provot velocity choices"),
        seed: s.int("seed") as u64,
    };

    let mut colliders = Vec::new();
    for &table in Collider::TABLES {
        for t in many(table) {
            colliders.push(Collider::read(table, &t, src).expect("a collider's table")?);
        }
    }

    let sc = single("self_collision");
    let self_collision = SelfCollisionSpec {
        enabled: sc.bool("enabled"),
        thickness: sc.opt_f64("thickness").unwrap_or(cloth.thickness),
    };
    let w = single("wind");
    let wind = WindSpec {
        enabled: w.bool("enabled"),
        strength: w.f64("strength"),
    };
    let t = single("tear");
    let tear = TearSpec {
        enabled: t.bool("enabled"),
        threshold: t.f64("threshold"),
    };

    let v = single("view");
    let view = ViewSpec {
        shader: Shader::from_name(&v.str("shader").unwrap_or_default())
            .expect("schema lists the shaders"),
        yaw: v.f64("yaw"),
        pitch: v.f64("pitch"),
        fit: if v.given("fit") {
            v.bool("fit")
        } else {
            !v.given("distance")
        },
        distance: v.f64("distance"),
        target: v.vec3("target"),
        fov: v.f64("fov"),
        light_position: v.vec3("light_position"),
        light_intensity: v.vec3("light_intensity"),
        cloth_color: v.vec3("cloth_color"),
        background: v.vec3("background"),
        collider_color: v.vec3("collider_color"),
        ka: v.f64("ka"),
        ia: v.f64("ia"),
        kd: v.f64("kd"),
        ks: v.f64("ks"),
        shininess: v.f64("shininess"),
        show_ambient: v.bool("show_ambient"),
        show_diffuse: v.bool("show_diffuse"),
        show_specular: v.bool("show_specular"),
        normal_scale: v.f64("normal_scale"),
        height_scale: v.f64("height_scale"),
        sphere_lat: v.int("sphere_lat") as u32,
        sphere_lon: v.int("sphere_lon") as u32,
        texture: v.str("texture").map(resolve),
        height_map: v.str("height_map").map(resolve),
        cubemap: match v.val("cubemap") {
            Some(Val::Cubemap(names)) => Some(names.map(resolve)),
            _ => None,
        },
    };

    let mut checks = Vec::new();
    for t in many("check") {
        let Some(expect) = t.str("expect") else {
            return Err(src.error(
                &t.raw.and_then(|r| r.span.clone()),
                t.path("expect"),
                "missing; every [[check]] needs one, e.g. expect = \"max_strain < 0.1\"",
            ));
        };
        let at = match t.val("at") {
            Some(Val::At(at)) => at,
            other => panic!("check.at: schema says seconds or rest, got {other:?}"),
        };
        checks.push(CheckSpec { at, expect });
    }

    Ok(Lab {
        source: None,
        cloth,
        sim,
        colliders,
        self_collision,
        wind,
        tear,
        view,
        checks,
    })
}
