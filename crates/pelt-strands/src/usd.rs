//! USD `BasisCurves` from `.usda`, `.usdc` and `.usdz`, read through
//! Pixar's own usd-core.
//!
//! USD is a composed format (layers, references, payloads, variants,
//! instancing) whose text and binary encodings only its reference
//! implementation reads completely; pure-Rust readers miss real files
//! (`openusd` 0.8 rejects the number `.5` in OpenUSD's own test assets).
//! So pelt runs a short Python script (`usd_export.py`) under the Python
//! named by `PELT_PYTHON` (default `python3`), which opens the stage with
//! usd-core and writes every drawn `BasisCurves` prim's raw attributes and
//! world transform to a pipe. This module checks all of it, evaluates the
//! splines ([`crate::basis`]) and applies the transforms, so USD gets the
//! same checks and the same one-line, located errors as the other formats.
//!
//! What is read: `curveVertexCounts`, `points`, `type`, `basis`, `wrap`,
//! `widths` (or `primvars:widths`) at any interpolation,
//! `primvars:displayColor` (indexed or not), transforms composed down the
//! hierarchy, scenegraph instances, and `PointInstancer`s whose prototypes
//! hold curves. Invisible prims and the `guide` and `proxy` purposes are
//! not drawn. Values come from the default time, or the earliest time
//! sample where an attribute has only samples.

use std::ffi::OsString;
use std::path::Path;
use std::process::{Command, Stdio};

use serde::Deserialize;

use crate::basis::{self, dist, Curve, CurveKind, Interpolation, Rate};
use crate::{Curves, Format, Location, ParseError, ReadError, StrandFile};

/// The script usd-core runs.
const SCRIPT: &str = include_str!("usd_export.py");

/// The most polyline points a USD file may become (after splines are
/// evaluated and instances expanded): 2²⁷, about 4 GiB of strands.
pub const MAX_POINTS: usize = 1 << 27;

/// Whether a path names a USD file, by its extension.
pub fn is_usd(path: &Path) -> bool {
    matches!(crate::files::extension(path).as_str(), "usd" | "usda" | "usdc" | "usdz")
}

/// The Python that runs usd-core: `PELT_PYTHON`, else `python3`.
pub fn python() -> OsString {
    std::env::var_os("PELT_PYTHON")
        .filter(|p| !p.is_empty())
        .unwrap_or_else(|| "python3".into())
}

/// Whether [`python`] can run the reader: it starts and has usd-core and
/// numpy.
pub fn available() -> bool {
    Command::new(python())
        .args(["-c", "import pxr.Usd, numpy"])
        .stdin(Stdio::null())
        .output()
        .is_ok_and(|o| o.status.success())
}

/// One `BasisCurves` prim as the file holds it, before evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct PrimSummary {
    /// Its path in the stage.
    pub prim: String,
    /// Its type, basis and wrap.
    pub kind: CurveKind,
    /// Its curves (`curveVertexCounts.len()`).
    pub curves: usize,
    /// Its control points (`points.len()`).
    pub control_points: usize,
    /// Curves left out: too few points for the basis, or of zero length.
    pub skipped: usize,
    /// Copies drawn: 1, or the point instancer's instances of it.
    pub instances: usize,
}

/// A USD file read.
#[derive(Clone, Debug)]
pub struct UsdFile {
    /// The evaluated strands, in world space, as every format gives them.
    pub file: StrandFile,
    /// The prims they came from, in stage order.
    pub prims: Vec<PrimSummary>,
}

#[derive(Deserialize)]
struct Header {
    version: u32,
    sets: Vec<Set>,
    warnings: Vec<String>,
}

/// A blob: its byte offset in the data and its element count.
type Blob = [u64; 2];

#[derive(Deserialize)]
struct Set {
    prim: String,
    #[serde(rename = "type")]
    ty: String,
    basis: String,
    wrap: String,
    counts: Option<Blob>,
    points: Option<Blob>,
    widths: Option<Primvar>,
    colors: Option<Primvar>,
    matrix: [f64; 16],
    instances: Option<Instances>,
}

