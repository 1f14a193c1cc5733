//! Sinks: half-block terminal images, PNG/GIF files, JSON; every file is written atomically.

pub mod atomic;
pub mod halfblock;
pub mod image_out;
