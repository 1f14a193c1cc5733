//! The lab format: a validated `Lab` built from a TOML lab file (or a CS184 JSON scene).
//!
//! Flow: file text → `raw` (serde types with spans) → `validate` → [`Lab`]. Nothing downstream
//! re-checks a field. Units, defaults and limits of every field live in `schema` (one table).

mod error;
pub mod schema;
pub use error::LabError;

use std::path::{Path, PathBuf};

/// Which way the cloth grid lies at the start (PHYSICS.md, "The cloth").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orientation {
    /// In the xz plane at y = 1.
    Horizontal,
    /// In the xy plane, each point jittered in z by a seeded uniform value in [-0.001, 0.001].
    Vertical,
}

/// Time integration method (`sim.integrator`). More arrive with the methods study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// The course's position Verlet with per-step percentage damping.
    Verlet,
    /// v += a·dt; x += v·dt, with per-spring damping (NVIDIA Warp's benchmark cloth).
    SymplecticEuler,
}

impl Integrator {
    pub const ALL: &'static [Integrator] = &[Integrator::Verlet, Integrator::SymplecticEuler];
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Verlet => "verlet",
            Integrator::SymplecticEuler => "symplectic_euler",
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
    /// percent of velocity removed per step (Verlet; the course's model)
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
    /// Provot's 10 % constraint pass on/off
    pub provot: bool,
    /// seed of the vertical-orientation jitter
    pub seed: u64,
}

impl SimSpec {
    /// Seconds per step.
    pub fn dt(&self) -> f64 {
        1.0 / (self.fps * self.steps_per_frame as f64)
    }
}

/// `[[sphere]]`
#[derive(Clone, Debug, PartialEq)]
pub struct SphereSpec {
    pub origin: [f64; 3],
    pub radius: f64,
    pub friction: f64,
}

/// `[[plane]]`
#[derive(Clone, Debug, PartialEq)]
pub struct PlaneSpec {
    pub point: [f64; 3],
    /// unit length after validation
    pub normal: [f64; 3],
    pub friction: f64,
}

/// `[[box]]`: an oriented box.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxSpec {
    pub center: [f64; 3],
    pub half_extents: [f64; 3],
    /// degrees, Euler angles applied in x, then y, then z order
    pub rotation: [f64; 3],
    pub friction: f64,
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
    pub spheres: Vec<SphereSpec>,
    pub planes: Vec<PlaneSpec>,
    pub boxes: Vec<BoxSpec>,
    pub self_collision: SelfCollisionSpec,
    pub wind: WindSpec,
    pub tear: TearSpec,
    pub view: ViewSpec,
    pub checks: Vec<CheckSpec>,
}

impl Lab {
    /// Mass of each point in kg (PHYSICS.md: width·height·density·10 / (nx·ny)).
    pub fn point_mass(&self) -> f64 {
        let c = &self.cloth;
        c.point_mass
            .unwrap_or(c.width * c.height * c.density * 10.0 / (c.nx * c.ny) as f64)
    }
}

/// Reads a lab: `.json` files as CS184 scenes, anything else as a TOML lab.
pub fn load(path: &Path) -> Result<Lab, LabError> {
    let _ = path;
    todo!("lab::load")
}

/// Parses TOML lab text; `file` names it in error messages.
pub fn parse_toml(text: &str, file: &str) -> Result<Lab, LabError> {
    let _ = (text, file);
    todo!("lab::parse_toml")
}

impl Default for Lab {
    /// The CS184 defaults (PHYSICS.md), a 50 × 50 vertical cloth pinned at its two top corners.
    fn default() -> Self {
        Lab {
            source: None,
            cloth: ClothSpec {
                width: 1.0,
                height: 1.0,
                nx: 50,
                ny: 50,
                orientation: Orientation::Vertical,
                pinned: vec![[0, 49], [49, 49]],
                thickness: 0.0095,
                ks: 5000.0,
                bending_scale: 0.2,
                density: 15.0,
                point_mass: None,
                damping: 0.2,
                spring_damping: 0.0,
                structural: true,
                shearing: true,
                bending: true,
                offset: [0.0; 3],
            },
            sim: SimSpec {
                fps: 90.0,
                steps_per_frame: 30,
                duration: 2.0,
                gravity: [0.0, -9.8, 0.0],
                integrator: Integrator::Verlet,
                provot: true,
                seed: 1,
            },
            spheres: vec![],
            planes: vec![],
            boxes: vec![],
            self_collision: SelfCollisionSpec {
                enabled: false,
                thickness: 0.0095,
            },
            wind: WindSpec {
                enabled: false,
                strength: 500.0,
            },
            tear: TearSpec {
                enabled: false,
                threshold: 2.0,
            },
            view: ViewSpec {
                shader: Shader::BlinnPhong,
                yaw: 30.0,
                pitch: 20.0,
                distance: 2.2,
                target: [0.5, 0.5, 0.0],
                fov: 50.0,
                light_position: [0.5, 2.0, 2.0],
                light_intensity: [3.0, 3.0, 3.0],
                cloth_color: [0.8, 0.3, 0.3],
                background: [0.08, 0.08, 0.1],
                collider_color: [0.6, 0.6, 0.65],
                ka: 0.1,
                ia: 1.0,
                kd: 1.0,
                ks: 0.8,
                shininess: 32.0,
                show_ambient: true,
                show_diffuse: true,
                show_specular: true,
                normal_scale: 2.0,
                height_scale: 0.1,
                sphere_lat: 32,
                sphere_lon: 32,
                texture: None,
                height_map: None,
                cubemap: None,
            },
            checks: vec![],
        }
    }
}

impl Lab {
    /// The value of a schema field as TOML text (`cloth.ks` → "5000.0"); `sphere.radius` style
    /// paths take an index, `sphere[0].radius`. None for an unknown path.
    pub fn get(&self, path: &str) -> Option<String> {
        let _ = path;
        todo!("Lab::get")
    }

    /// Sets a field from TOML text with the same validation as the file (`--set`, the TUI editor,
    /// sweeps). On error the lab is unchanged.
    pub fn set(&mut self, path: &str, value: &str) -> Result<(), LabError> {
        let _ = (path, value);
        todo!("Lab::set")
    }
}