#[derive(Deserialize)]
struct Primvar {
    data: Blob,
    interpolation: String,
}

#[derive(Deserialize)]
struct Instances {
    data: Blob,
}

/// Which part of a USD stage to read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Select {
    /// Only the curves at or under this prim; default all drawn ones.
    pub prim: Option<String>,
    /// The time code to read at (a frame of an animated groom); default
    /// the default values, or the earliest sample where an attribute has
    /// only samples.
    pub time: Option<f64>,
}

impl Select {
    /// Everything, at the default time.
    pub fn all() -> Select {
        Select::default()
    }

    /// The curves at or under `prim`.
    pub fn prim(prim: &str) -> Select {
        Select {
            prim: Some(prim.to_string()),
            time: None,
        }
    }
}

/// Reads the drawn `BasisCurves` of a USD file as `select` says.
pub fn read(path: &Path, select: &Select) -> Result<UsdFile, ReadError> {
    let fail = |location, message: String| ReadError {
        path: path.to_path_buf(),
        error: ParseError { location, message },
    };
    if let Some(t) = select.time.filter(|t| !t.is_finite()) {
        return Err(fail(Location::File, format!("time {t} is not a finite time code")));
    }
    crate::files::check_regular(path, crate::files::MAX_FILE_BYTES).map_err(|e| fail(Location::File, e.to_string()))?;
    let python = python();
    let run = Command::new(&python)
        .arg("-c")
        .arg(SCRIPT)
        .arg(path)
        .arg(select.prim.as_deref().unwrap_or(""))
        .arg(select.time.map_or(String::new(), |t| format!("{t:e}")))
        .stdin(Stdio::null())
        .output()
        .map_err(|e| {
            fail(
                Location::File,
                format!(
                    "reading USD needs Python with Pixar's usd-core, and `{}` could not be run ({e}): \
                     install Python 3 and `pip install usd-core numpy`, or set PELT_PYTHON",
                    python.to_string_lossy()
                ),
            )
        })?;
    if !run.status.success() {
        let stderr = String::from_utf8_lossy(&run.stderr);
        let last = stderr.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim();
        return Err(match run.status.code() {
            Some(3) => located(last, &fail),
            Some(4) => fail(Location::File, last.to_string()),
            _ => fail(
                Location::File,
                format!(
                    "the USD reader ({}) failed ({}): {last}",
                    python.to_string_lossy(),
                    run.status
                ),
            ),
        });
    }
    decode(&run.stdout).map_err(|m| fail(Location::File, m))
}

/// USD's parse errors begin `LINE:COLUMN: `; others name a prim.
fn located(message: &str, fail: &dyn Fn(Location, String) -> ReadError) -> ReadError {
    let mut parts = message.splitn(3, ':');
    if let (Some(line), Some(column), Some(rest)) = (parts.next(), parts.next(), parts.next()) {
        if let (Ok(line), Ok(column)) = (line.parse::<usize>(), column.trim().parse::<usize>()) {
            return fail(Location::Line(line), format!("column {column}:{rest}"));
        }
    }
    fail(Location::File, message.to_string())
}

