//! Loading and compiling the WGSL looks: each look's file is compiled after `common.wgsl`
//! (shared uniforms, vertex shader, lighting), and a compile error is reported against the file
//! and line it came from, not the concatenation.

use std::path::PathBuf;

use super::RenderError;
use crate::lab::Shader;

/// The file holding the code every look shares.
pub const COMMON_FILE: &str = "common.wgsl";

/// Where the WGSL text comes from.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum ShaderSource {
    /// The files of `shaders/`, built into the binary.
    #[default]
    Embedded,
    /// A folder with the same file names, read at start-up (shader development, tests).
    Dir(PathBuf),
}

/// The file name of a look's WGSL.
pub fn file_name(shader: Shader) -> String {
    format!("{}.wgsl", shader.name())
}

fn embedded(file: &str) -> Option<&'static str> {
    Some(match file {
        "common.wgsl" => include_str!("../../shaders/common.wgsl"),
        "wireframe.wgsl" => include_str!("../../shaders/wireframe.wgsl"),
        "normal.wgsl" => include_str!("../../shaders/normal.wgsl"),
        "diffuse.wgsl" => include_str!("../../shaders/diffuse.wgsl"),
        "blinn_phong.wgsl" => include_str!("../../shaders/blinn_phong.wgsl"),
        "texture.wgsl" => include_str!("../../shaders/texture.wgsl"),
        "bump.wgsl" => include_str!("../../shaders/bump.wgsl"),
        "displacement.wgsl" => include_str!("../../shaders/displacement.wgsl"),
        "mirror.wgsl" => include_str!("../../shaders/mirror.wgsl"),
        "comic.wgsl" => include_str!("../../shaders/comic.wgsl"),
        _ => return None,
    })
}

impl ShaderSource {
    /// The text of one file (`common.wgsl` or a look's file), and the path to show in messages.
    pub fn read(&self, file: &str) -> Result<(String, String), RenderError> {
        match self {
            ShaderSource::Embedded => embedded(file)
                .map(|t| (t.to_string(), format!("shaders/{file}")))
                .ok_or_else(|| RenderError::Device(format!("no built-in shader {file}"))),
            ShaderSource::Dir(dir) => {
                let path = dir.join(file);
                let shown = path.display().to_string();
                std::fs::read_to_string(&path)
                    .map(|t| (t, shown.clone()))
                    .map_err(|e| RenderError::Shader {
                        file: shown,
                        line: 0,
                        column: 0,
                        message: e.to_string(),
                    })
            }
        }
    }
}

/// Compiles `common.wgsl` followed by the look's file; errors name the file and line.
pub fn compile(
    device: &wgpu::Device,
    source: &ShaderSource,
    shader: Shader,
) -> Result<wgpu::ShaderModule, RenderError> {
    let (common, common_path) = source.read(COMMON_FILE)?;
    let (look, look_path) = source.read(&file_name(shader))?;
    // The look starts on the line after common's last: map reported lines back by that count.
    let common = if common.ends_with('\n') {
        common
    } else {
        common + "\n"
    };
    let common_lines = common.lines().count() as u32;
    let text = format!("{common}{look}");
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(shader.name()),
        source: wgpu::ShaderSource::Wgsl(text.into()),
    });
    let info = pollster::block_on(module.get_compilation_info());
    let scoped = pollster::block_on(scope.pop());
    let first_error = info
        .messages
        .iter()
        .find(|m| m.message_type == wgpu::CompilationMessageType::Error);
    if let Some(m) = first_error {
        let (line, column) = m
            .location
            .map(|l| (l.line_number, l.line_position))
            .unwrap_or((0, 0));
        // The combined text is common, a newline, then the look: map the line back to its file.
        let (file, line) = if line > common_lines {
            (look_path, line - common_lines)
        } else {
            (common_path, line)
        };
        return Err(RenderError::Shader {
            file,
            line: line as usize,
            column: column as usize,
            message: first_error_line(&m.message),
        });
    }
    if let Some(e) = scoped {
        return Err(RenderError::Shader {
            file: look_path,
            line: 0,
            column: 0,
            message: e.to_string(),
        });
    }
    Ok(module)
}

/// naga's message repeats the location against the combined text ("┌─ wgsl:132:35") and quotes
/// the source: keep only the sentence saying what is wrong.
fn first_error_line(message: &str) -> String {
    let line = message
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .unwrap_or("");
    match line.find("error: ") {
        Some(k) => line[k + "error: ".len()..].to_string(),
        None => line.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_text_keeps_only_what_is_wrong() {
        let naga = "\nShader 'diffuse' parsing error: expected expression, found \";\"\n    ┌─ wgsl:132:35\n";
        assert_eq!(first_error_line(naga), "expected expression, found \";\"");
    }

    #[test]
    fn every_look_has_a_built_in_file() {
        for &s in Shader::ALL {
            let (text, shown) = ShaderSource::Embedded.read(&file_name(s)).unwrap();
            assert!(text.contains("fn fs_main"), "{shown}");
        }
    }
}
