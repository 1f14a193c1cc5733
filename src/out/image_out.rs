//! PNG and GIF files of rendered frames, encoded in memory and written atomically.

use std::path::Path;

use image::codecs::gif::{GifEncoder, Repeat};
use image::{Delay, Frame, ImageEncoder, RgbaImage};

use crate::out::atomic::write_atomic;

/// Why an image file could not be made.
#[derive(Debug)]
pub enum ImageOutError {
    Encode(image::ImageError),
    Write(std::path::PathBuf, std::io::Error),
}

impl std::fmt::Display for ImageOutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ImageOutError::Encode(e) => write!(f, "encoding image: {e}"),
            ImageOutError::Write(p, e) => write!(f, "writing {}: {e}", p.display()),
        }
    }
}

impl std::error::Error for ImageOutError {}

/// PNG bytes of an RGBA image.
pub fn encode_png(img: &RgbaImage) -> Result<Vec<u8>, ImageOutError> {
    let mut bytes = Vec::new();
    // Fast compression: frames are large and written often; size matters less than time.
    image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    )
    .write_image(
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgba8,
    )
    .map_err(ImageOutError::Encode)?;
    Ok(bytes)
}

/// Writes `img` as a PNG file, atomically.
pub fn write_png(path: &Path, img: &RgbaImage) -> Result<(), ImageOutError> {
    let bytes = encode_png(img)?;
    write_atomic(path, &bytes).map_err(|e| ImageOutError::Write(path.to_path_buf(), e))
}

/// GIF bytes of an animation shown at `fps` frames per second, looping forever.
pub fn encode_gif(frames: &[RgbaImage], fps: f64) -> Result<Vec<u8>, ImageOutError> {
    let mut bytes = Vec::new();
    {
        // speed 10 of 30: the quantiser's middle ground, fast enough for long clips.
        let mut enc = GifEncoder::new_with_speed(&mut bytes, 10);
        enc.set_repeat(Repeat::Infinite)
            .map_err(ImageOutError::Encode)?;
        // GIF delays are in hundredths of a second.
        let delay = Delay::from_numer_denom_ms((1000.0 / fps.max(0.01)).round() as u32, 1);
        for f in frames {
            enc.encode_frame(Frame::from_parts(f.clone(), 0, 0, delay))
                .map_err(ImageOutError::Encode)?;
        }
    }
    Ok(bytes)
}

/// Writes an animation as a GIF file, atomically.
pub fn write_gif(path: &Path, frames: &[RgbaImage], fps: f64) -> Result<(), ImageOutError> {
    let bytes = encode_gif(frames, fps)?;
    write_atomic(path, &bytes).map_err(|e| ImageOutError::Write(path.to_path_buf(), e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::AnimationDecoder;

    fn frame(k: u8) -> RgbaImage {
        RgbaImage::from_fn(8, 6, |x, y| {
            image::Rgba([x as u8 * 30, y as u8 * 40, k * 50, 255])
        })
    }

    #[test]
    fn png_round_trips_exactly() {
        let img = frame(2);
        let back = image::load_from_memory(&encode_png(&img).unwrap())
            .unwrap()
            .to_rgba8();
        assert_eq!(back, img);
    }

    #[test]
    fn gif_has_the_requested_frames_and_delay() {
        let frames: Vec<_> = (0..5).map(frame).collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("anim.gif");
        write_gif(&path, &frames, 25.0).unwrap();
        let file = std::fs::File::open(&path).unwrap();
        let dec = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(file)).unwrap();
        let got = dec.into_frames().collect_frames().unwrap();
        assert_eq!(got.len(), 5);
        let (num, den) = got[0].delay().numer_denom_ms();
        assert_eq!(num / den, 40);
        assert_eq!(got[3].buffer().dimensions(), (8, 6));
    }
}
