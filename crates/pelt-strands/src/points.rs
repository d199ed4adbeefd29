//! Point files for particles: PLY (ASCII and binary, either byte order)
//! and CSV with a header row, as Houdini, Blender and most simulators
//! write them.
//!
//! A point has a position and, when the file has them, a radius, a colour,
//! a velocity and an opacity. Attributes are found by name, in the
//! spellings those tools use:
//!
//! | attribute | names |
//! | --- | --- |
//! | position | `x y z`, or `P` as `P_x`, `P.x`, `P[0]`, `Px` … |
//! | radius | `radius`, `pscale` (Houdini), or `width` (a diameter, halved) |
//! | colour | `red green blue`, `r g b`, or `Cd` (as for `P`, components `r g b`, `x y z` or `0 1 2`) |
//! | velocity | `vx vy vz`, or `v` (as for `P`) |
//! | opacity | `alpha`, `opacity` |
//!
//! Colours are linear. An 8- or 16-bit PLY colour (`uchar red`, the
//! scanner convention) is display-referred sRGB and is decoded to linear.
//! Every value is checked (finite; radius > 0; colour ≥ 0; opacity in
//! [0, 1]) and the first bad one is reported with its line or byte.

use std::path::Path;

use crate::{files, Location, ParseError, ReadError};

/// The most points a file may hold: the renderer numbers its objects with
/// 32 bits.
pub const MAX_POINTS: u64 = 1 << 31;

/// Points as read, in a flat layout; the optional attributes have one
/// entry per point when present.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Points {
    /// Positions.
    pub positions: Vec<[f32; 3]>,
    /// Radius per point, in the file's units.
    pub radii: Option<Vec<f32>>,
    /// Linear colour per point.
    pub colors: Option<Vec<[f32; 3]>>,
    /// Velocity per point, file units per unit time.
    pub velocities: Option<Vec<[f32; 3]>>,
    /// Opacity per point, in [0, 1].
    pub opacities: Option<Vec<f32>>,
}

impl Points {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// Which format a point file is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointFormat {
    /// PLY, `format ascii 1.0`.
    PlyAscii,
    /// PLY, `format binary_little_endian 1.0`.
    PlyLittleEndian,
    /// PLY, `format binary_big_endian 1.0`.
    PlyBigEndian,
    /// Comma-separated values with a header row.
    Csv,
}

impl std::fmt::Display for PointFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PointFormat::PlyAscii => "PLY ASCII",
            PointFormat::PlyLittleEndian => "PLY binary little-endian",
            PointFormat::PlyBigEndian => "PLY binary big-endian",
            PointFormat::Csv => "CSV",
        })
    }
}

/// Reads a point file: PLY by its magic bytes, else CSV by its extension.
pub fn read(path: &Path) -> Result<(PointFormat, Points), ReadError> {
    let fail = |error| ReadError {
        path: path.to_path_buf(),
        error,
    };
    let bytes = files::read_regular(path, files::MAX_FILE_BYTES).map_err(|m| {
        fail(ParseError {
            location: Location::File,
            message: m.to_string(),
        })
    })?;
    parse(&bytes, path).map_err(fail)
}

/// Parses the bytes of a point file named `path` (the name picks CSV).
pub fn parse(bytes: &[u8], path: &Path) -> Result<(PointFormat, Points), ParseError> {
    let bytes = files::strip_bom(bytes);
    if bytes.starts_with(b"ply") {
        return crate::ply::parse(bytes);
    }
    let ext = files::extension(path);
    match ext.as_str() {
        "csv" => Ok((PointFormat::Csv, parse_csv(bytes)?)),
        "ply" => Err(ParseError::at_byte(0, "not a PLY file: it does not start with 'ply'")),
        _ => Err(ParseError {
            location: Location::File,
            message: format!("unknown point format '.{ext}': expected .ply or .csv"),
        }),
    }
}

/// Where each attribute is among a record's values.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Columns {
    pub position: [usize; 3],
    /// Column, and a factor (½ for a diameter).
    pub radius: Option<(usize, f32)>,
    pub color: Option<[usize; 3]>,
    pub velocity: Option<[usize; 3]>,
    pub opacity: Option<usize>,
}

