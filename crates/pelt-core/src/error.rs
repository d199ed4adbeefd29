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
    /// The caller asked the render to stop ([`crate::RenderOptions::cancel`]).
    Interrupted,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Input(e) => e.fmt(f),
            Error::Limit(e) => e.fmt(f),
            Error::Camera(e) => e.fmt(f),
            Error::Geometry(e) => e.fmt(f),
            Error::Compose(e) => e.fmt(f),
            Error::Interrupted => f.write_str("the render was interrupted"),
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

    /// An error located by a byte span of the file's text. Without a key
    /// (a TOML syntax error, say), the key is read from the line itself,
    /// `name = …` under its nearest `[table]`.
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
        let mut key = key.into();
        if key.is_empty() && line > 0 {
            key = key_on_line(source, line).unwrap_or_default();
        }
        InputError {
            file: file.to_path_buf(),
            line,
            column,
            key,
            message: message.into(),
        }
    }
}

/// `table.key` for a `key = value` on 1-based `line` of a TOML text.
fn key_on_line(source: &str, line: usize) -> Option<String> {
    let lines: Vec<&str> = source.lines().collect();
    let text = lines.get(line - 1)?.trim();
    let (name, _) = text.split_once('=')?;
    let name = name.trim();
    if name.is_empty() || !name.chars().all(|c| c.is_alphanumeric() || "_-.".contains(c)) {
        return None;
    }
    let table = lines[..line - 1].iter().rev().find_map(|l| {
        let l = l.trim();
        l.strip_prefix("[[")
            .and_then(|r| r.strip_suffix("]]"))
            .or_else(|| l.strip_prefix('[').and_then(|r| r.strip_suffix(']')))
    });
    Some(match table {
        Some(t) => format!("{}.{name}", t.trim()),
        None => name.to_string(),
    })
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

/// A path as messages show it: at most 200 characters, the end kept (the
/// file name is what people look for), so a hostile path cannot flood the
/// terminal.
pub fn shown_path(path: &Path) -> String {
    let s = path.display().to_string();
    let n = s.chars().count();
    if n <= 200 {
        s
    } else {
        format!("…{}", s.chars().skip(n - 199).collect::<String>())
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", shown_path(&self.file))?;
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
    fn a_syntax_error_still_names_its_key() {
        let src = "[camera]\nfov = 40\n[[groom]]\ncount = 99999999999999999999\n";
        let at = src.find("999").unwrap();
        let e = InputError::at_span(Path::new("s.toml"), src, Some(at..at + 20), "", "number too large");
        assert_eq!(e.to_string(), "s.toml:4:9: groom.count: number too large");
    }

    #[test]
    fn long_paths_are_shortened_from_the_front() {
        let long = format!("/{}/scene.toml", "d".repeat(5000));
        let e = InputError::file(Path::new(&long), "cannot read");
        let shown = e.to_string();
        assert!(
            shown.chars().count() < 240 && shown.contains("/scene.toml: cannot read"),
            "{shown}"
        );
    }

    #[test]
    fn display_is_one_line() {
        let e = InputError::at_span(Path::new("s.toml"), "x\ny = 3", Some(2..3), "y", "bad\n value");
        assert_eq!(e.to_string(), "s.toml:2:1: y: bad value");
    }
}
