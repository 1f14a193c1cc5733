//! The images the looks sample: the colour texture (`texture`), the height map (`bump`,
//! `displacement`) and the six-face environment cube map (`mirror`). A lab may name image files;
//! without them procedural defaults are generated here. A named file that cannot be read is an
//! error naming it, never silently replaced.

use std::path::{Path, PathBuf};

use image::{Rgba, RgbaImage};

use super::RenderError;
use crate::lab::ViewSpec;

/// Side of the procedural colour texture and height map, texels.
pub const DEFAULT_SIZE: u32 = 256;
/// Side of each procedural cube-map face, texels.
pub const CUBE_FACE_SIZE: u32 = 64;

/// The colour of each procedural cube-map face at its centre, linear RGB, in the order
/// +x, −x, +y, −y, +z, −z: a room with walls of clearly different hues, a sky-blue ceiling and a
/// brown floor, so a reflection tells which way it points.
pub const CUBE_FACE_COLORS: [[f32; 3]; 6] = [
    [0.85, 0.12, 0.08],
    [0.05, 0.6, 0.65],
    [0.35, 0.55, 1.0],
    [0.3, 0.16, 0.05],
    [0.12, 0.7, 0.12],
    [0.9, 0.75, 0.05],
];

/// Which files the textures came from (None = procedural); the renderer reloads when it changes.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TextureSources {
    pub texture: Option<PathBuf>,
    pub height_map: Option<PathBuf>,
    pub cubemap: Option<[PathBuf; 6]>,
}

impl TextureSources {
    pub fn of(view: &ViewSpec) -> Self {
        TextureSources {
            texture: view.texture.clone(),
            height_map: view.height_map.clone(),
            cubemap: view.cubemap.clone(),
        }
    }
}

/// The decoded images (sRGB-encoded colour, height in the red channel).
pub struct TextureImages {
    pub color: RgbaImage,
    pub height: RgbaImage,
    pub cube: [RgbaImage; 6],
}

impl TextureImages {
    pub fn load(src: &TextureSources) -> Result<TextureImages, RenderError> {
        let color = match &src.texture {
            Some(p) => read_image(p)?,
            None => fabric_texture(DEFAULT_SIZE),
        };
        let height = match &src.height_map {
            Some(p) => read_image(p)?,
            None => brick_height_map(DEFAULT_SIZE),
        };
        let cube = match &src.cubemap {
            Some(paths) => {
                let faces = [0, 1, 2, 3, 4, 5].map(|k| read_image(&paths[k]));
                let mut out = Vec::with_capacity(6);
                for f in faces {
                    out.push(f?);
                }
                let side = out[0].width();
                for (k, f) in out.iter().enumerate() {
                    if f.width() != f.height() || f.width() != side {
                        return Err(RenderError::Texture {
                            path: paths[k].clone(),
                            message: format!(
                                "cube-map faces must be square and all the same size: this one \
                                 is {}×{}, the first is {side}×{side}",
                                f.width(),
                                f.height()
                            ),
                        });
                    }
                }
                out.try_into().map_err(|_| unreachable_faces())?
            }
            None => [0, 1, 2, 3, 4, 5].map(|k| room_face(k, CUBE_FACE_SIZE)),
        };
        Ok(TextureImages {
            color,
            height,
            cube,
        })
    }
}

fn unreachable_faces() -> RenderError {
    RenderError::Device("cube map does not have six faces".into())
}

