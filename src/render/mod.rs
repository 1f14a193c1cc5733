//! Offscreen rendering with wgpu: one `Renderer` owns device, queue, pipelines and textures;
//! per frame it uploads the cloth mesh (and colliders when they change) and reads the image back.
//!
//! Colour is computed in linear RGB and written to an sRGB target, so the returned image is
//! sRGB-encoded like any PNG. The look (`view.shader`) applies to the cloth and the solid
//! colliders; planes (`Shape::plain`) are drawn plain (ambient + diffuse in `collider_color`), as
//! in the course.

pub mod camera;
mod error;
mod framing;
pub use clothlab_engine::mesh;
mod pipelines;
pub mod shaders;
pub mod standard;
pub mod textures;

use glam::DVec3;

use crate::lab::{Shader, ViewSpec};
use crate::sim::{Cloth, Collider};
pub use camera::Camera;
use error::backends_from_env;
pub use error::{quiet_graphics_environment, RenderError};
pub use framing::scene_points;
use mesh::Mesh;
pub use shaders::ShaderSource;
use textures::{TextureImages, TextureSources};

/// What one frame shows.
pub struct FrameInput<'a> {
    pub cloth: &'a Cloth,
    pub colliders: &'a [Collider],
    pub view: &'a ViewSpec,
    pub width: u32,
    pub height: u32,
}

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Bytes between object slots of the dynamic uniform buffer (WebGPU's offset alignment).
const OBJECT_SLOT: u64 = 256;
/// Object slots: cloth, looked-at colliders, plain colliders.
const SLOT_CLOTH: u32 = 0;
const SLOT_SOLID: u32 = 1;
const SLOT_PLAIN: u32 = 2;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    light_position: [f32; 4],
    light_intensity: [f32; 4],
    coeffs: [f32; 4],
    params: [f32; 4],
    show: [f32; 4],
    viewport: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ObjectUniform {
    color: [f32; 4],
    flags: [f32; 4],
}

fn f4(v: [f64; 3], w: f32) -> [f32; 4] {
    [v[0] as f32, v[1] as f32, v[2] as f32, w]
}

fn flag(b: bool) -> f32 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// A vertex or index buffer that grows when a frame needs more room.
struct GrowBuffer {
    buffer: wgpu::Buffer,
    usage: wgpu::BufferUsages,
    label: &'static str,
}

impl GrowBuffer {
    fn new(device: &wgpu::Device, label: &'static str, usage: wgpu::BufferUsages) -> Self {
        let usage = usage | wgpu::BufferUsages::COPY_DST;
        GrowBuffer {
            buffer: Self::make(device, label, usage, 4096),
            usage,
            label,
        }
    }
    fn make(
        device: &wgpu::Device,
        label: &str,
        usage: wgpu::BufferUsages,
        size: u64,
    ) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    }
    fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, bytes: &[u8]) {
        let need = (bytes.len() as u64).max(4).next_multiple_of(4);
        if need > self.buffer.size() {
            self.buffer = Self::make(device, self.label, self.usage, need.next_power_of_two());
        }
        if !bytes.is_empty() {
            queue.write_buffer(&self.buffer, 0, bytes);
        }
    }
}

/// The colour and depth targets and the readback buffer for one image size.
struct Target {
    width: u32,
    height: u32,
    color: wgpu::TextureView,
    color_texture: wgpu::Texture,
    depth: wgpu::TextureView,
    readback: wgpu::Buffer,
    padded_row: u32,
}

/// Collider meshes uploaded once, rebuilt only when colliders or sphere resolution change.
struct ColliderMeshes {
    key: (Vec<Collider>, u32, u32, [u64; 3], u64),
    /// (vertex buffer, index buffer, index count, object slot)
    parts: Vec<(wgpu::Buffer, wgpu::Buffer, u32, u32)>,
}

struct LoadedTextures {
    sources: TextureSources,
    bind_group: wgpu::BindGroup,
}

