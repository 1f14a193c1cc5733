//! Offscreen rendering with wgpu: one `Renderer` owns device, queue, pipelines and textures;
//! per frame it uploads the cloth mesh and colliders and reads the image back.

use crate::lab::ViewSpec;
use crate::sim::{Cloth, Collider};

/// What one frame shows.
pub struct FrameInput<'a> {
    pub cloth: &'a Cloth,
    pub colliders: &'a [Collider],
    pub view: &'a ViewSpec,
    pub width: u32,
    pub height: u32,
}

/// Owns the GPU device and everything created once.
pub struct Renderer {}

impl Renderer {
    /// Finds an adapter (software llvmpipe is fine) and builds every pipeline.
    pub fn new() -> Result<Renderer, String> {
        todo!("Renderer::new")
    }

    /// Renders one frame and reads it back as RGBA8.
    pub fn render(&mut self, frame: &FrameInput) -> Result<image::RgbaImage, String> {
        let _ = frame;
        todo!("Renderer::render")
    }
}
