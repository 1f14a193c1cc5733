//! PNG and GIF files of rendered frames, written atomically; GIFs are encoded as their frames come.

use std::path::Path;

use image::{ImageEncoder, RgbaImage};

use crate::out::atomic::{write_atomic, AtomicFile};

/// Why an image file could not be made.
#[derive(Debug)]
pub enum ImageOutError {
    Encode(image::ImageError),
    Gif(String),
    Write(std::path::PathBuf, std::io::Error),
}

impl std::fmt::Display for ImageOutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ImageOutError::Encode(e) => write!(f, "encoding image: {e}"),
            ImageOutError::Gif(e) => write!(f, "encoding GIF: {e}"),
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

/// An animation encoded frame by frame as it is made, looping forever: only the frame being
/// quantised is held, so a long clip costs no more memory than a short one.
pub struct GifStream<W: std::io::Write> {
    out: Option<W>,
    encoder: Option<gif::Encoder<W>>,
    /// Hundredths of a second each frame is shown (GIF's unit).
    delay: u16,
}

impl<W: std::io::Write> GifStream<W> {
    /// Frames shown at `fps` frames per second.
    pub fn new(out: W, fps: f64) -> GifStream<W> {
        GifStream {
            out: Some(out),
            encoder: None,
            delay: (100.0 / fps.max(0.01)).round().min(u16::MAX as f64) as u16,
        }
    }

    /// Quantises and writes one frame; every frame must have the first one's size.
    pub fn push(&mut self, frame: RgbaImage) -> Result<(), ImageOutError> {
        let (w, h) = (frame.width(), frame.height());
        let (Ok(w), Ok(h)) = (u16::try_from(w), u16::try_from(h)) else {
            return Err(ImageOutError::Gif(format!(
                "a GIF frame is at most 65535 pixels a side, not {w}×{h}"
            )));
        };
        if self.encoder.is_none() {
            let out = self.out.take().expect("writer until the first frame");
            let mut enc = gif::Encoder::new(out, w, h, &[]).map_err(gif_error)?;
            enc.set_repeat(gif::Repeat::Infinite).map_err(gif_error)?;
            self.encoder = Some(enc);
        }
        let mut pixels = frame.into_raw();
        // speed 10 of 30: the quantiser's middle ground, fast enough for long clips.
        let mut f = gif::Frame::from_rgba_speed(w, h, &mut pixels, 10);
        f.delay = self.delay;
        f.dispose = gif::DisposalMethod::Background;
        let enc = self.encoder.as_mut().expect("made above");
        enc.write_frame(&f).map_err(gif_error)
    }

    /// Writes the trailer and hands back the writer; a GIF needs at least one frame.
    pub fn finish(self) -> Result<W, ImageOutError> {
        match self.encoder {
            Some(enc) => enc.into_inner().map_err(gif_error),
            None => Err(ImageOutError::Gif(
                "an animation needs at least one frame".into(),
            )),
        }
    }
}

fn gif_error(e: gif::EncodingError) -> ImageOutError {
    ImageOutError::Gif(e.to_string())
}

/// A GIF file written as its frames come and put in place atomically by `GifFile::finish`.
pub struct GifFile {
    path: std::path::PathBuf,
    gif: GifStream<AtomicFile>,
}

impl GifFile {
    pub fn create(path: &Path, fps: f64) -> Result<GifFile, ImageOutError> {
        let file = AtomicFile::create(path).map_err(|e| ImageOutError::Write(path.into(), e))?;
        Ok(GifFile {
            path: path.to_path_buf(),
            gif: GifStream::new(file, fps),
        })
    }

    pub fn push(&mut self, frame: RgbaImage) -> Result<(), ImageOutError> {
        self.gif.push(frame)
    }

    pub fn finish(self) -> Result<(), ImageOutError> {
        let path = self.path;
        self.gif
            .finish()?
            .commit()
            .map_err(|e| ImageOutError::Write(path, e))
    }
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
        let mut gif = GifFile::create(&path, 25.0).unwrap();
        for f in &frames {
            gif.push(f.clone()).unwrap();
        }
        gif.finish().unwrap();
        let file = std::fs::File::open(&path).unwrap();
        let dec = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(file)).unwrap();
        let got = dec.into_frames().collect_frames().unwrap();
        assert_eq!(got.len(), 5);
        let (num, den) = got[0].delay().numer_denom_ms();
        assert_eq!(num / den, 40);
        assert_eq!(got[3].buffer().dimensions(), (8, 6));
    }
}
