//! Readers for the strand formats hair arrives in, and the point files
//! particles arrive in.
//!
//! | format | module | what it holds |
//! | --- | --- | --- |
//! | Cem Yuksel's `.hair` | [`cyhair`] | polylines with optional per-point thickness, transparency, colour |
//! | AMD TressFX `.tfx` v3, v4 (binary) and v2 (text) | [`tfx`] | guide strands, a fixed vertex count each |
//! | OBJ polylines (`l` elements) | [`obj`] | polylines with optional widths |
//! | USD `BasisCurves` (`.usda`, `.usdc`, `.usdz`) | [`usd`] | linear and cubic curves (Bézier, B-spline, Catmull-Rom), widths and colours at any interpolation, transforms, instancers; read through Pixar's usd-core |
//! | PLY (ASCII, binary) and CSV point files | [`points`] | particles: positions with optional radius, colour, velocity, opacity |
//!
//! Every reader checks its input and reports the first problem with the
//! byte offset (binary) or line (text) where it is. None panics on any
//! input: the mutation tests feed them thousands of damaged real files.
//! Problems that the format's reference tolerates (trailing bytes, unknown
//! flag bits) become [`StrandFile::warnings`], each said once.

#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod basis;
pub mod cyhair;
pub mod files;
pub mod obj;
mod ply;
pub mod points;
pub mod tfx;
pub mod usd;

use std::fmt;
use std::path::{Path, PathBuf};

/// Curves as read: polylines, root first, in a flat layout.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curves {
    /// Every point of every strand.
    pub points: Vec<[f32; 3]>,
    /// Strand i is `points[offsets[i]..offsets[i + 1]]`; `offsets[0] = 0`.
    pub offsets: Vec<usize>,
    /// Width per point, in the file's units, when the file has one.
    pub widths: Option<Vec<f32>>,
    /// Colour per point, when the file has one.
    pub colors: Option<Vec<[f32; 3]>>,
}

impl Curves {
    /// Number of strands.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Whether there are no strands.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The points of strand i.
    pub fn strand(&self, i: usize) -> &[[f32; 3]] {
        &self.points[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Axis-aligned bounds of all points, or `None` when there are none.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let mut it = self.points.iter();
        let first = *it.next()?;
        Some(it.fold((first, first), |(mut lo, mut hi), p| {
            for c in 0..3 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
            (lo, hi)
        }))
    }
}

/// Which format a file is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Cem Yuksel's `.hair`.
    CyHair,
    /// TressFX binary, version 3.
    TfxV3,
    /// TressFX binary, version 4.
    TfxV4,
    /// TressFX text, version 2.
    TfxText,
    /// OBJ `l` polylines.
    Obj,
    /// USD `BasisCurves`, evaluated into polylines.
    Usd,
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Format::CyHair => "Cem Yuksel .hair",
            Format::TfxV3 => "TressFX .tfx v3",
            Format::TfxV4 => "TressFX .tfx v4",
            Format::TfxText => "TressFX .tfx v2 text",
            Format::Obj => "OBJ polylines",
            Format::Usd => "USD BasisCurves",
        })
    }
}

/// A successfully read file.
#[derive(Clone, Debug)]
pub struct StrandFile {
    /// The format it was read as.
    pub format: Format,
    /// The strands' geometry.
    pub curves: Curves,
    /// Follow hairs per guide the file asks for (TressFX), else 0.
    pub follow_hairs: u32,
    /// Free text from the header (`.hair` info), if any.
    pub info: String,
    /// Recoverable problems, one line each.
    pub warnings: Vec<String>,
}

/// Where in a file a problem is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    /// A byte offset (binary formats).
    Byte(u64),
    /// A 1-based line (text formats).
    Line(usize),
    /// The file as a whole.
    File,
}

/// A problem that stops reading.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    /// Where in the file.
    pub location: Location,
    /// What is wrong there.
    pub message: String,
}

impl ParseError {
    /// A problem at a byte offset of a binary file.
    pub fn at_byte(offset: impl TryInto<u64>, message: impl Into<String>) -> Self {
        ParseError {
            location: Location::Byte(offset.try_into().unwrap_or(u64::MAX)),
            message: message.into(),
        }
    }
    /// A problem on a (1-based) line of a text file.
    pub fn at_line(line: usize, message: impl Into<String>) -> Self {
        ParseError {
            location: Location::Line(line),
            message: message.into(),
        }
    }
}

