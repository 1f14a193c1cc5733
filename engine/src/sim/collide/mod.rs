//! Collisions: solid objects (one file per shape) and the cloth with itself.
//!
//! Every solid-object response moves a point that ended inside back to the surface and blends its
//! motion against its pre-step position (`cloth.prev`) by (1 − friction), the course's model.
//! Each solid shape lives in its own file behind [`shape::Shape`]; [`Collider`] is the registry
//! of them, the one list a new shape is added to.

pub mod capsule;
pub mod near_list;
pub mod oriented_box;
pub mod plane;
pub mod self_collision;
pub mod shape;
pub mod spatial_hash;
pub mod sphere;

pub use capsule::Capsule;
pub use near_list::NearList;
pub use oriented_box::OrientedBox;
pub use plane::Plane;
pub use shape::Shape;
pub(crate) use shape::ShapeTable;
pub use spatial_hash::SpatialHash;
pub use sphere::Sphere;

use glam::DVec3;

use crate::lab::schema::Field;
use crate::lab::{error::LabError, raw::Source, section::Section};
use crate::sim::{par, Cloth};

/// Defines [`Collider`], one variant per shape, in the order the lab lists their tables (and the
/// scene collides with them).
macro_rules! colliders {
    ($($variant:ident($shape:ty)),+ $(,)?) => {
        /// A solid object the cloth collides with.
        #[derive(Clone, Debug, PartialEq)]
        pub enum Collider {
            $($variant($shape),)+
        }

        $(impl From<$shape> for Collider {
            fn from(s: $shape) -> Collider {
                Collider::$variant(s)
            }
        }

        impl Member for $shape {
            fn of(c: &Collider) -> Option<&Self> {
                match c {
                    Collider::$variant(s) => Some(s),
                    #[allow(unreachable_patterns)]
                    _ => None,
                }
            }
        })+

        impl Collider {
            /// The shapes' array tables, in lab order.
            pub const TABLES: &'static [&'static str] = &[$(<$shape as ShapeTable>::TABLE,)+];

            /// The shape behind this collider.
            pub fn shape(&self) -> &dyn Shape {
                match self {
                    $(Collider::$variant(s) => s,)+
                }
            }

            /// Every shape's schema fields, in lab order.
            pub fn fields() -> impl Iterator<Item = &'static Field> {
                std::iter::empty()$(.chain(<$shape as ShapeTable>::FIELDS))+
            }

            /// Reads one `[[table]]` of a shape; None when `table` is not a shape's.
            pub(crate) fn read(
                table: &str,
                t: &Section,
                src: &Source,
            ) -> Option<Result<Collider, LabError>> {
                $(if table == <$shape as ShapeTable>::TABLE {
                    return Some(<$shape as ShapeTable>::read(t, src).map(Collider::from));
                })+
                None
            }
        }
    };
}

colliders! {
    Sphere(Sphere),
    Plane(Plane),
    Box(OrientedBox),
    Capsule(Capsule),
}

/// The shape type inside a [`Collider`] variant (`lab.shapes::<Sphere>()`).
pub trait Member {
    fn of(c: &Collider) -> Option<&Self>;
}

/// Collides every free point with every collider, in the scene's order.
///
/// One pass over the points per collider, each with its own monomorphic loop (a point still meets
/// the colliders in the scene's order, and points are independent, so this is the same as every
/// point meeting all colliders in turn).
pub fn collide_all(cloth: &mut Cloth, colliders: &[Collider]) {
    for c in colliders {
        c.shape().collide(cloth);
    }
}

/// `respond(position, pre-step position)` for every point that is not pinned.
#[inline(always)]
pub(crate) fn each_free_point(cloth: &mut Cloth, respond: impl Fn(&mut DVec3, DVec3) + Sync) {
    let (pinned, prev) = (&cloth.pinned, &cloth.prev);
    if !par::worth_it(cloth.pos.len()) {
        // its own loop, so `respond` is inlined into it (through `fill_in_place` it was a call
        // per point)
        for ((x, &last), &pinned) in cloth.pos.iter_mut().zip(prev).zip(pinned) {
            if !pinned {
                respond(x, last);
            }
        }
        return;
    }
    par::fill_in_place(&mut cloth.pos, |k, x| {
        if !pinned[k] {
            respond(x, prev[k]);
        }
    });
}

/// How deep `p` is inside `collider` (0 when outside or on the surface), metres. Tests and checks
/// use it to state "no point inside".
pub fn penetration(collider: &Collider, p: DVec3) -> f64 {
    collider.shape().penetration(p)
}
