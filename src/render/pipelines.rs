//! The render pipelines: one per look, the plain one for planes and the spring lines, over the
//! bind group layouts they share (per-frame globals and textures, per-object uniforms).

use super::mesh::{LineVertex, Vertex};
use super::{
    shaders, Globals, ObjectUniform, RenderError, ShaderSource, COLOR_FORMAT, DEPTH_FORMAT,
};
use crate::lab::Shader;

/// What `build` makes; `looks` is indexed like `Shader::ALL`.
pub(super) struct Pipelines {
    pub frame_layout: wgpu::BindGroupLayout,
    pub object_layout: wgpu::BindGroupLayout,
    pub looks: Vec<wgpu::RenderPipeline>,
    pub lines: wgpu::RenderPipeline,
    pub plain: wgpu::RenderPipeline,
}

/// Compiles every look from `source` and builds the pipelines.
pub(super) fn build(
    device: &wgpu::Device,
    source: &ShaderSource,
) -> Result<Pipelines, RenderError> {
    let uniform = |binding, visibility, dynamic: bool, size: usize| wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: dynamic,
            min_binding_size: std::num::NonZeroU64::new(size as u64),
        },
        count: None,
    };
    let both = wgpu::ShaderStages::VERTEX_FRAGMENT;
    let texture = |binding, dim| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: both,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: dim,
            multisampled: false,
        },
        count: None,
    };
    let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("frame"),
        entries: &[
            uniform(0, both, false, std::mem::size_of::<Globals>()),
            texture(1, wgpu::TextureViewDimension::D2),
            wgpu::BindGroupLayoutEntry {
                binding: 2,
                visibility: both,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
            texture(3, wgpu::TextureViewDimension::D2),
            texture(4, wgpu::TextureViewDimension::Cube),
        ],
    });
    let object_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("object"),
        entries: &[uniform(0, both, true, std::mem::size_of::<ObjectUniform>())],
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("clothlab"),
        bind_group_layouts: &[Some(&frame_layout), Some(&object_layout)],
        immediate_size: 0,
    });
    let vertex_attrs = wgpu::vertex_attr_array![
        0 => Float32x3, 1 => Float32x3, 2 => Float32x2, 3 => Float32x4
    ];
    let mesh_layout = wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<Vertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &vertex_attrs,
    };
    let line_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
    let line_layout = wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<LineVertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &line_attrs,
    };
    let pipeline = |module: &wgpu::ShaderModule,
                    vs: &str,
                    fs: &str,
                    buffers: &[Option<wgpu::VertexBufferLayout>],
                    topology| {
        // Springs are tested against the solids' depth but do not write it: a bending spring
        // and the two structural ones along it rasterise to slightly different depths, so
        // draw order (structural last) must decide which colour shows, not depth.
        let lines = topology == wgpu::PrimitiveTopology::LineList;
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(fs),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module,
                entry_point: Some(vs),
                compilation_options: Default::default(),
                buffers,
            },
            primitive: wgpu::PrimitiveState {
                topology,
                // Cloth is two-sided: no culling; shaders turn normals towards the eye.
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(!lines),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module,
                entry_point: Some(fs),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: COLOR_FORMAT,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        })
    };
    let mut looks = Vec::new();
    let mut lines = None;
    let mut plain = None;
    for &shader in Shader::ALL {
        let module = shaders::compile(device, source, shader)?;
        let tri = wgpu::PrimitiveTopology::TriangleList;
        looks.push(pipeline(
            &module,
            "vs_main",
            "fs_main",
            &[Some(mesh_layout.clone())],
            tri,
        ));
        if shader == Shader::Wireframe {
            plain = Some(pipeline(
                &module,
                "vs_main",
                "fs_plain",
                &[Some(mesh_layout.clone())],
                tri,
            ));
            lines = Some(pipeline(
                &module,
                "vs_line",
                "fs_line",
                &[Some(line_layout.clone())],
                wgpu::PrimitiveTopology::LineList,
            ));
        }
    }
    Ok(Pipelines {
        frame_layout,
        object_layout,
        looks,
        lines: lines.expect("Shader::ALL lists wireframe"),
        plain: plain.expect("Shader::ALL lists wireframe"),
    })
}
