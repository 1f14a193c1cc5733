//! The lab format: a validated `Lab` built from a TOML lab file (or a CS184 JSON scene).
//!
//! Flow: file text → `raw` (serde types with spans) → `validate` → [`Lab`]. Nothing downstream
//! re-checks a field. Units, defaults and limits of every field live in `schema` (one table; the
//! colliders' rows come from their files in `sim/collide/`).

mod access;
pub mod cs184;
pub mod edit;
pub(crate) mod error;
pub(crate) mod raw;
pub mod schema;
pub(crate) mod section;
mod validate;
pub use access::FieldPath;
pub use error::LabError;
pub use validate::max_points;

use crate::sim::collide::Member;
pub use crate::sim::collide::{Collider, OrientedBox, Plane, Sphere};

use std::path::{Path, PathBuf};

/// Which way the cloth grid lies at the start (PHYSICS.md, "The cloth").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orientation {
    /// In the xz plane at y = 1.
    Horizontal,
    /// In the xy plane, each point jittered in z by a seeded uniform value in [-0.001, 0.001].
    Vertical,
}

/// Time integration method (`sim.integrator`). All share one force model (`sim::integrate`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// The course's position Verlet with per-step percentage damping.
    Verlet,
    /// v += a·dt; x += v·dt, with per-spring damping (NVIDIA Warp's benchmark cloth).
    SymplecticEuler,
    /// Classic fourth-order Runge-Kutta (four force evaluations a step; for references).
    Rk4,
    /// Baraff & Witkin's linearly implicit Euler: one Newton step, preconditioned CG.
    ImplicitEuler,
    /// Extended position-based dynamics, one substep a step, one iteration a substep.
    Xpbd,
    /// Vertex Block Descent: per-point 3 × 3 Newton solves over a vertex colouring.
    Vbd,
}

impl Integrator {
    pub const ALL: &'static [Integrator] = &[
        Integrator::Verlet,
        Integrator::SymplecticEuler,
        Integrator::Rk4,
        Integrator::ImplicitEuler,
        Integrator::Xpbd,
        Integrator::Vbd,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Verlet => "verlet",
            Integrator::SymplecticEuler => "symplectic_euler",
            Integrator::Rk4 => "rk4",
            Integrator::ImplicitEuler => "implicit_euler",
            Integrator::Xpbd => "xpbd",
            Integrator::Vbd => "vbd",
        }
    }
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|m| m.name() == name)
    }
}

/// What a Provot correction does to the velocity (`sim.provot_velocity`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProvotVelocity {
    /// the correction moves x only, so the next step's velocity includes it (the course's way)
    Course,
    /// the previous position moves with the correction: it adds no velocity
    Keep,
}

impl ProvotVelocity {
    pub const ALL: &'static [ProvotVelocity] = &[ProvotVelocity::Course, ProvotVelocity::Keep];

    pub fn name(self) -> &'static str {
        match self {
            ProvotVelocity::Course => "course",
            ProvotVelocity::Keep => "keep",
        }
    }
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|m| m.name() == name)
    }
}

/// `[cloth]`: the grid, its springs and its material.
#[derive(Clone, Debug, PartialEq)]
pub struct ClothSpec {
    /// metres, along i
    pub width: f64,
    /// metres, along j
    pub height: f64,
    /// points along width
    pub nx: usize,
    /// points along height
    pub ny: usize,
    pub orientation: Orientation,
    /// grid indices [i, j] of points that never move
    pub pinned: Vec<[usize; 2]>,
    /// metres; collision offset for self-collision when `[self_collision]` gives none
    pub thickness: f64,
    /// N/m, spring constant
    pub ks: f64,
    /// bending springs use ks · bending_scale
    pub bending_scale: f64,
    /// g/cm² (the course's UI unit); mass per point = width·height·(density·10)/(nx·ny) kg
    pub density: f64,
    /// kg; when set, overrides density (Warp's benchmark gives mass per point)
    pub point_mass: Option<f64>,
    /// percent of velocity removed per step at the lab's dt (the course's model); every method
    /// applies it as the drag rate c = −ln(1 − damping/100)/dt (`sim::integrate::drag_rate`)
    pub damping: f64,
    /// N·s/m, damping along each spring (symplectic Euler; Warp's kd)
    pub spring_damping: f64,
    pub structural: bool,
    pub shearing: bool,
    pub bending: bool,
    /// metres, added to every point's initial position
    pub offset: [f64; 3],
}

