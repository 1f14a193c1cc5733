//! What one solid collider gives the rest of clothlab: its lab table, its response, its depth, its
//! mesh and its place in a framed view. A shape's file implements [`Shape`] and [`ShapeTable`]; the
//! registry in `collide/mod.rs` lists the shapes once and every other module goes through it.

use glam::DVec3;

use super::Collider;
use crate::lab::schema::Field;
use crate::lab::{error::LabError, raw::Source, section::Section};
use crate::mesh::Mesh;
use crate::sim::Cloth;

/// One collider's behaviour, called once per collider (never per point: `collide` runs its own
/// monomorphic loop over the points).
pub trait Shape: std::fmt::Debug + Send + Sync {
    /// The lab's array table: `sphere` for `[[sphere]]`.
    fn table(&self) -> &'static str;
    /// The value of one key of its table as TOML (`Lab::get`, `Lab::to_toml`).
    fn value(&self, key: &str) -> Option<toml_edit::Value>;
    /// Moves every free point that ended inside back to the surface, with friction (PHYSICS.md).
    fn collide(&self, cloth: &mut Cloth);
    /// How deep `p` is inside (0 when outside or on the surface), metres.
    fn penetration(&self, p: DVec3) -> f64;
    /// The surface as triangles facing outwards; `lat` × `lon` is the resolution of curved parts
    /// (`view.sphere_lat`, `view.sphere_lon`); an infinite shape is cut to a square near `focus`.
    fn mesh(&self, lat: u32, lon: u32, focus: DVec3) -> Mesh;
    /// The shape shrunk for drawing, `h` being the cloth's grid spacing: the cloth's flat
    /// triangles between points resting on the surface cut into it, so a collider drawn at its
    /// true size shows through the cloth lying on it.
    fn inset(&self, h: f64) -> Collider;
    /// Adds what `view.fit` must keep in view to `points` (the cloth's points come first,
    /// `cloth` of them): by default the mesh's vertices.
    fn frame_points(&self, points: &mut Vec<DVec3>, cloth: usize, lat: u32, lon: u32) {
        let _ = cloth;
        let m = self.mesh(lat, lon, DVec3::ZERO);
        points.extend(
            m.vertices
                .iter()
                .map(|v| DVec3::from_array(v.position.map(f64::from))),
        );
    }
    /// Drawn plainly (ambient and diffuse in the collider colour) whatever the look.
    fn plain(&self) -> bool {
        false
    }
}

/// A shape's lab table: its name, its schema fields (units, defaults, limits) and how a table that
/// passed those limits becomes the shape (rules between its fields).
pub(crate) trait ShapeTable: Shape + Sized + Clone + PartialEq + Into<Collider> {
    const TABLE: &'static str;
    const FIELDS: &'static [Field];
    /// `t` is one `[[TABLE]]` with defaults filled in; errors name `src`'s file, line and column.
    fn read(t: &Section, src: &Source) -> Result<Self, LabError>;
}

/// Field readers for shape tables: TOML values as the lab writes them back.
pub(crate) fn float(x: f64) -> toml_edit::Value {
    toml_edit::Value::from(x)
}

pub(crate) fn vec3(v: [f64; 3]) -> toml_edit::Value {
    toml_edit::Value::Array(v.iter().copied().collect())
}
