//! Writing pictures as PNG files, encoded by the `png` crate.

use std::path::Path;

use super::image::RgbImage;
use crate::error::{PccnError, Result};
use crate::io::write_atomically;

/// The 8-bit RGB PNG encoding of `image` (no interlacing, the `png` crate's balanced
/// compression).
///
/// # Errors
/// A message when the image is empty, its pixel buffer does not hold `width * height * 3`
/// bytes, or the encoder refuses it (a side longer than PNG allows).
pub fn encode_png(image: &RgbImage) -> std::result::Result<Vec<u8>, String> {
    let expected = image.width as usize * image.height as usize * 3;
    if image.width == 0 || image.height == 0 {
        return Err(format!("cannot write an empty {} x {} image", image.width, image.height));
    }
    if image.pixels.len() != expected {
        return Err(format!(
            "a {} x {} RGB image needs {expected} bytes, the buffer holds {}",
            image.width,
            image.height,
            image.pixels.len()
        ));
    }
    let mut bytes = Vec::new();
    let encoding_error = |error: png::EncodingError| format!("cannot encode a {} x {} image as PNG: {error}", image.width, image.height);
    let mut encoder = png::Encoder::new(&mut bytes, image.width, image.height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Balanced);
    let mut writer = encoder.write_header().map_err(encoding_error)?;
    writer.write_image_data(&image.pixels).map_err(encoding_error)?;
    writer.finish().map_err(encoding_error)?;
    Ok(bytes)
}

/// Writes an 8-bit RGB PNG atomically (to a temporary file in the same folder, then renamed
/// over `path`).
///
/// # Errors
/// [`PccnError::Format`] for an image that cannot be encoded (see [`encode_png`]) and
/// [`PccnError::Io`] when the file cannot be written; both name the file.
pub fn write_png(path: &Path, image: &RgbImage) -> Result<()> {
    let bytes = encode_png(image).map_err(|message| PccnError::format(path, message))?;
    write_atomically(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Decodes a PNG with the `png` crate's decoder: `(width, height, bit depth, colour
    /// type, pixels)`.
    fn decode(bytes: &[u8]) -> (u32, u32, png::BitDepth, png::ColorType, Vec<u8>) {
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
        let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
        let frame = reader.next_frame(&mut pixels).unwrap();
        pixels.truncate(frame.buffer_size());
        (frame.width, frame.height, frame.bit_depth, frame.color_type, pixels)
    }

    #[test]
    fn a_written_png_decodes_to_the_same_pixels() {
        let mut image = RgbImage::new(7, 3, [10, 20, 30]);
        image.put(6, 2, [255, 0, 128]);
        image.put(0, 1, [1, 2, 3]);
        let dir = std::env::temp_dir().join(format!("pccn-viz-png-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("picture.png");
        write_png(&path, &image).unwrap();
        let (width, height, depth, colour_type, pixels) = decode(&std::fs::read(&path).unwrap());
        assert_eq!((width, height), (7, 3));
        assert_eq!((depth, colour_type), (png::BitDepth::Eight, png::ColorType::Rgb));
        assert_eq!(pixels, image.pixels);
        // Nothing but the picture is left in the folder.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_large_noisy_picture_round_trips() {
        // Enough rows and varied bytes that the encoder filters rows and compresses in
        // several blocks.
        let (width, height) = (301, 157);
        let mut image = RgbImage::new(width, height, [0; 3]);
        let mut state = 12_345u32;
        for byte in &mut image.pixels {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            *byte = (state >> 24) as u8;
        }
        let bytes = encode_png(&image).unwrap();
        let (w, h, _, _, pixels) = decode(&bytes);
        assert_eq!((w, h), (width, height));
        assert_eq!(pixels, image.pixels);
    }

    #[test]
    fn errors_name_the_file() {
        let missing = std::env::temp_dir().join("pccn-viz-no-such-folder").join("x.png");
        let error = write_png(&missing, &RgbImage::new(2, 2, [0; 3])).unwrap_err().to_string();
        assert!(error.contains("x.png"), "{error}");
        let empty = write_png(Path::new("empty.png"), &RgbImage::new(0, 4, [0; 3])).unwrap_err().to_string();
        assert!(empty.contains("empty.png") && empty.contains("empty 0 x 4"), "{empty}");
        let mut short = RgbImage::new(2, 2, [0; 3]);
        short.pixels.pop();
        let error = write_png(Path::new("short.png"), &short).unwrap_err().to_string();
        assert!(error.contains("short.png") && error.contains("needs 12 bytes"), "{error}");
    }
}
