//! PNG reading and writing for RGB8, Gray8 and 16-bit depth images.

use crate::Error;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

fn png_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Png { path: path.display().to_string(), message: e.to_string() }
}

fn write(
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

pub fn read(path: &Path) -> Result<DecodedPng, Error> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(|e| png_err(path, e))?;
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