/// `[sim]`: time stepping.
#[derive(Clone, Debug, PartialEq)]
pub struct SimSpec {
    /// frames per second
    pub fps: f64,
    /// steps per frame; dt = 1 / (fps · steps_per_frame)
    pub steps_per_frame: u32,
    /// seconds simulated by `run` when neither --seconds nor --steps is given
    pub duration: f64,
    /// m/s²
    pub gravity: [f64; 3],
    pub integrator: Integrator,
    /// XPBD substeps per step (one constraint iteration each)
    pub substeps: u32,
    /// VBD Gauss-Seidel sweeps per step
    pub iterations: u32,
    /// Provot's 10 % constraint pass on/off
    pub provot: bool,
    /// Provot's sweeps per step at most (0: until the bound holds)
    pub provot_sweeps: u32,
    /// whether Provot's corrections become velocity
    pub provot_velocity: ProvotVelocity,
    /// seed of the vertical-orientation jitter
    pub seed: u64,
}

impl SimSpec {
    /// Seconds per step.
    pub fn dt(&self) -> f64 {
        1.0 / (self.fps * self.steps_per_frame as f64)
    }
}

/// `[self_collision]`
#[derive(Clone, Debug, PartialEq)]
pub struct SelfCollisionSpec {
    pub enabled: bool,
    /// metres; points closer than 2·thickness repel
    pub thickness: f64,
}

/// `[wind]`
#[derive(Clone, Debug, PartialEq)]
pub struct WindSpec {
    pub enabled: bool,
    pub strength: f64,
}

/// `[tear]`
#[derive(Clone, Debug, PartialEq)]
pub struct TearSpec {
    pub enabled: bool,
    /// a spring longer than threshold · rest breaks
    pub threshold: f64,
}

/// The looks (`view.shader`), one WGSL file each in `shaders/`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shader {
    Wireframe,
    Normal,
    Diffuse,
    BlinnPhong,
    Texture,
    Bump,
    Displacement,
    Mirror,
    Comic,
}

impl Shader {
    pub const ALL: &'static [Shader] = &[
        Shader::Wireframe,
        Shader::Normal,
        Shader::Diffuse,
        Shader::BlinnPhong,
        Shader::Texture,
        Shader::Bump,
        Shader::Displacement,
        Shader::Mirror,
        Shader::Comic,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Shader::Wireframe => "wireframe",
            Shader::Normal => "normal",
            Shader::Diffuse => "diffuse",
            Shader::BlinnPhong => "blinn_phong",
            Shader::Texture => "texture",
            Shader::Bump => "bump",
            Shader::Displacement => "displacement",
            Shader::Mirror => "mirror",
            Shader::Comic => "comic",
        }
    }
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|s| s.name() == name)
    }
}

/// `[view]`: what the renderer reads. Camera is an orbit around `target`.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewSpec {
    pub shader: Shader,
    /// degrees around +y
    pub yaw: f64,
    /// degrees above the horizon
    pub pitch: f64,
    /// the renderer places the camera (target, distance) to frame the scene; the two below
    /// are then not used
    pub fit: bool,
    /// metres from target
    pub distance: f64,
    pub target: [f64; 3],
    /// vertical field of view, degrees
    pub fov: f64,
    pub light_position: [f64; 3],
    pub light_intensity: [f64; 3],
    /// linear RGB 0..1
    pub cloth_color: [f64; 3],
    pub background: [f64; 3],
    pub collider_color: [f64; 3],
    /// Blinn-Phong terms
    pub ka: f64,
    pub ia: f64,
    pub kd: f64,
    pub ks: f64,
    pub shininess: f64,
    pub show_ambient: bool,
    pub show_diffuse: bool,
    pub show_specular: bool,
    pub normal_scale: f64,
    pub height_scale: f64,
    /// sphere mesh resolution
    pub sphere_lat: u32,
    pub sphere_lon: u32,
    /// image paths, resolved relative to the lab file; None → procedural default
    pub texture: Option<PathBuf>,
    pub height_map: Option<PathBuf>,
    /// +x, -x, +y, -y, +z, -z
    pub cubemap: Option<[PathBuf; 6]>,
}

