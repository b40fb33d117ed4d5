//! PNG reading and writing for RGB8, Gray8 and 16-bit depth images.

use crate::Error;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

fn png_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Png { path: path.display().to_string(), message: e.to_string() }
}

pub(crate) fn write(
    path: &Path,
    width: u32,
    height: u32,
    colour: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<(), Error> {
    let file = File::create(path).map_err(|e| Error::io(path, e))?;
    let mut enc = png::Encoder::new(BufWriter::new(file), width, height);
    enc.set_color(colour);
    enc.set_depth(depth);
    // Datasets are written once and read many times; fast compression keeps recording cheap.
    enc.set_compression(png::Compression::Fast);
    let mut w = enc.write_header().map_err(|e| png_err(path, e))?;
    w.write_image_data(data).map_err(|e| png_err(path, e))?;
    w.finish().map_err(|e| png_err(path, e))
}

pub fn write_rgb8(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), Error> {
    write(path, width, height, png::ColorType::Rgb, png::BitDepth::Eight, rgb)
}

pub fn write_gray8(path: &Path, width: u32, height: u32, gray: &[u8]) -> Result<(), Error> {
    write(path, width, height, png::ColorType::Grayscale, png::BitDepth::Eight, gray)
}

/// 16-bit grayscale, big-endian samples as PNG requires.
pub fn write_gray16(path: &Path, width: u32, height: u32, values: &[u16]) -> Result<(), Error> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
    write(path, width, height, png::ColorType::Grayscale, png::BitDepth::Sixteen, &bytes)
}

/// A decoded PNG: size, channel count (1 or 3) and samples (u8 or u16 widened to u16).
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedPng {
    pub width: u32,
    pub height: u32,
    pub channels: u8,
    pub bit_depth: u8,
    pub samples: Vec<u16>,
}

/// Largest side of an image read here, pixels: the runtime's cameras are at most 4096 wide
/// (config validation), so a larger header is an error, not an allocation.
pub const MAX_SIDE_PX: u32 = *slamnav_slam::camera::IMAGE_SIDE_PX.end();
/// Bytes per pixel of the widest decoded format (RGBA, 16 bits per sample).
const MAX_BYTES_PER_PIXEL: usize = 8;
/// Allowance for the decoder's own buffers beyond the image (rows, chunks).
const DECODER_SLACK_BYTES: usize = 1 << 20;

/// Reads a PNG of any size up to [`MAX_SIDE_PX`] per side.
pub fn read(path: &Path) -> Result<DecodedPng, Error> {
    read_limited(path, None)
}

/// Reads a PNG that must be `width × height`: the header is checked before any pixel buffer is
/// allocated, and the decoder may allocate no more than such an image needs, so a file that
/// claims a huge size is an error naming it, not an abort.
pub fn read_sized(path: &Path, width: u32, height: u32) -> Result<DecodedPng, Error> {
    read_limited(path, Some((width, height)))
}

fn read_limited(path: &Path, expected: Option<(u32, u32)>) -> Result<DecodedPng, Error> {
    let file = super::open_regular(path)?;
    let (w_max, h_max) = expected.unwrap_or((MAX_SIDE_PX, MAX_SIDE_PX));
    let bytes = w_max as usize * h_max as usize * MAX_BYTES_PER_PIXEL + DECODER_SLACK_BYTES;
    let mut dec = png::Decoder::new_with_limits(std::io::BufReader::new(file), png::Limits { bytes });
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(|e| png_err(path, e))?;
    let (w, h) = (reader.info().width, reader.info().height);
    if let Some((ew, eh)) = expected
        && (w, h) != (ew, eh)
    {
        return Err(png_err(path, format!("image is {w}x{h}, the camera is {ew}x{eh}")));
    }
    if w > MAX_SIDE_PX || h > MAX_SIDE_PX {
        return Err(png_err(path, format!("claims {w}x{h} pixels, more than {MAX_SIDE_PX} per side")));
    }
    let size = reader.output_buffer_size().ok_or_else(|| png_err(path, "image too large"))?;
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf).map_err(|e| png_err(path, e))?;
    let channels = match info.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::Rgb => 3,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return Err(png_err(path, "indexed colour is not supported")),
    };
    let data = &buf[..info.buffer_size()];
    let samples = match info.bit_depth {
        png::BitDepth::Sixteen => data.chunks_exact(2).map(|c| u16::from_be_bytes([c[0], c[1]])).collect(),
        png::BitDepth::Eight => data.iter().map(|&b| b as u16).collect(),
        d => return Err(png_err(path, format!("unsupported bit depth {d:?}"))),
    };
    Ok(DecodedPng {
        width: info.width,
        height: info.height,
        channels,
        bit_depth: if info.bit_depth == png::BitDepth::Sixteen { 16 } else { 8 },
        samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG whose header claims `width × height` and whose data is one empty IDAT: a
    /// decompression bomb's first bytes, without the bomb.
    fn claimed(width: u32, height: u32) -> Vec<u8> {
        fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
            out.extend_from_slice(&(data.len() as u32).to_be_bytes());
            let mut crc = crc32fast::Hasher::new();
            crc.update(kind);
            crc.update(data);
            out.extend_from_slice(kind);
            out.extend_from_slice(data);
            out.extend_from_slice(&crc.finalize().to_be_bytes());
        }
        let mut png = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
        let mut ihdr = Vec::new();
        ihdr.extend_from_slice(&width.to_be_bytes());
        ihdr.extend_from_slice(&height.to_be_bytes());
        ihdr.extend_from_slice(&[8, 2, 0, 0, 0]); // 8-bit RGB, deflate, no filter, no interlace
        chunk(&mut png, b"IHDR", &ihdr);
        chunk(&mut png, b"IDAT", &[0x78, 0x9C, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01]);
        chunk(&mut png, b"IEND", &[]);
        png
    }

    #[test]
    fn a_header_claiming_a_huge_image_is_an_error_naming_the_file_and_the_size() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bomb.png");
        std::fs::write(&path, claimed(100_000, 100_000)).unwrap();
        let e = read_sized(&path, 320, 240).unwrap_err().to_string();
        assert!(e.contains("bomb.png") && e.contains("100000x100000") && e.contains("320x240"), "{e}");
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("bomb.png") && e.contains("100000x100000"), "{e}");
    }

    #[test]
    fn an_image_of_the_expected_size_reads() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("grey.png");
        write_gray8(&path, 4, 3, &[7; 12]).unwrap();
        let d = read_sized(&path, 4, 3).unwrap();
        assert_eq!((d.width, d.height, d.channels, d.samples.len()), (4, 3, 1, 12));
        assert!(read_sized(&path, 3, 4).unwrap_err().to_string().contains("image is 4x3, the camera is 3x4"));
    }
}
