//! 8-bit sRGB previews. Only previews are sRGB: everything else is linear.

use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::Error;

/// The sRGB transfer curve (IEC 61966-2-1), quantized to 8 bits.
pub fn linear_to_srgb8(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0) as f64;
    let s = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5).floor() as u8
}

/// Writes premultiplied linear RGBA as an opaque sRGB PNG: the colour over
/// black, which is what premultiplied colour already is.
pub fn write_png_rgb(path: &Path, width: u32, height: u32, pixels: &[[f32; 4]]) -> Result<(), Error> {
    let data: Vec<u8> = pixels
        .iter()
        .flat_map(|p| [p[0], p[1], p[2]].map(linear_to_srgb8))
        .collect();
    write_png_bytes(path, width, height, png::ColorType::Rgb, &data)
}

/// Writes 8-bit RGB bytes (a figure, say) as PNG, tagged sRGB.
pub fn write_rgb8(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), Error> {
    write_png_bytes(path, width, height, png::ColorType::Rgb, rgb)
}

/// Writes 8-bit pixel bytes as PNG, tagged sRGB.
pub fn write_png_bytes(path: &Path, width: u32, height: u32, color: png::ColorType, data: &[u8]) -> Result<(), Error> {
    write_atomic(path, |file| {
        let mut enc = png::Encoder::new(&mut *file, width, height);
        enc.set_color(color);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut w = enc.write_header().map_err(std::io::Error::other)?;
        w.write_image_data(data).map_err(std::io::Error::other)?;
        w.finish().map_err(std::io::Error::other)
    })
    .map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_curve_fixed_points() {
        assert_eq!(linear_to_srgb8(0.0), 0);
        assert_eq!(linear_to_srgb8(1.0), 255);
        assert_eq!(linear_to_srgb8(2.0), 255);
        // Mid grey 0.18 is sRGB 0.4614 (117.6 of 255); the linear toe below 0.0031308.
        assert_eq!(linear_to_srgb8(0.18), 118);
        assert_eq!(linear_to_srgb8(0.001), 3);
    }
}
