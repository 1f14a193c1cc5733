//! Raw lab → validated [`Lab`]: fills defaults from the schema table, resolves units and paths, and
//! checks the rules between fields (pins inside the grid, grid size limit, plane normals, ...).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::raw::{RawLab, Source, Val};
use super::schema::DEFAULT_MAX_POINTS;
use super::section::Section;
use super::*;

/// The largest grid allowed, in points: `CLOTHLAB_MAX_POINTS` or 4,194,304.
pub fn max_points() -> usize {
    std::env::var("CLOTHLAB_MAX_POINTS")
        .ok()
        .and_then(|s| s.trim().replace('_', "").parse().ok())
        .unwrap_or(DEFAULT_MAX_POINTS)
}

/// Builds the validated lab. `base` is the folder relative paths are resolved against.
pub(crate) fn build(raw: &RawLab, src: &Source, base: Option<&Path>) -> Result<Lab, LabError> {
    let tables = Tables { raw };
    let cloth = cloth(&tables.single("cloth"), src)?;
    let sim = sim(&tables.single("sim"), src)?;
    let mut colliders = Vec::new();
    for &table in Collider::TABLES {
        for t in tables.many(table) {
            colliders.push(Collider::read(table, &t, src).expect("a collider's table")?);
        }
    }
    let sc = tables.single("self_collision");
    let self_collision = SelfCollisionSpec {
        enabled: sc.bool("enabled"),
        thickness: sc.opt_f64("thickness").unwrap_or(cloth.thickness),
    };
    let w = tables.single("wind");
    let wind = WindSpec {
        enabled: w.bool("enabled"),
        strength: w.f64("strength"),
    };
    let t = tables.single("tear");
    let tear = TearSpec {
        enabled: t.bool("enabled"),
        threshold: t.f64("threshold"),
    };
    let view = view(&tables.single("view"), base);
    let checks = checks(&tables.many("check"), src)?;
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

/// The raw lab's tables as [`Section`]s.
struct Tables<'a> {
    raw: &'a RawLab,
}

impl<'a> Tables<'a> {
    fn single(&self, table: &'static str) -> Section<'a> {
        Section {
            table,
            shown: table.to_string(),
            raw: self.raw.tables.get(table),
        }
    }

    /// An array of tables (`[[sphere]]`), each shown with its index.
    fn many(&self, table: &'static str) -> Vec<Section<'a>> {
        self.raw
            .arrays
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
    }
}

/// `[cloth]`: the grid within the point limit, the pins inside it and listed once.
fn cloth(c: &Section, src: &Source) -> Result<ClothSpec, LabError> {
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
    let orientation = match c.str("orientation").as_deref() {
        Some("horizontal") => Orientation::Horizontal,
        _ => Orientation::Vertical,
    };
    Ok(ClothSpec {
        width: c.f64("width"),
        height: c.f64("height"),
        nx,
        ny,
        orientation,
        pinned: pins(c, src, nx, ny)?,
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
    })
}

/// `cloth.pinned` on an `nx` × `ny` grid.
fn pins(c: &Section, src: &Source, nx: usize, ny: usize) -> Result<Vec<[usize; 2]>, LabError> {
    let Some(Val::Pins(pins)) = c.val("pinned") else {
        // the schema's documented default: the top row's two corners
        return Ok(vec![[0, ny - 1], [nx - 1, ny - 1]]);
    };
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
    Ok(pins.into_iter().map(|(p, _)| p).collect())
}

/// `[sim]`.
fn sim(s: &Section, src: &Source) -> Result<SimSpec, LabError> {
    Ok(SimSpec {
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
    })
}

/// `[view]`, its file names resolved against `base`; `fit` defaults to on unless a distance is
/// given.
fn view(v: &Section, base: Option<&Path>) -> ViewSpec {
    let resolve = |p: String| -> PathBuf {
        match base {
            Some(dir) => dir.join(p),
            None => PathBuf::from(p),
        }
    };
    ViewSpec {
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
    }
}

/// `[[check]]`s, each with its `expect`.
fn checks(tables: &[Section], src: &Source) -> Result<Vec<CheckSpec>, LabError> {
    let mut checks = Vec::new();
    for t in tables {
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
    Ok(checks)
}
