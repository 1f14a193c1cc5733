//! The engine: cloth state, the scene it lives in, and the step pipeline. Knows nothing of
//! terminals or GPUs; every sink reads `Cloth` positions and `Stats`.

pub mod build;
pub mod cloth;
pub mod collide;
pub mod constraints;
pub mod forces;
pub mod grid;
pub mod integrate;
pub mod kernels;
pub mod model;
pub mod par;
pub mod run;
pub mod scene;
pub mod stats;
pub mod stencil;
pub mod stepper;
pub mod tear;
pub mod wind;

pub use cloth::{Cloth, SpringKind, Springs};
pub use kernels::vector_unit;
pub use scene::{Collider, Scene};
pub use stats::{Divergence, StageTimes, Stats};
pub use stepper::Stepper;