/// A problem reading a named file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReadError {
    /// The file.
    pub path: PathBuf,
    /// The problem, with its place in the file.
    pub error: ParseError,
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.error.location {
            Location::Byte(o) => write!(f, "{}: byte {o}: {}", self.path.display(), self.error.message),
            Location::Line(l) => write!(f, "{}:{l}: {}", self.path.display(), self.error.message),
            Location::File => write!(f, "{}: {}", self.path.display(), self.error.message),
        }
    }
}

impl std::error::Error for ReadError {}

/// Guesses the format from the first bytes, then the extension.
pub fn detect(bytes: &[u8], path: &Path) -> Result<Format, ParseError> {
    let bytes = files::strip_bom(bytes);
    if bytes.starts_with(b"HAIR") {
        return Ok(Format::CyHair);
    }
    let ext = files::extension(path);
    match ext.as_str() {
        "hair" => Ok(Format::CyHair),
        "obj" => Ok(Format::Obj),
        "tfx" => tfx::detect(bytes),
        _ => Err(ParseError {
            location: Location::File,
            message: format!("unknown strand format '.{ext}': expected .hair, .tfx, .obj, .usda, .usdc or .usdz"),
        }),
    }
}

/// Parses bytes in a known format.
pub fn parse(bytes: &[u8], format: Format) -> Result<StrandFile, ParseError> {
    let mut file = match format {
        Format::CyHair => cyhair::parse(bytes)?,
        Format::TfxV3 | Format::TfxV4 => tfx::parse_binary(bytes)?,
        Format::TfxText => tfx::parse_text(bytes)?,
        Format::Obj => obj::parse(bytes, None)?,
        Format::Usd => {
            return Err(ParseError {
                location: Location::File,
                message: "USD is read from a path, with usd::read".into(),
            })
        }
    };
    file.format = format;
    Ok(file)
}

/// Reads a strand file, detecting its format. OBJ files take per-vertex
/// widths from a sidecar `NAME.obj.widths` when there is one; USD files
/// give all their drawn curves at the default time ([`read_selected`]
/// picks a subtree and a time).
pub fn read(path: &Path) -> Result<StrandFile, ReadError> {
    read_selected(path, &usd::Select::all())
}

/// Reads a strand file as [`read`] does; for USD, the prims and time
/// `select` names (an error for other formats, which have neither).
pub fn read_selected(path: &Path, select: &usd::Select) -> Result<StrandFile, ReadError> {
    read_described(path, select).map(|(file, _)| file)
}

/// [`read_selected`], with the USD prims the strands came from (none for
/// other formats).
pub fn read_described(path: &Path, select: &usd::Select) -> Result<(StrandFile, Vec<usd::PrimSummary>), ReadError> {
    if usd::is_usd(path) {
        return usd::read(path, select).map(|u| (u.file, u.prims));
    }
    let key = match (&select.prim, select.time) {
        (Some(p), _) => Some(format!("`prim = \"{p}\"`")),
        (None, Some(t)) => Some(format!("`time = {t}`")),
        (None, None) => None,
    };
    if let Some(k) = key {
        return Err(ReadError {
            path: path.to_path_buf(),
            error: ParseError {
                location: Location::File,
                message: format!("{k} is for USD files, and this is not one (.usda, .usdc, .usdz)"),
            },
        });
    }
    read_file(path).map(|file| (file, Vec::new()))
}

/// A strand file of a format without prims or time.
fn read_file(path: &Path) -> Result<StrandFile, ReadError> {
    let fail = |error| ReadError {
        path: path.to_path_buf(),
        error,
    };
    let unread = |e: files::FileError| fail(whole_file(e.to_string()));
    // An OBJ's text is read a piece at a time, in parallel, as it is
    // parsed (`obj::read`); a `.hair` file named `.obj` is told by its
    // first bytes.
    if files::extension(path) == "obj" {
        let meta = files::check_regular(path, files::MAX_FILE_BYTES).map_err(unread)?;
        let file = std::fs::File::open(path).map_err(|e| unread(files::FileError::Io(e)))?;
        let mut head = Vec::new();
        std::io::Read::read_to_end(&mut std::io::Read::take(&file, 8), &mut head)
            .map_err(|e| unread(files::FileError::Io(e)))?;
        if detect(&head, path).map_err(fail)? == Format::Obj {
            let widths = obj_sidecar(path)?;
            return obj::read(&file, meta.len(), widths).map_err(|e| match e {
                obj::ReadFailure::Io(e) => unread(files::FileError::Io(e)),
                obj::ReadFailure::Parse(e) => fail(e),
            });
        }
    }
    let bytes = files::read_regular(path, files::MAX_FILE_BYTES).map_err(unread)?;
    parse(&bytes, detect(&bytes, path).map_err(fail)?).map_err(fail)
}