/// One `[[check]]` (scripted expectation); evaluated by `clothlab check`.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckSpec {
    /// seconds, or None for "rest"
    pub at: Option<f64>,
    /// e.g. "max_strain < 0.1"
    pub expect: String,
}

/// A validated lab: every field in range, units resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Lab {
    /// The file it was read from, if any (for messages and relative paths).
    pub source: Option<PathBuf>,
    pub cloth: ClothSpec,
    pub sim: SimSpec,
    /// every `[[sphere]]`, `[[plane]]`, ... in the registry's order of tables, each table's in
    /// file order (the order the scene collides with them)
    pub colliders: Vec<Collider>,
    pub self_collision: SelfCollisionSpec,
    pub wind: WindSpec,
    pub tear: TearSpec,
    pub view: ViewSpec,
    pub checks: Vec<CheckSpec>,
}

impl Lab {
    /// The same lab, marked as read from `source` (for comparing labs read from different files).
    pub fn with_source(mut self, source: Option<PathBuf>) -> Lab {
        self.source = source;
        self
    }

    /// The colliders of one shape, in file order (`lab.shapes::<Sphere>()`).
    pub fn shapes<T: Member>(&self) -> Vec<&T> {
        self.colliders.iter().filter_map(T::of).collect()
    }

    /// Mass of each point in kg (PHYSICS.md: width·height·density·10 / (nx·ny)).
    pub fn point_mass(&self) -> f64 {
        let c = &self.cloth;
        c.point_mass
            .unwrap_or(c.width * c.height * c.density * 10.0 / (c.nx * c.ny) as f64)
    }
}

/// The text of a lab or scene file; an unreadable file is a `LabError` naming it and the OS error.
pub fn read_text(path: &Path) -> Result<String, LabError> {
    std::fs::read_to_string(path).map_err(|e| LabError {
        file: path.display().to_string(),
        line: 0,
        column: 0,
        field: String::new(),
        message: format!("cannot read: {e}"),
    })
}

/// Reads a lab: `.json` files as CS184 scenes, anything else as a TOML lab.
pub fn load(path: &Path) -> Result<Lab, LabError> {
    let file = path.display().to_string();
    let text = read_text(path)?;
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let mut lab = if is_json {
        cs184::parse_json(&text, &file)?
    } else {
        access::parse_with_base(&text, &file, Some(path.parent().unwrap_or(Path::new(""))))?
    };
    lab.source = Some(path.to_path_buf());
    Ok(lab)
}

/// Parses TOML lab text; `file` names it in error messages. Relative paths stay as written.
pub fn parse_toml(text: &str, file: &str) -> Result<Lab, LabError> {
    access::parse_with_base(text, file, None)
}

/// The lab `clothlab` opens with no argument: `labs/pinned4.toml`, built in.
pub fn builtin() -> Lab {
    parse_toml(
        include_str!("../../../labs/pinned4.toml"),
        "labs/pinned4.toml",
    )
    .expect("the built-in lab is valid (tested)")
}

impl Default for Lab {
    /// The CS184 defaults (PHYSICS.md), a 50 × 50 vertical cloth pinned at its two top corners:
    /// an empty lab, so every value comes from the schema table.
    fn default() -> Self {
        parse_toml("", "<defaults>").expect("schema defaults are valid (tested)")
    }
}
