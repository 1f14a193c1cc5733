//! Why rendering fails, and the environment the graphics stack is started in.

use std::fmt;
use std::path::PathBuf;

/// Why a frame could not be made.
#[derive(Clone, Debug, PartialEq)]
pub enum RenderError {
    /// No adapter at all (not even a software one).
    NoAdapter(String),
    /// The device could not be created or a GPU operation failed.
    Device(String),
    /// A WGSL file did not compile; line and column are 1-based (0 when unknown).
    Shader {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// An image named by the lab could not be used.
    Texture { path: PathBuf, message: String },
    /// The requested image size is zero or beyond the device's limit.
    Size { width: u32, height: u32, max: u32 },
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RenderError::NoAdapter(detail) => write!(
                f,
                "no graphics adapter found ({detail}); clothlab renders on the CPU with Mesa's \
                 software driver: install it with `apt-get install mesa-vulkan-drivers`"
            ),
            RenderError::Device(m) => write!(f, "graphics device: {m}"),
            RenderError::Shader {
                file,
                line,
                column,
                message,
            } => {
                if *line > 0 {
                    write!(f, "{file}:{line}:{column}: shader error: {message}")
                } else {
                    write!(f, "{file}: shader error: {message}")
                }
            }
            RenderError::Texture { path, message } => {
                write!(f, "texture {}: {message}", path.display())
            }
            RenderError::Size { width, height, max } => write!(
                f,
                "image size {width}×{height} is not possible: each side must be 1..={max} pixels"
            ),
        }
    }
}

impl std::error::Error for RenderError {}

/// Keeps the graphics stack from probing for a window system that an offscreen renderer never
/// uses: Mesa's Vulkan device-select layer connects to Wayland to rank devices, and without a
/// desktop session that prints `error: XDG_RUNTIME_DIR is invalid...` on every adapter query.
/// A user who picks a device through the layer (`MESA_VK_DEVICE_SELECT`) keeps it. Call before
/// any other thread starts: changing the environment races with threads reading it.
pub fn quiet_graphics_environment() {
    let set = |k: &str| std::env::var_os(k).is_some();
    if !set("MESA_VK_DEVICE_SELECT") && !set("NODEVICE_SELECT") {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

/// The backends to ask for: `WGPU_BACKEND` (a comma list: vulkan, gl, ...) when it names some,
/// every backend when it is unset or empty, and an error naming the variable when it names none.
pub(super) fn backends_from_env() -> Result<wgpu::Backends, RenderError> {
    match std::env::var("WGPU_BACKEND") {
        Ok(v) if !v.trim().is_empty() => match wgpu::Backends::from_env() {
            Some(b) if !b.is_empty() => Ok(b),
            _ => Err(RenderError::Device(format!(
                "WGPU_BACKEND={v} names no graphics backend; use vulkan, gl or a comma list"
            ))),
        },
        _ => Ok(wgpu::InstanceDescriptor::new_without_display_handle().backends),
    }
}