/// The reader's output: magic, header length, JSON header, arrays.
fn decode(out: &[u8]) -> Result<UsdFile, String> {
    let bad = |what: &str| format!("the USD reader's output is damaged ({what})");
    let rest = out.strip_prefix(b"PELTUSD1").ok_or_else(|| bad("no magic"))?;
    let (len, rest) = rest.split_at_checked(8).ok_or_else(|| bad("no header length"))?;
    let len = u64::from_le_bytes(len.try_into().expect("8 bytes")) as usize;
    let (header, data) = rest.split_at_checked(len).ok_or_else(|| bad("short header"))?;
    let header: Header = serde_json::from_slice(header).map_err(|e| bad(&e.to_string()))?;
    if header.version != 1 {
        return Err(bad("unknown version"));
    }
    let mut curves = Curves {
        offsets: vec![0],
        ..Curves::default()
    };
    let (mut widths, mut colors) = (Vec::new(), Vec::new());
    let mut warnings = header.warnings;
    let mut prims = Vec::new();
    let mut empty = Vec::new();
    let (mut any_widths, mut any_colors, mut lacks_widths, mut lacks_colors) = (false, false, false, false);
    for set in &header.sets {
        let at = |m: String| format!("prim {}: {m}", set.prim);
        let Some(read) = read_set(set, data).map_err(at)? else {
            empty.push(set.prim.as_str());
            continue;
        };
        let copies = read.instances.len().max(1);
        let evaluated: usize = read.lines.iter().map(|l| l.points.len()).sum();
        let need = evaluated.saturating_mul(copies);
        if curves.points.len().saturating_add(need) > MAX_POINTS {
            return Err(at(format!(
                "the file's curves become more than {MAX_POINTS} points once evaluated and instanced"
            )));
        }
        if read.unused > 0 {
            warnings.push(at(format!(
                "{} Bézier curves have points past their last whole segment (3k + 1 points): those points are not used",
                read.unused
            )));
        }
        if read.skipped > 0 {
            warnings.push(at(format!(
                "{} of its {} curves left out: too few points for a {} curve, or of zero length",
                read.skipped,
                read.counts.len(),
                read.kind
            )));
        }
        any_widths |= read.has_widths;
        lacks_widths |= !read.has_widths;
        any_colors |= read.has_colors;
        lacks_colors |= !read.has_colors;
        let mats: Vec<[f64; 16]> = if read.instances.is_empty() {
            vec![set.matrix]
        } else {
            read.instances.iter().map(|i| mul(&set.matrix, i)).collect()
        };
        for m in &mats {
            let scale = width_scale(m);
            for line in &read.lines {
                for (k, p) in line.points.iter().enumerate() {
                    curves.points.push(apply(m, p).map(|c| c as f32));
                    widths.push(line.widths.get(k).map_or(1.0, |w| (w * scale) as f32));
                    colors.push(line.colors.get(k).map_or([0.5; 3], |c| c.map(|x| x as f32)));
                }
                curves.offsets.push(curves.points.len());
            }
        }
        prims.push(PrimSummary {
            prim: set.prim.clone(),
            kind: read.kind,
            curves: read.counts.len(),
            control_points: read.points.len(),
            skipped: read.skipped,
            instances: copies,
        });
    }
    if !empty.is_empty() {
        warnings.push(format!(
            "{} BasisCurves prim(s) draw nothing, their curveVertexCounts or points being unset or empty: {}",
            empty.len(),
            list(&empty)
        ));
    }
    if curves.is_empty() {
        return Err("no curves to render: every BasisCurves prim is empty".into());
    }
    if any_widths && lacks_widths {
        warnings.push("some prims have no widths: they get USD's fallback width of 1".into());
    }
    if any_colors && lacks_colors {
        warnings.push("some prims have no displayColor: they get USD's fallback grey (0.5)".into());
    }
    if let Some((k, _)) = curves
        .points
        .iter()
        .enumerate()
        .find(|(_, p)| !p.iter().all(|c| c.is_finite()))
    {
        return Err(format!(
            "point {k} is not finite once transformed: the transforms overflow"
        ));
    }
    curves.widths = any_widths.then_some(widths);
    curves.colors = any_colors.then_some(colors);
    let info = format!(
        "{} BasisCurves prim(s): {}",
        prims.len(),
        list(&prims.iter().map(|p| p.prim.as_str()).collect::<Vec<_>>())
    );
    Ok(UsdFile {
        file: StrandFile {
            format: Format::Usd,
            curves,
            follow_hairs: 0,
            info,
            warnings,
        },
        prims,
    })
}

/// A curve set checked and evaluated in its own space.
struct ReadSet {
    kind: CurveKind,
    counts: Vec<usize>,
    points: Vec<[f64; 3]>,
    lines: Vec<basis::Polyline>,
    skipped: usize,
    unused: usize,
    has_widths: bool,
    has_colors: bool,
    instances: Vec<[f64; 16]>,
}