/// Finds a three-component attribute among `names`: each plain triple, or
/// `base` with any separator and component spelling.
fn triple(names: &[&str], plain: &[[&str; 3]], bases: &[&str], comps: &[[&str; 3]]) -> Option<[usize; 3]> {
    let find = |n: &str| names.iter().position(|m| *m == n);
    let try3 = |t: [String; 3]| -> Option<[usize; 3]> { Some([find(&t[0])?, find(&t[1])?, find(&t[2])?]) };
    for p in plain {
        if let Some(c) = try3(p.map(String::from)) {
            return Some(c);
        }
    }
    for b in bases {
        for c in comps {
            for sep in ["_", ".", ""] {
                if let Some(found) = try3(c.map(|s| format!("{b}{sep}{s}"))) {
                    return Some(found);
                }
            }
        }
        if let Some(found) = try3([0, 1, 2].map(|i| format!("{b}[{i}]"))) {
            return Some(found);
        }
    }
    None
}

const XYZ: [&str; 3] = ["x", "y", "z"];

impl Columns {
    /// Maps attribute names (PLY properties or CSV headers) to columns.
    pub fn find(names: &[&str]) -> Result<Columns, String> {
        let position = triple(names, &[XYZ], &["P"], &[XYZ, ["0", "1", "2"]]).ok_or_else(|| {
            format!(
                "no position: expected columns x, y, z (or P_x, P_y, P_z); found {}",
                names.join(", ")
            )
        })?;
        let one = |cands: &[&str]| cands.iter().find_map(|c| names.iter().position(|n| n == c));
        let radius = one(&["radius", "pscale"])
            .map(|c| (c, 1.0))
            .or_else(|| one(&["width"]).map(|c| (c, 0.5)));
        let color = triple(
            names,
            &[["red", "green", "blue"], ["r", "g", "b"]],
            &["Cd"],
            &[["r", "g", "b"], XYZ, ["0", "1", "2"]],
        );
        let velocity = triple(names, &[["vx", "vy", "vz"]], &["v"], &[XYZ, ["0", "1", "2"]]);
        let opacity = one(&["alpha", "opacity", "Alpha"]);
        Ok(Columns {
            position,
            radius,
            color,
            velocity,
            opacity,
        })
    }

    /// An empty `Points` with room for `n` and the attributes present.
    pub fn points(&self, n: usize) -> Points {
        Points {
            positions: Vec::with_capacity(n),
            radii: self.radius.map(|_| Vec::with_capacity(n)),
            colors: self.color.map(|_| Vec::with_capacity(n)),
            velocities: self.velocity.map(|_| Vec::with_capacity(n)),
            opacities: self.opacity.map(|_| Vec::with_capacity(n)),
        }
    }

    /// Checks point `k`'s values (`value(c)` reads column c, colours
    /// through `color`) and appends it, or says what is wrong.
    pub fn push(
        &self,
        out: &mut Points,
        k: usize,
        value: impl Fn(usize) -> f64,
        color: impl Fn(usize) -> f64,
    ) -> Result<(), String> {
        let vec3 = |c: [usize; 3], f: &dyn Fn(usize) -> f64| c.map(|i| f(i) as f32);
        let p = vec3(self.position, &value);
        if !p.iter().all(|v| v.is_finite()) {
            return Err(format!("point {k}: position {p:?} is not finite"));
        }
        out.positions.push(p);
        if let (Some((c, scale)), Some(r)) = (self.radius, out.radii.as_mut()) {
            let v = value(c) as f32 * scale;
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("point {k}: radius {v} is not a number > 0"));
            }
            r.push(v);
        }
        if let (Some(c), Some(cs)) = (self.color, out.colors.as_mut()) {
            let v = vec3(c, &color);
            if !v.iter().all(|x| x.is_finite() && *x >= 0.0) {
                return Err(format!("point {k}: colour {v:?} is not finite and >= 0"));
            }
            cs.push(v);
        }
        if let (Some(c), Some(vs)) = (self.velocity, out.velocities.as_mut()) {
            let v = vec3(c, &value);
            if !v.iter().all(|x| x.is_finite()) {
                return Err(format!("point {k}: velocity {v:?} is not finite"));
            }
            vs.push(v);
        }
        if let (Some(c), Some(os)) = (self.opacity, out.opacities.as_mut()) {
            let v = value(c) as f32;
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("point {k}: opacity {v} is not in [0, 1]"));
            }
            os.push(v);
        }
        Ok(())
    }
}

/// The sRGB transfer function, decoded: display value in [0, 1] → linear.
pub(crate) fn srgb_to_linear(v: f64) -> f64 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

