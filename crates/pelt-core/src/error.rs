//! pelt-core's errors: one [`Error`] enum, whose [`Error::Input`] variant
//! points at the place in the user's input that caused it.

use std::fmt;
use std::path::{Path, PathBuf};

/// Everything that can go wrong in pelt-core.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// A problem in an input file, with its place.
    Input(InputError),
    /// A render larger than the core will take (see [`crate::limits`]).
    Limit(crate::limits::LimitError),
    /// The camera cannot be built.
    Camera(crate::camera::CameraError),
    /// A surface's shape is invalid.
    Geometry(crate::geometry::GeometryError),
    /// The layers cannot be composed as asked.
    Compose(crate::layers::ComposeError),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Input(e) => e.fmt(f),
            Error::Limit(e) => e.fmt(f),
            Error::Camera(e) => e.fmt(f),
            Error::Geometry(e) => e.fmt(f),
            Error::Compose(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for Error {}

macro_rules! from_variant {
    ($($t:ty => $v:ident),*) => {$(
        impl From<$t> for Error {
            fn from(e: $t) -> Self {
                Error::$v(e)
            }
        }
    )*};
}
from_variant!(
    InputError => Input,
    crate::limits::LimitError => Limit,
    crate::camera::CameraError => Camera,
    crate::geometry::GeometryError => Geometry,
    crate::layers::ComposeError => Compose
);

/// A problem in an input file, located precisely enough to fix it:
/// `scene.toml:12:9: groom[0].count: invalid value: integer `-5`, expected u64`.
#[derive(Clone, Debug, PartialEq)]
pub struct InputError {
    /// The file at fault.
    pub file: PathBuf,
    /// 1-based line, 0 when the problem concerns the whole file.
    pub line: usize,
    /// 1-based column, 0 when unknown.
    pub column: usize,
    /// Dotted key path inside the file (`groom[0].count`), or a byte offset
    /// description for binary files; empty when not applicable.
    pub key: String,
    /// What is wrong, in one line.
    pub message: String,
}

impl InputError {
    /// An error about the file as a whole (missing, unreadable).
    pub fn file(file: &Path, message: impl Into<String>) -> Self {
        InputError {
            file: file.to_path_buf(),
            line: 0,
            column: 0,
            key: String::new(),
            message: message.into(),
        }
    }

    /// An error located by a byte span of the file's text.
    pub fn at_span(
        file: &Path,
        source: &str,
        span: Option<std::ops::Range<usize>>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        let (line, column) = match span {
            Some(s) => line_column(source, s.start),
            None => (0, 0),
        };
        InputError {
            file: file.to_path_buf(),
            line,
            column,
            key: key.into(),
            message: message.into(),
        }
    }
}

/// 1-based line and column of a byte offset.
pub fn line_column(source: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(source.len());
    let before = &source.as_bytes()[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
    let column = source[line_start..offset].chars().count() + 1;
    (line, column)
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}", self.line)?;
            if self.column > 0 {
                write!(f, ":{}", self.column)?;
            }
        }
        if !self.key.is_empty() {
            write!(f, ": {}", self.key)?;
        }
        // Messages from parsers can span lines; the contract is one line.
        let message = self.message.split_whitespace().collect::<Vec<_>>().join(" ");
        write!(f, ": {message}")
    }
}

impl std::error::Error for InputError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_column_counts_from_one() {
        let s = "a = 1\nbb = 2\n";
        assert_eq!(line_column(s, 0), (1, 1));
        assert_eq!(line_column(s, 6), (2, 1));
        assert_eq!(line_column(s, 11), (2, 6));
    }

    #[test]
    fn display_is_one_line() {
        let e = InputError::at_span(Path::new("s.toml"), "x\ny = 3", Some(2..3), "y", "bad\n value");
        assert_eq!(e.to_string(), "s.toml:2:1: y: bad value");
    }
}