/// A problem with a whole file, not at a place in it.
fn whole_file(message: String) -> ParseError {
    ParseError {
        location: Location::File,
        message,
    }
}

/// The per-vertex widths of the OBJ file `path` from its sidecar
/// `NAME.obj.widths`, when there is one.
fn obj_sidecar(path: &Path) -> Result<Option<Vec<f32>>, ReadError> {
    let sidecar = PathBuf::from(format!("{}.widths", path.display()));
    // A sidecar that is there but cannot be read is an error, not a
    // reason to fall back to the scene's width unseen.
    if let Err(e) = std::fs::symlink_metadata(&sidecar) {
        if e.kind() == std::io::ErrorKind::NotFound {
            return Ok(None);
        }
    }
    let fail = |error| ReadError {
        path: sidecar.clone(),
        error,
    };
    let w = files::read_regular(&sidecar, files::MAX_FILE_BYTES).map_err(|m| fail(whole_file(m.to_string())))?;
    obj::parse_widths(&w).map(Some).map_err(fail)
}

/// The most points one strand may have. Real strands have tens to a few
/// thousand; each point costs about 120 bytes per render thread, so this
/// bounds a single hair's memory at about 120 MiB a thread.
pub const MAX_POINTS_PER_STRAND: usize = 1 << 20;

/// Checks one strand: at least two points, at most
/// [`MAX_POINTS_PER_STRAND`], finite, not of zero length.
/// `at` locates point k of the strand for the error.
pub(crate) fn check_strand(points: &[[f32; 3]], at: impl Fn(usize) -> ParseError) -> Result<(), ParseError> {
    if points.len() > MAX_POINTS_PER_STRAND {
        let mut e = at(0);
        e.message = format!(
            "strand has {} points, more than the {MAX_POINTS_PER_STRAND} a strand may have",
            points.len()
        );
        return Err(e);
    }
    if points.len() < 2 {
        let mut e = at(0);
        e.message = format!("strand has {} point(s): a strand needs at least 2", points.len());
        return Err(e);
    }
    let mut length = 0.0f64;
    for (k, p) in points.iter().enumerate() {
        if !p.iter().all(|c| c.is_finite()) {
            let mut e = at(k);
            e.message = format!("point {k} of the strand is not finite: {p:?}");
            return Err(e);
        }
        if k > 0 {
            let q = points[k - 1];
            length += (0..3).map(|c| (p[c] as f64 - q[c] as f64).powi(2)).sum::<f64>().sqrt();
        }
    }
    if length == 0.0 {
        let mut e = at(0);
        e.message = "strand has zero length: all its points coincide".into();
        return Err(e);
    }
    Ok(())
}

/// Little-endian reads that report where a file ends too soon.
pub(crate) struct Bytes<'a> {
    pub data: &'a [u8],
}

impl<'a> Bytes<'a> {
    pub fn slice(&self, offset: u64, len: u64, what: &str) -> Result<&'a [u8], ParseError> {
        let end = offset
            .checked_add(len)
            .filter(|&e| e <= self.data.len() as u64)
            .ok_or_else(|| {
                ParseError::at_byte(
                    self.data.len(),
                    format!(
                        "the file ends at byte {}, before the end of {what} (bytes {offset}..{})",
                        self.data.len(),
                        offset.saturating_add(len)
                    ),
                )
            })?;
        Ok(&self.data[offset as usize..end as usize])
    }
    pub fn u32(&self, offset: u64, what: &str) -> Result<u32, ParseError> {
        let b = self.slice(offset, 4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    pub fn f32(&self, offset: u64, what: &str) -> Result<f32, ParseError> {
        Ok(f32::from_bits(self.u32(offset, what)?))
    }
}

/// Reads `n` little-endian f32 values, `stride` bytes apart, `width` per item.
pub(crate) fn f32_array(bytes: &[u8], count: usize, width: usize, stride: usize) -> Vec<[f32; 4]> {
    let mut out = Vec::with_capacity(count);
    for chunk in bytes.chunks_exact(stride).take(count) {
        let mut v = [0.0f32; 4];
        for (c, slot) in v.iter_mut().enumerate().take(width) {
            let b = &chunk[4 * c..4 * c + 4];
            *slot = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
        out.push(v);
    }
    out
}
