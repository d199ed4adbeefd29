//! pelt-io's errors: one [`Error`] enum, each variant naming its file.

use std::fmt;
use std::path::PathBuf;

/// What can go wrong reading or writing pelt's files.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// The file could not be written (a failure of the system, not of the
    /// input: the CLI exits 1).
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a readable OpenEXR file.
    Exr {
        /// The file.
        path: PathBuf,
        /// The `exr` crate's reason.
        message: String,
    },
    /// An OpenEXR file without the `pelt` header attribute.
    NotPelt {
        /// The file.
        path: PathBuf,
    },
    /// A `pelt` attribute that is malformed or out of range.
    Header {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A pelt file that lacks a channel.
    MissingChannel {
        /// The file.
        path: PathBuf,
        /// The channel.
        channel: String,
    },
}

impl Error {
    /// Whether the input is at fault (exit 2) rather than the system (1).
    pub fn is_input(&self) -> bool {
        !matches!(self, Error::Write { .. })
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Write { path, source } => write!(f, "{}: cannot write: {source}", path.display()),
            Error::Exr { path, message } => write!(f, "{}: cannot read OpenEXR: {message}", path.display()),
            Error::NotPelt { path } => write!(
                f,
                "{}: header attribute 'pelt' is missing: not a pelt render",
                path.display()
            ),
            Error::Header { path, problem } => {
                write!(f, "{}: header attribute 'pelt': {problem}", path.display())
            }
            Error::MissingChannel { path, channel } => write!(
                f,
                "{}: channel '{channel}' is missing (pelt files have {})",
                path.display(),
                crate::exr_layers::required_channels().join(" ")
            ),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Write { source, .. } => Some(source),
            _ => None,
        }
    }
}
