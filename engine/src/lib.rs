//! clothlab's engine: the lab (config) → the scene and the cloth → the step pipeline, and the
//! meshes of what it simulates. Everything a sink shows (frames, statistics, files) starts here;
//! nothing here knows of a terminal, a GPU or a chart.

pub mod atomic;
pub mod lab;
pub mod mesh;
pub mod sim;