fn read_image(path: &Path) -> Result<RgbaImage, RenderError> {
    image::open(path)
        .map(|i| i.to_rgba8())
        .map_err(|e| RenderError::Texture {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}

/// Linear 0..1 to an sRGB-encoded byte.
pub fn srgb_byte(linear: f32) -> u8 {
    let c = linear.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0).round() as u8
}

fn srgb(c: [f32; 3]) -> Rgba<u8> {
    Rgba([srgb_byte(c[0]), srgb_byte(c[1]), srgb_byte(c[2]), 255])
}

/// A woven check: two-colour 8 × 8 checker with a fine thread pattern, so UVs and stretching show.
pub fn fabric_texture(size: u32) -> RgbaImage {
    let cell = size / 8;
    RgbaImage::from_fn(size, size, |x, y| {
        let check = ((x / cell) + (y / cell)).is_multiple_of(2);
        let base = if check {
            [0.75, 0.62, 0.4]
        } else {
            [0.12, 0.2, 0.5]
        };
        // Threads: alternate light and dark every 2 texels, crossing.
        let thread = if (x / 2 + y / 2) % 2 == 0 { 1.0 } else { 0.82 };
        srgb(base.map(|c| c * thread))
    })
}

/// A brick wall height map: 8 courses of 4 bricks, alternate courses offset by half a brick,
/// mortar at height 0, brick faces at 1 with a short bevel (red channel = height).
pub fn brick_height_map(size: u32) -> RgbaImage {
    let s = size as f32;
    RgbaImage::from_fn(size, size, |x, y| {
        let (u, v) = ((x as f32 + 0.5) / s, (y as f32 + 0.5) / s);
        let rows = 8.0;
        let cols = 4.0;
        let row = (v * rows).floor();
        let fv = v * rows - row;
        let shift = if row as i32 % 2 == 0 { 0.0 } else { 0.5 };
        let fu = (u * cols + shift).fract();
        // distance to the nearest mortar line, in brick-height units
        let d = (fv.min(1.0 - fv)).min(fu.min(1.0 - fu) * cols / rows * 2.0);
        let mortar = 0.06;
        // A bevel of about one texel: bump mapping differentiates over one texel, so a sharp
        // edge is what makes the joints catch the light.
        let bevel = 0.03;
        let h = ((d - mortar) / bevel).clamp(0.0, 1.0);
        let b = (h * 255.0).round() as u8;
        Rgba([b, b, b, 255])
    })
}

/// One face of the procedural room: its colour from `CUBE_FACE_COLORS`, darker tile joints
/// every quarter face (offset so the face's centre texels are plain face colour).
pub fn room_face(face: usize, size: u32) -> RgbaImage {
    let base = CUBE_FACE_COLORS[face];
    let tile = (size / 4).max(2);
    RgbaImage::from_fn(size, size, |x, y| {
        let joint = (x + tile / 2).is_multiple_of(tile) || (y + tile / 2).is_multiple_of(tile);
        let k = if joint { 0.45 } else { 1.0 };
        srgb(base.map(|c| c * k))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn procedural_cube_faces_differ_and_show_their_colour_at_the_centre() {
        let faces: Vec<_> = (0..6).map(|k| room_face(k, 64)).collect();
        for (k, f) in faces.iter().enumerate() {
            assert_eq!(*f.get_pixel(32, 32), srgb(CUBE_FACE_COLORS[k]));
            for g in &faces[k + 1..] {
                assert_ne!(f.get_pixel(32, 32), g.get_pixel(32, 32));
            }
        }
    }

    #[test]
    fn brick_map_has_mortar_and_brick_faces() {
        let h = brick_height_map(256);
        let vals: Vec<u8> = h.pixels().map(|p| p[0]).collect();
        let mortar = vals.iter().filter(|&&v| v == 0).count();
        let face = vals.iter().filter(|&&v| v == 255).count();
        assert!(mortar > vals.len() / 20, "mortar {mortar}");
        assert!(face > vals.len() / 2, "brick faces {face}");
        // A course boundary (v = 1/8) is mortar, the middle of a course is brick.
        assert_eq!(h.get_pixel(100, 32)[0], 0);
        assert_eq!(h.get_pixel(100, 16)[0], 255);
    }

    #[test]
    fn a_missing_image_is_an_error_naming_the_file() {
        let src = TextureSources {
            texture: Some("/nonexistent/weezo.png".into()),
            ..Default::default()
        };
        let err = TextureImages::load(&src).err().expect("must fail");
        let text = err.to_string();
        assert!(
            text.starts_with("texture /nonexistent/weezo.png: "),
            "{text}"
        );
    }

    #[test]
    fn srgb_encoding_matches_the_standard_curve() {
        assert_eq!(srgb_byte(0.0), 0);
        assert_eq!(srgb_byte(1.0), 255);
        assert_eq!(srgb_byte(0.5), 188);
        assert_eq!(srgb_byte(0.2), 124);
    }
}
