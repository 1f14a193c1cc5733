//! wgpu's per-frame work without draws: N submissions on one device, each variant doing one more
//! thing (write_buffer, a clearing pass, a readback with map/unmap), with the resident memory after
//! each variant's frames. None grows on lavapipe or GL: what leaked in issue 23 was the driver's
//! handling of a fragment shader (see examples/render_memory.rs and docs/decisions.md).
//!
//! cargo run --release --features probes --example vulkan_submit_memory -- [FRAMES]   (WGPU_BACKEND=vulkan|gl)

fn rss_mb() -> f64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: f64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.0);
    pages * 4096.0 / 1e6
}

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(200);
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&Default::default())).unwrap();
    let (device, queue) = pollster::block_on(adapter.request_device(&Default::default())).unwrap();
    println!("adapter: {:?}", adapter.get_info());
    let size = wgpu::Extent3d {
        width: 64,
        height: 64,
        depth_or_array_layers: 1,
    };
    let tex = device.create_texture(&wgpu::TextureDescriptor {
        label: None,
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba8UnormSrgb,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let view = tex.create_view(&Default::default());
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: 256 * 64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let uniform = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: 256,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let wait = || device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    let variants: [(&str, &dyn Fn()); 5] = [
        ("empty encoder, submit, wait", &|| {
            let enc = device.create_command_encoder(&Default::default());
            queue.submit([enc.finish()]);
            wait();
        }),
        ("write_buffer, empty submit, wait", &|| {
            queue.write_buffer(&uniform, 0, &[0u8; 256]);
            let enc = device.create_command_encoder(&Default::default());
            queue.submit([enc.finish()]);
            wait();
        }),
        ("clearing render pass, submit, wait", &|| {
            let mut enc = device.create_command_encoder(&Default::default());
            enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: None,
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            queue.submit([enc.finish()]);
            wait();
        }),
        ("copy to buffer, submit, map, wait, unmap", &|| {
            let mut enc = device.create_command_encoder(&Default::default());
            enc.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: &tex,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: &readback,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(256),
                        rows_per_image: Some(64),
                    },
                },
                size,
            );
            queue.submit([enc.finish()]);
            readback.slice(..).map_async(wgpu::MapMode::Read, |_| {});
            wait();
            readback.unmap();
        }),
        ("nothing submitted, wait only", &|| {
            wait();
        }),
    ];
    for (name, f) in variants {
        f();
        let before = rss_mb();
        for _ in 0..frames {
            f();
        }
        let after = rss_mb();
        println!(
            "{name:45} {before:8.1} -> {after:8.1} MB  ({:6.1} kB a frame)",
            (after - before) * 1e3 / frames as f64
        );
    }
}