fn parse_csv(bytes: &[u8]) -> Result<Points, ParseError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .flexible(true)
        .from_reader(bytes);
    let line_of = |p: Option<&csv::Position>| p.map_or(1, |p| p.line() as usize);
    let headers = reader
        .headers()
        .map_err(|e| ParseError::at_line(line_of(e.position()), format!("cannot read the header row: {e}")))?
        .clone();
    let names: Vec<&str> = headers.iter().collect();
    if names.iter().all(|n| n.is_empty()) {
        return Err(ParseError {
            location: Location::File,
            message: "empty: expected a header row naming x, y, z".into(),
        });
    }
    let cols = Columns::find(&names).map_err(|m| ParseError::at_line(1, m))?;
    // A row is at least one byte per column.
    let mut out = cols.points((bytes.len() / (2 * names.len().max(1))).min(1 << 20));
    let mut record = csv::StringRecord::new();
    let mut k = 0usize;
    loop {
        let more = reader
            .read_record(&mut record)
            .map_err(|e| ParseError::at_line(line_of(e.position()), format!("{e}")))?;
        if !more {
            break;
        }
        let line = line_of(record.position());
        if record.len() != names.len() {
            return Err(ParseError::at_line(
                line,
                format!("{} values, but the header names {} columns", record.len(), names.len()),
            ));
        }
        let mut values = Vec::with_capacity(record.len());
        for (c, field) in record.iter().enumerate() {
            let v: f64 = field
                .parse()
                .map_err(|_| ParseError::at_line(line, format!("column '{}': '{field}' is not a number", names[c])))?;
            values.push(v);
        }
        if k as u64 >= MAX_POINTS {
            return Err(ParseError::at_line(line, format!("more than {MAX_POINTS} points")));
        }
        cols.push(&mut out, k, |c| values[c], |c| values[c])
            .map_err(|m| ParseError::at_line(line, m))?;
        k += 1;
    }
    if out.is_empty() {
        return Err(ParseError {
            location: Location::File,
            message: "no points: the file has a header but no rows".into(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn csv(text: &str) -> Result<Points, String> {
        parse(text.as_bytes(), Path::new("p.csv"))
            .map(|(_, p)| p)
            .map_err(|e| format!("{:?}: {}", e.location, e.message))
    }

    #[test]
    fn csv_reads_every_attribute_by_its_houdini_names() {
        let p = csv("P[0],P[1],P[2],pscale,Cd[0],Cd[1],Cd[2],v[0],v[1],v[2],alpha\n\
                     1,2,3,0.5,0.1,0.2,0.3,4,5,6,0.75\n\
                     # a comment\n\
                     -1, 0, 1e-3, 2, 1, 1, 1, 0, 0, 0, 1\n")
        .unwrap();
        assert_eq!(p.positions, vec![[1.0, 2.0, 3.0], [-1.0, 0.0, 1e-3]]);
        assert_eq!(p.radii, Some(vec![0.5, 2.0]));
        assert_eq!(p.colors.as_ref().unwrap()[0], [0.1, 0.2, 0.3]);
        assert_eq!(p.velocities.as_ref().unwrap()[0], [4.0, 5.0, 6.0]);
        assert_eq!(p.opacities, Some(vec![0.75, 1.0]));
        let q = csv("x,y,z,width,vx,vy,vz\n0,0,0,0.5,1,2,3\n").unwrap();
        assert_eq!(q.radii, Some(vec![0.25]));
        assert_eq!(q.velocities, Some(vec![[1.0, 2.0, 3.0]]));
        assert_eq!(q.colors, None);
    }

    #[test]
    fn bad_csv_is_located() {
        for (text, expect) in [
            ("a,b,c\n1,2,3\n", "Line(1): no position"),
            ("x,y,z\n1,2,3\n1,2\n", "Line(3): 2 values"),
            ("x,y,z\n1,2,3\n1,nan,3\n", "Line(3): point 1: position"),
            ("x,y,z\n1,two,3\n", "Line(2): column 'y': 'two' is not a number"),
            ("x,y,z,radius\n1,2,3,-1\n", "Line(2): point 0: radius -1"),
            ("x,y,z,red,green,blue\n1,2,3,-1,0,0\n", "Line(2): point 0: colour"),
            ("x,y,z,alpha\n1,2,3,1.5\n", "Line(2): point 0: opacity 1.5"),
            ("x,y,z\n", "File: no points"),
            ("", "File: empty: expected a header row"),
        ] {
            let e = csv(text).unwrap_err();
            assert!(e.starts_with(expect), "{text:?}: {e}");
        }
        let e = parse(b"x", Path::new("p.txt")).unwrap_err();
        assert!(e.message.contains("unknown point format '.txt'"), "{}", e.message);
    }

    #[test]
    fn srgb_decodes_to_linear() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-12);
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-6);
    }
}