/// Owns the GPU device and everything created once.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: String,
    globals: wgpu::Buffer,
    objects: wgpu::Buffer,
    objects_group: wgpu::BindGroup,
    frame_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    /// indexed like `Shader::ALL`
    looks: Vec<wgpu::RenderPipeline>,
    lines: wgpu::RenderPipeline,
    /// Planes (and nothing else): ambient + diffuse in the collider colour, whatever the look.
    plain: wgpu::RenderPipeline,
    textures: Option<LoadedTextures>,
    target: Option<Target>,
    cloth_vertices: GrowBuffer,
    cloth_indices: GrowBuffer,
    line_vertices: GrowBuffer,
    colliders: Option<ColliderMeshes>,
    framing: Option<framing::Framing>,
}

impl Renderer {
    /// Finds an adapter (software llvmpipe is fine) and builds every pipeline from the built-in
    /// shaders.
    pub fn new() -> Result<Renderer, RenderError> {
        Self::with_shaders(&ShaderSource::Embedded)
    }

    /// Like `new`, reading the WGSL files from `source`.
    pub fn with_shaders(source: &ShaderSource) -> Result<Renderer, RenderError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        desc.backends = backends_from_env()?;
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("clothlab"),
            required_features: wgpu::Features::empty(),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;

        let p = pipelines::build(&device, source)?;
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let objects = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("objects"),
            size: OBJECT_SLOT * 3,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let objects_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("objects"),
            layout: &p.object_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &objects,
                    offset: 0,
                    size: std::num::NonZeroU64::new(std::mem::size_of::<ObjectUniform>() as u64),
                }),
            }],
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("linear"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            address_mode_w: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });

        let vertex = wgpu::BufferUsages::VERTEX;
        Ok(Renderer {
            cloth_vertices: GrowBuffer::new(&device, "cloth vertices", vertex),
            cloth_indices: GrowBuffer::new(&device, "cloth indices", wgpu::BufferUsages::INDEX),
            line_vertices: GrowBuffer::new(&device, "spring lines", vertex),
            device,
            queue,
            adapter: format!("{} ({:?}, {:?})", info.name, info.device_type, info.backend),
            globals,
            objects,
            objects_group,
            frame_layout: p.frame_layout,
            sampler,
            looks: p.looks,
            lines: p.lines,
            plain: p.plain,
            textures: None,
            target: None,
            colliders: None,
            framing: None,
        })
    }

    /// The adapter in words, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Cpu, Gl)".
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Frames the scene again at the next frame (the TUI's `f`): a fitted view is otherwise
    /// chosen once, from the first frame of a scene, and kept while the cloth moves.
    pub fn reframe(&mut self) {
        self.framing = None;
    }

    /// The view a frame is drawn with: `frame.view`, or where `view.fit` places the camera.
    pub fn view_for(&mut self, frame: &FrameInput) -> ViewSpec {
        framing::view_for(&mut self.framing, frame)
    }

    /// Renders one frame and reads it back as RGBA8 (sRGB).
    pub fn render(&mut self, frame: &FrameInput) -> Result<image::RgbaImage, RenderError> {
        let max = self.device.limits().max_texture_dimension_2d;
        let (w, h) = (frame.width, frame.height);
        if w == 0 || h == 0 || w > max || h > max {
            return Err(RenderError::Size {
                width: w,
                height: h,
                max,
            });
        }
        let view = &self.view_for(frame);
        self.ensure_textures(view)?;
        self.ensure_target(w, h);
        self.ensure_colliders(frame.colliders, view, frame.cloth);
        self.write_uniforms(view, w, h);

        let wire = view.shader == Shader::Wireframe;
        let (cloth_count, line_count) = if wire {
            let lines = mesh::spring_lines(frame.cloth);
            self.line_vertices
                .upload(&self.device, &self.queue, bytemuck::cast_slice(&lines));
            (0, lines.len() as u32)
        } else {
            let m: Mesh = mesh::cloth_mesh(frame.cloth);
            self.cloth_vertices.upload(
                &self.device,
                &self.queue,
                bytemuck::cast_slice(&m.vertices),
            );
            self.cloth_indices
                .upload(&self.device, &self.queue, bytemuck::cast_slice(&m.indices));
            (m.indices.len() as u32, 0)
        };

        let target = self.target.as_ref().expect("ensured above");
        let frame_group = &self.textures.as_ref().expect("ensured above").bind_group;
        let look = &self.looks[Shader::ALL
            .iter()
            .position(|&s| s == view.shader)
            .expect("every shader has a pipeline")];
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        {
            let bg = view.background;
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("frame"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &target.color,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0],
                            g: bg[1],
                            b: bg[2],
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &target.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, frame_group, &[]);
            for (vb, ib, count, slot) in &self.colliders.as_ref().expect("ensured").parts {
                pass.set_pipeline(if *slot == SLOT_PLAIN {
                    &self.plain
                } else {
                    look
                });
                pass.set_bind_group(1, &self.objects_group, &[slot * OBJECT_SLOT as u32]);
                pass.set_vertex_buffer(0, vb.slice(..));
                pass.set_index_buffer(ib.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..*count, 0, 0..1);
            }
            pass.set_pipeline(look);
            pass.set_bind_group(1, &self.objects_group, &[SLOT_CLOTH * OBJECT_SLOT as u32]);
            if cloth_count > 0 {
                pass.set_vertex_buffer(0, self.cloth_vertices.buffer.slice(..));
                pass.set_index_buffer(
                    self.cloth_indices.buffer.slice(..),
                    wgpu::IndexFormat::Uint32,
                );
                pass.draw_indexed(0..cloth_count, 0, 0..1);
            }
            if line_count > 0 {
                pass.set_pipeline(&self.lines);
                pass.set_vertex_buffer(0, self.line_vertices.buffer.slice(..));
                pass.draw(0..line_count, 0..1);
            }
        }
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &target.color_texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &target.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(target.padded_row),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit([encoder.finish()]);
        self.read_back()
    }

    fn read_back(&self) -> Result<image::RgbaImage, RenderError> {
        let target = self.target.as_ref().expect("ensured");
        let slice = target.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Device(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Device(e.to_string()))?
            .map_err(|e| RenderError::Device(e.to_string()))?;
        let mut pixels = Vec::with_capacity((target.width * target.height * 4) as usize);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Device(e.to_string()))?;
            // Rows arrive padded to 256 bytes: keep only each row's pixels.
            for row in data.chunks(target.padded_row as usize) {
                pixels.extend_from_slice(&row[..(target.width * 4) as usize]);
            }
        }
        target.readback.unmap();
        image::RgbaImage::from_raw(target.width, target.height, pixels)
            .ok_or_else(|| RenderError::Device("readback size mismatch".into()))
    }

    fn write_uniforms(&self, view: &ViewSpec, w: u32, h: u32) {
        let cam = Camera::orbit(view, w, h);
        let g = Globals {
            view_proj: cam.view_proj.to_cols_array_2d(),
            eye: cam.eye.extend(1.0).to_array(),
            light_position: f4(view.light_position, 1.0),
            light_intensity: f4(view.light_intensity, 0.0),
            coeffs: [
                view.ka as f32,
                view.ia as f32,
                view.kd as f32,
                view.ks as f32,
            ],
            params: [
                view.shininess as f32,
                view.normal_scale as f32,
                view.height_scale as f32,
                0.0,
            ],
            show: [
                flag(view.show_ambient),
                flag(view.show_diffuse),
                flag(view.show_specular),
                0.0,
            ],
            viewport: [w as f32, h as f32, 0.0, 0.0],
        };
        self.queue
            .write_buffer(&self.globals, 0, bytemuck::bytes_of(&g));
        let displace = flag(view.shader == Shader::Displacement);
        // Planes are never displaced: they are drawn plain whatever the look.
        let slots = [
            (SLOT_CLOTH, view.cloth_color, displace),
            (SLOT_SOLID, view.collider_color, displace),
            (SLOT_PLAIN, view.collider_color, 0.0),
        ];
        for (slot, color, displaced) in slots {
            let o = ObjectUniform {
                color: f4(color, 1.0),
                flags: [0.0, displaced, 0.0, 0.0],
            };
            self.queue.write_buffer(
                &self.objects,
                slot as u64 * OBJECT_SLOT,
                bytemuck::bytes_of(&o),
            );
        }
    }

    fn ensure_target(&mut self, width: u32, height: u32) {
        if let Some(t) = &self.target {
            if t.width == width && t.height == height {
                return;
            }
        }
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let texture = |label, format, usage| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let color_texture = texture(
            "color",
            COLOR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let depth = texture(
            "depth",
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let padded_row = (width * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: padded_row as u64 * height as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        self.target = Some(Target {
            width,
            height,
            color: color_texture.create_view(&Default::default()),
            color_texture,
            depth: depth.create_view(&Default::default()),
            readback,
            padded_row,
        });
    }

    fn ensure_colliders(&mut self, colliders: &[Collider], view: &ViewSpec, cloth: &Cloth) {
        let focus = view.target.map(f64::to_bits);
        let inset = framing::collider_inset(cloth);
        let key = (
            colliders.to_vec(),
            view.sphere_lat,
            view.sphere_lon,
            focus,
            inset.to_bits(),
        );
        if self.colliders.as_ref().is_some_and(|c| c.key == key) {
            return;
        }
        let target = DVec3::from_array(view.target);
        let parts = colliders
            .iter()
            .map(|c| {
                let m = mesh::collider_mesh(
                    &framing::inset_collider(c, inset),
                    view.sphere_lat,
                    view.sphere_lon,
                    target,
                );
                let slot = if c.shape().plain() {
                    SLOT_PLAIN
                } else {
                    SLOT_SOLID
                };
                let buffer = |label, bytes: &[u8], usage| {
                    let b = self.device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some(label),
                        size: bytes.len() as u64,
                        usage: usage | wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    });
                    self.queue.write_buffer(&b, 0, bytes);
                    b
                };
                let vb = buffer(
                    "collider vertices",
                    bytemuck::cast_slice(&m.vertices),
                    wgpu::BufferUsages::VERTEX,
                );
                let ib = buffer(
                    "collider indices",
                    bytemuck::cast_slice(&m.indices),
                    wgpu::BufferUsages::INDEX,
                );
                (vb, ib, m.indices.len() as u32, slot)
            })
            .collect();
        self.colliders = Some(ColliderMeshes { key, parts });
    }

    fn ensure_textures(&mut self, view: &ViewSpec) -> Result<(), RenderError> {
        let sources = TextureSources::of(view);
        if self.textures.as_ref().is_some_and(|t| t.sources == sources) {
            return Ok(());
        }
        let images = TextureImages::load(&sources)?;
        let upload = |img: &image::RgbaImage, layers: &[&image::RgbaImage], format, dim| {
            let texture = self.device.create_texture(&wgpu::TextureDescriptor {
                label: None,
                size: wgpu::Extent3d {
                    width: img.width(),
                    height: img.height(),
                    depth_or_array_layers: layers.len() as u32,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            });
            for (z, layer) in layers.iter().enumerate() {
                self.queue.write_texture(
                    wgpu::TexelCopyTextureInfo {
                        texture: &texture,
                        mip_level: 0,
                        origin: wgpu::Origin3d {
                            x: 0,
                            y: 0,
                            z: z as u32,
                        },
                        aspect: wgpu::TextureAspect::All,
                    },
                    layer.as_raw(),
                    wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(4 * layer.width()),
                        rows_per_image: Some(layer.height()),
                    },
                    wgpu::Extent3d {
                        width: layer.width(),
                        height: layer.height(),
                        depth_or_array_layers: 1,
                    },
                );
            }
            texture.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(dim),
                ..Default::default()
            })
        };
        let d2 = wgpu::TextureViewDimension::D2;
        let color = upload(&images.color, &[&images.color], COLOR_FORMAT, d2);
        // Heights are data, not colour: no sRGB decoding.
        let height = upload(
            &images.height,
            &[&images.height],
            wgpu::TextureFormat::Rgba8Unorm,
            d2,
        );
        let faces: Vec<&image::RgbaImage> = images.cube.iter().collect();
        let cube = upload(
            &images.cube[0],
            &faces,
            COLOR_FORMAT,
            wgpu::TextureViewDimension::Cube,
        );
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame"),
            layout: &self.frame_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.globals.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&color),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(&height),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::TextureView(&cube),
                },
            ],
        });
        self.textures = Some(LoadedTextures {
            sources,
            bind_group,
        });
        Ok(())
    }
}
