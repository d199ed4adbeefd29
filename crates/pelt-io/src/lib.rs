//! pelt's files: OpenEXR layers, PNG previews and JSON statistics.
//!
//! Every writer goes through [`atomic::write_atomic`]: the file appears
//! complete or not at all.

pub mod atomic;
pub mod exr_layers;
pub mod png_preview;

pub use atomic::write_atomic;
pub use exr_layers::{read_layers, write_layers, CHANNELS};
pub use png_preview::{linear_to_srgb8, write_figure, write_png_rgb};

/// Writes `value` as pretty JSON, atomically.
pub fn write_json(path: &std::path::Path, value: &impl serde::Serialize) -> std::io::Result<()> {
    write_atomic(path, |file| {
        serde_json::to_writer_pretty(&mut *file, value).map_err(std::io::Error::other)?;
        std::io::Write::write_all(file, b"\n")
    })
}
