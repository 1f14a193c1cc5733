//! Sinks: half-block terminal images, PNG/GIF files, OBJ/PLY meshes, the run record (JSON),
//! number formatting, text drawn into images and the progress line; every file is written
//! atomically.

pub use clothlab_engine::atomic;
pub mod halfblock;
pub mod image_out;
pub mod mesh_export;
pub mod num;
pub mod progress;
pub mod record;
pub mod text;