/// The elements of a blob, `C` numbers each of `size` bytes.
fn blob<'a>(data: &'a [u8], b: &Blob, width: usize, size: usize, what: &str) -> Result<&'a [u8], String> {
    let bytes = (b[1] as usize)
        .checked_mul(width * size)
        .ok_or_else(|| format!("{what} is too large"))?;
    let start = b[0] as usize;
    data.get(start..start.saturating_add(bytes))
        .ok_or_else(|| format!("the USD reader's output is damaged ({what} runs past its end)"))
}

fn f32s(data: &[u8], b: &Blob, width: usize, what: &str) -> Result<Vec<f64>, String> {
    Ok(blob(data, b, width, 4, what)?
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64)
        .collect())
}

fn triples(v: Vec<f64>) -> Vec<[f64; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn read_set(set: &Set, data: &[u8]) -> Result<Option<ReadSet>, String> {
    let kind = CurveKind::parse(&set.ty, &set.basis, &set.wrap)?;
    let Some(cb) = &set.counts else { return Ok(None) };
    let counts: Vec<i64> = blob(data, cb, 1, 8, "curveVertexCounts")?
        .chunks_exact(8)
        .map(|c| i64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect();
    if counts.is_empty() {
        return Ok(None);
    }
    if let Some((i, c)) = counts.iter().enumerate().find(|(_, c)| **c < 0) {
        return Err(format!("curveVertexCounts[{i}] is {c}: a count must be 0 or more"));
    }
    let counts: Vec<usize> = counts.into_iter().map(|c| c as usize).collect();
    let total = counts
        .iter()
        .try_fold(0usize, |a, &c| a.checked_add(c))
        .unwrap_or(usize::MAX);
    // Counts without points describe a topology only (as in OpenUSD's
    // schema tests): nothing to draw, as in USD's own renderers.
    let Some(pb) = &set.points else { return Ok(None) };
    let points = triples(f32s(data, pb, 3, "points")?);
    if points.len() != total {
        return Err(format!(
            "curveVertexCounts adds up to {total} points but points has {}",
            points.len()
        ));
    }
    if let Some((k, p)) = points
        .iter()
        .enumerate()
        .find(|(_, p)| !p.iter().all(|c| c.is_finite()))
    {
        return Err(format!("points[{k}] is not finite: {p:?}"));
    }
    if !set.matrix.iter().all(|m| m.is_finite()) {
        return Err("its transform is not finite".into());
    }
    // The number of varying values a curve has, valid or not, as USD counts them.
    let varying: usize = counts.iter().map(|&n| kind.varying_count(n)).sum();
    let widths = match &set.widths {
        None => None,
        Some(pv) => Some(primvar(pv, data, 1, &counts, total, varying, "widths")?),
    };
    if let Some((_, w)) = &widths {
        if let Some((k, x)) = w.iter().enumerate().find(|(_, x)| !(x[0].is_finite() && x[0] >= 0.0)) {
            return Err(format!("widths[{k}] is {}: a width must be a finite number >= 0", x[0]));
        }
    }
    let colors = match &set.colors {
        None => None,
        Some(pv) => Some(primvar(pv, data, 3, &counts, total, varying, "primvars:displayColor")?),
    };
    if let Some((_, c)) = &colors {
        if let Some((k, x)) = c.iter().enumerate().find(|(_, x)| !x.iter().all(|v| v.is_finite())) {
            return Err(format!("primvars:displayColor[{k}] is not finite: {x:?}"));
        }
    }
    let instances = match &set.instances {
        None => Vec::new(),
        Some(i) => {
            let m: Vec<[f64; 16]> = blob(data, &i.data, 16, 8, "instance transforms")?
                .chunks_exact(128)
                .map(|c| std::array::from_fn(|k| f64::from_le_bytes(c[8 * k..8 * k + 8].try_into().expect("8"))))
                .collect();
            if m.iter().any(|m| !m.iter().all(|x| x.is_finite())) {
                return Err("an instance transform of its point instancer is not finite".into());
            }
            m
        }
    };

    let mut lines = Vec::with_capacity(counts.len());
    let (mut skipped, mut first, mut vary_at) = (0, 0, 0);
    let unused = counts.iter().filter(|&&n| kind.unused(n) > 0).count();
    for (g, &n) in counts.iter().enumerate() {
        let pts = &points[first..first + n];
        let segments = kind.segments(n);
        let m = kind.varying_count(n);
        let span = Span {
            curve: g,
            first,
            n,
            vary_at,
            m,
        };
        let length: f64 = pts.windows(2).map(|w| dist(w[0], w[1])).sum();
        match segments {
            Some(s) if length > 0.0 => lines.push(basis::evaluate(
                &kind,
                s,
                &Curve {
                    points: pts,
                    widths: widths.as_ref().map(|v| span.rate(v)),
                    colors: colors.as_ref().map(|v| span.rate(v)),
                },
            )),
            _ => skipped += 1,
        }
        first += n;
        vary_at += m;
    }
    Ok(Some(ReadSet {
        kind,
        counts,
        points,
        lines,
        skipped,
        unused,
        has_widths: widths.is_some(),
        has_colors: colors.is_some(),
        instances,
    }))
}

/// Where one curve's values are in a curve set's primvars.
struct Span {
    curve: usize,
    first: usize,
    n: usize,
    vary_at: usize,
    m: usize,
}

impl Span {
    fn rate<'a, const C: usize>(&self, v: &'a (Interpolation, Vec<[f64; C]>)) -> Rate<'a, C> {
        match v.0 {
            Interpolation::Constant => Rate::Constant(v.1[0]),
            Interpolation::Uniform => Rate::Constant(v.1[self.curve]),
            Interpolation::Varying => Rate::Varying(&v.1[self.vary_at..self.vary_at + self.m]),
            Interpolation::Vertex => Rate::Vertex(&v.1[self.first..self.first + self.n]),
        }
    }
}

