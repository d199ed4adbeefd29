//! pelt's files: OpenEXR layers, PNG previews and JSON statistics.
//!
//! Every writer goes through [`atomic::write_atomic`]: the file appears
//! complete or not at all.

#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod atomic;
pub mod error;
pub mod exr_layers;
mod exr_zip;
pub mod png_preview;

pub use atomic::write_atomic;
pub use error::Error;
pub use exr_layers::{read_layers, write_layers, LAYERS};
pub use png_preview::{linear_to_srgb8, write_png_rgb, write_rgb8};

/// Writes `value` as pretty JSON, atomically.
pub fn write_json(path: &std::path::Path, value: &impl serde::Serialize) -> Result<(), Error> {
    write_atomic(path, |file| {
        serde_json::to_writer_pretty(&mut *file, value).map_err(std::io::Error::other)?;
        std::io::Write::write_all(file, b"\n")
    })
    .map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })
}