/// A primvar's values, checked against the count its interpolation needs.
fn primvar<const C: usize>(
    pv: &Primvar,
    data: &[u8],
    width: usize,
    counts: &[usize],
    vertices: usize,
    varying: usize,
    name: &str,
) -> Result<(Interpolation, Vec<[f64; C]>), String> {
    let interp = Interpolation::parse(&pv.interpolation).ok_or_else(|| {
        format!(
            "{name} has interpolation '{}': expected constant, uniform, varying or vertex",
            pv.interpolation
        )
    })?;
    let values: Vec<[f64; C]> = f32s(data, &pv.data, width, name)?
        .chunks_exact(C)
        .map(|c| std::array::from_fn(|k| c[k]))
        .collect();
    let need = match interp {
        Interpolation::Constant => 1,
        Interpolation::Uniform => counts.len(),
        Interpolation::Varying => varying,
        Interpolation::Vertex => vertices,
    };
    // A constant primvar may hold more than one value; USD uses the first.
    let ok = if interp == Interpolation::Constant {
        !values.is_empty()
    } else {
        values.len() == need
    };
    if !ok {
        return Err(format!(
            "{name} has {} values, but {interp} interpolation over {} curves of {vertices} points needs {need}",
            values.len(),
            counts.len()
        ));
    }
    Ok((interp, values))
}

/// The first few names of a list, for one line of a message.
fn list(names: &[&str]) -> String {
    const SHOWN: usize = 4;
    let mut s = names.iter().take(SHOWN).copied().collect::<Vec<_>>().join(", ");
    if names.len() > SHOWN {
        s += &format!(" and {} more", names.len() - SHOWN);
    }
    s
}

/// `p · M` for a row point and USD's row-major 4×4 matrix.
fn apply(m: &[f64; 16], p: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|j| p[0] * m[j] + p[1] * m[4 + j] + p[2] * m[8 + j] + m[12 + j])
}

/// `A · B`, row-major.
fn mul(a: &[f64; 16], b: &[f64; 16]) -> [f64; 16] {
    std::array::from_fn(|k| {
        let (r, c) = (k / 4, k % 4);
        (0..4).map(|i| a[4 * r + i] * b[4 * i + c]).sum()
    })
}

/// How a transform scales widths: the cube root of its volume scale.
fn width_scale(m: &[f64; 16]) -> f64 {
    let det =
        m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) + m[2] * (m[4] * m[9] - m[5] * m[8]);
    det.abs().cbrt()
}
