//! PLY (Stanford polygon format) point clouds: the `vertex` element of an
//! ASCII or binary (little- or big-endian) file. Other elements (faces,
//! edges) are skipped; list properties are walked, not stored.
//!
//! The header's counts are checked against the bytes that follow before
//! anything is allocated, so a header that claims billions of points in a
//! small file is an error, not an exhausted allocator.

use crate::points::{srgb_to_linear, Columns, PointFormat, Points, MAX_POINTS};
use crate::ParseError;

/// A scalar type of a property.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    /// A colour in this type, as a linear value: integers are sRGB codes.
    fn color(self, v: f64) -> f64 {
        match self {
            Scalar::U8 => srgb_to_linear(v / 255.0),
            Scalar::U16 => srgb_to_linear(v / 65535.0),
            _ => v,
        }
    }

    fn read(self, b: &[u8], big: bool) -> f64 {
        macro_rules! get {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                (if big {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => get!(i16, 2),
            Scalar::U16 => get!(u16, 2),
            Scalar::I32 => get!(i32, 4),
            Scalar::U32 => get!(u32, 4),
            Scalar::F32 => get!(f32, 4),
            Scalar::F64 => get!(f64, 8),
        }
    }
}

#[derive(Clone, Debug)]
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

impl Property {
    fn name(&self) -> &str {
        match self {
            Property::Scalar(n, _) | Property::List(n, _, _) => n,
        }
    }
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: u64,
    properties: Vec<Property>,
}

/// Parses a whole PLY file.
pub(crate) fn parse(bytes: &[u8]) -> Result<(PointFormat, Points), ParseError> {
    let (format, elements, body, header_lines) = header(bytes)?;
    let Some(vi) = elements.iter().position(|e| e.name == "vertex") else {
        return Err(ParseError::at_line(1, "no 'vertex' element: a point file needs one"));
    };
    let vertex = &elements[vi];
    let names: Vec<&str> = vertex.properties.iter().map(|p| p.name()).collect();
    let cols = Columns::find(&names).map_err(|m| ParseError::at_line(1, format!("vertex element: {m}")))?;
    if vertex.count == 0 {
        return Err(ParseError::at_line(1, "no points: the vertex element has count 0"));
    }
    if vertex.count > MAX_POINTS {
        return Err(ParseError::at_line(
            1,
            format!(
                "{} vertices, more than the {MAX_POINTS} a point file may hold",
                vertex.count
            ),
        ));
    }
    let types: Vec<Scalar> = vertex
        .properties
        .iter()
        .map(|p| match p {
            Property::Scalar(_, t) => *t,
            Property::List(_, _, t) => *t,
        })
        .collect();
    let color_type = |c: usize| types[c];
    let points = match format {
        PointFormat::PlyAscii => ascii(&bytes[body..], header_lines, &elements, vi, &cols, &color_type)?,
        _ => binary(
            bytes,
            body,
            format == PointFormat::PlyBigEndian,
            &elements,
            vi,
            &cols,
            &color_type,
        )?,
    };
    Ok((format, points))
}

type Header = (PointFormat, Vec<Element>, usize, usize);

/// The header: format, elements, where the body starts, and its lines.
fn header(bytes: &[u8]) -> Result<Header, ParseError> {
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut at = 0usize;
    let mut line_no = 0usize;
    loop {
        line_no += 1;
        let Some(len) = bytes[at..].iter().position(|&c| c == b'\n') else {
            return Err(ParseError::at_line(line_no, "the header has no 'end_header' line"));
        };
        let raw = &bytes[at..at + len];
        at += len + 1;
        let line = std::str::from_utf8(raw)
            .map_err(|_| ParseError::at_line(line_no, "the header is not text"))?
            .trim_end_matches('\r')
            .trim();
        let words: Vec<&str> = line.split_whitespace().collect();
        let bad = |m: String| ParseError::at_line(line_no, m);
        match words.as_slice() {
            ["ply"] if line_no == 1 => {}
            _ if line_no == 1 => return Err(bad("not a PLY file: the first line is not 'ply'".into())),
            ["format", f, v] => {
                if *v != "1.0" {
                    return Err(bad(format!("PLY version {v}: only 1.0 is read")));
                }
                format = Some(match *f {
                    "ascii" => PointFormat::PlyAscii,
                    "binary_little_endian" => PointFormat::PlyLittleEndian,
                    "binary_big_endian" => PointFormat::PlyBigEndian,
                    other => return Err(bad(format!("unknown PLY format '{other}'"))),
                });
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            ["element", name, count] => {
                let count: u64 = count
                    .parse()
                    .map_err(|_| bad(format!("element '{name}': count '{count}' is not a whole number >= 0")))?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            ["property", "list", ct, it, name] => {
                let e = elements
                    .last_mut()
                    .ok_or_else(|| bad("a property before any element".into()))?;
                let (Some(c), Some(i)) = (Scalar::parse(ct), Scalar::parse(it)) else {
                    return Err(bad(format!("property list '{name}': unknown type '{ct}' or '{it}'")));
                };
                if matches!(c, Scalar::F32 | Scalar::F64) {
                    return Err(bad(format!(
                        "property list '{name}': a list count must be an integer type"
                    )));
                }
                e.properties.push(Property::List(name.to_string(), c, i));
            }
            ["property", t, name] => {
                let e = elements
                    .last_mut()
                    .ok_or_else(|| bad("a property before any element".into()))?;
                let t = Scalar::parse(t).ok_or_else(|| bad(format!("property '{name}': unknown type '{t}'")))?;
                e.properties.push(Property::Scalar(name.to_string(), t));
            }
            ["end_header"] => break,
            _ => return Err(bad(format!("unexpected header line '{line}'"))),
        }
    }
    let format = format.ok_or_else(|| ParseError::at_line(line_no, "the header has no 'format' line"))?;
    Ok((format, elements, at, line_no))
}

fn ascii(
    body: &[u8],
    header_lines: usize,
    elements: &[Element],
    vi: usize,
    cols: &Columns,
    color_type: &dyn Fn(usize) -> Scalar,
) -> Result<Points, ParseError> {
    let text = std::str::from_utf8(body).map_err(|e| {
        let line = header_lines + body[..e.valid_up_to()].iter().filter(|&&c| c == b'\n').count() + 1;
        ParseError::at_line(line, "not UTF-8 text")
    })?;
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (header_lines + i + 1, l))
        .filter(|(_, l)| !l.trim().is_empty());
    let vertex = &elements[vi];
    // Each item takes at least one line; refuse counts the text cannot hold.
    let available = text.lines().count() as u64;
    let before: u64 = elements[..vi].iter().map(|e| e.count).sum();
    if before.saturating_add(vertex.count) > available {
        return Err(ParseError::at_line(
            header_lines + available as usize,
            format!(
                "the file ends after {available} lines of data, but the header promises {} items",
                before.saturating_add(vertex.count)
            ),
        ));
    }
    for e in &elements[..vi] {
        for _ in 0..e.count {
            lines.next();
        }
    }
    let mut out = cols.points(vertex.count as usize);
    let mut values = Vec::new();
    for k in 0..vertex.count as usize {
        let Some((n, line)) = lines.next() else {
            return Err(ParseError::at_line(
                header_lines + available as usize,
                format!("the file ends after vertex {k} of {}", vertex.count),
            ));
        };
        values.clear();
        let mut words = line.split_whitespace();
        let mut next = |what: &str| -> Result<f64, ParseError> {
            let w = words
                .next()
                .ok_or_else(|| ParseError::at_line(n, format!("vertex {k}: the line ends before '{what}'")))?;
            w.parse::<f64>()
                .map_err(|_| ParseError::at_line(n, format!("vertex {k}: '{what}' = '{w}' is not a number")))
        };
        for p in &vertex.properties {
            match p {
                Property::Scalar(name, _) => values.push(next(name)?),
                Property::List(name, _, _) => {
                    let c = next(name)?;
                    if !(c >= 0.0 && c.fract() == 0.0 && c <= 1e6) {
                        return Err(ParseError::at_line(n, format!("vertex {k}: list '{name}' count {c}")));
                    }
                    for _ in 0..c as usize {
                        next(name)?;
                    }
                    values.push(f64::NAN);
                }
            }
        }
        cols.push(&mut out, k, |c| values[c], |c| color_type(c).color(values[c]))
            .map_err(|m| ParseError::at_line(n, m))?;
    }
    Ok(out)
}

fn binary(
    bytes: &[u8],
    body: usize,
    big: bool,
    elements: &[Element],
    vi: usize,
    cols: &Columns,
    color_type: &dyn Fn(usize) -> Scalar,
) -> Result<Points, ParseError> {
    let mut at = body;
    let short = |at: usize, what: String| {
        ParseError::at_byte(
            bytes.len(),
            format!("the file ends at byte {}, inside {what} (from byte {at})", bytes.len()),
        )
    };
    // Walks one item of `e`, reading its scalars into `values`.
    let item = |at: &mut usize, e: &Element, values: &mut Vec<f64>, k: u64| -> Result<(), ParseError> {
        values.clear();
        for p in &e.properties {
            match p {
                Property::Scalar(_, t) => {
                    let s = t.size();
                    let b = bytes
                        .get(*at..*at + s)
                        .ok_or_else(|| short(*at, format!("{} {k}", e.name)))?;
                    values.push(t.read(b, big));
                    *at += s;
                }
                Property::List(name, ct, it) => {
                    let b = bytes
                        .get(*at..*at + ct.size())
                        .ok_or_else(|| short(*at, format!("{} {k}", e.name)))?;
                    let c = ct.read(b, big);
                    if c < 0.0 {
                        return Err(ParseError::at_byte(
                            *at,
                            format!("{} {k}: list '{name}' count {c}", e.name),
                        ));
                    }
                    *at += ct.size();
                    let skip = c as usize * it.size();
                    if bytes.len() - *at < skip {
                        return Err(short(*at, format!("{} {k}", e.name)));
                    }
                    *at += skip;
                    values.push(f64::NAN);
                }
            }
        }
        Ok(())
    };
    let mut values = Vec::new();
    for e in &elements[..vi] {
        if e.properties.iter().all(|p| matches!(p, Property::Scalar(..))) {
            let stride: usize = e
                .properties
                .iter()
                .map(|p| match p {
                    Property::Scalar(_, t) => t.size(),
                    Property::List(..) => 0,
                })
                .sum();
            let skip = (stride as u64).saturating_mul(e.count);
            if ((bytes.len() - at) as u64) < skip {
                return Err(short(at, format!("element '{}'", e.name)));
            }
            at += skip as usize;
        } else {
            for k in 0..e.count {
                item(&mut at, e, &mut values, k)?;
            }
        }
    }
    let vertex = &elements[vi];
    // The smallest a vertex can be; a count the bytes cannot hold is refused
    // before anything is allocated.
    let least: u64 = vertex
        .properties
        .iter()
        .map(|p| match p {
            Property::Scalar(_, t) => t.size() as u64,
            Property::List(_, c, _) => c.size() as u64,
        })
        .sum();
    if least.saturating_mul(vertex.count) > (bytes.len() - at) as u64 {
        return Err(ParseError::at_byte(
            bytes.len(),
            format!(
                "the file ends at byte {}: {} vertices of at least {least} bytes need {} bytes from byte {at}",
                bytes.len(),
                vertex.count,
                least.saturating_mul(vertex.count)
            ),
        ));
    }
    let mut out = cols.points(vertex.count as usize);
    for k in 0..vertex.count {
        let start = at;
        item(&mut at, vertex, &mut values, k)?;
        cols.push(&mut out, k as usize, |c| values[c], |c| color_type(c).color(values[c]))
            .map_err(|m| ParseError::at_byte(start, m))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::points::parse as parse_points;
    use std::path::Path;

    fn read(bytes: &[u8]) -> Result<(PointFormat, Points), String> {
        parse_points(bytes, Path::new("p.ply")).map_err(|e| format!("{:?}: {}", e.location, e.message))
    }

    const ASCII: &str = "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 2\n\
        property float x\nproperty float y\nproperty float z\nproperty float pscale\n\
        property uchar red\nproperty uchar green\nproperty uchar blue\n\
        property float vx\nproperty float vy\nproperty float vz\n\
        element face 1\nproperty list uchar int vertex_indices\nend_header\n\
        1 2 3 0.5 255 0 128 1 0 0\n-1 -2 -3 0.25 0 255 0 0 0 -1\n3 0 1 0\n";

    /// The same points as [`ASCII`], binary, with a face element first.
    fn binary(big: bool) -> Vec<u8> {
        let mut b = format!(
            "ply\nformat binary_{}_endian 1.0\nelement face 1\nproperty list uchar int vertex_indices\n\
             element vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty double pscale\n\
             property uchar red\nproperty uchar green\nproperty uchar blue\n\
             property float vx\nproperty float vy\nproperty float vz\nend_header\n",
            if big { "big" } else { "little" }
        )
        .into_bytes();
        b.push(3);
        for i in [0i32, 1, 0] {
            b.extend(if big { i.to_be_bytes() } else { i.to_le_bytes() });
        }
        for (p, r, c, v) in [
            ([1.0f32, 2.0, 3.0], 0.5f64, [255u8, 0, 128], [1.0f32, 0.0, 0.0]),
            ([-1.0, -2.0, -3.0], 0.25, [0, 255, 0], [0.0, 0.0, -1.0]),
        ] {
            for x in p {
                b.extend(if big { x.to_be_bytes() } else { x.to_le_bytes() });
            }
            b.extend(if big { r.to_be_bytes() } else { r.to_le_bytes() });
            b.extend(c);
            for x in v {
                b.extend(if big { x.to_be_bytes() } else { x.to_le_bytes() });
            }
        }
        b
    }

    fn check(p: &Points) {
        assert_eq!(p.positions, vec![[1.0, 2.0, 3.0], [-1.0, -2.0, -3.0]]);
        assert_eq!(p.radii, Some(vec![0.5, 0.25]));
        let c = p.colors.as_ref().unwrap();
        assert_eq!(c[0][0], 1.0);
        assert!((c[0][2] - srgb_to_linear(128.0 / 255.0) as f32).abs() < 1e-7);
        assert_eq!(p.velocities.as_ref().unwrap()[1], [0.0, 0.0, -1.0]);
    }

    #[test]
    fn ascii_and_binary_ply_of_both_byte_orders_agree() {
        let (f, a) = read(ASCII.as_bytes()).unwrap();
        assert_eq!(f, PointFormat::PlyAscii);
        check(&a);
        for big in [false, true] {
            let (f, b) = read(&binary(big)).unwrap();
            assert_eq!(
                f,
                if big {
                    PointFormat::PlyBigEndian
                } else {
                    PointFormat::PlyLittleEndian
                }
            );
            check(&b);
        }
    }

    #[test]
    fn every_truncation_of_a_binary_ply_is_an_error() {
        let b = binary(false);
        let body = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        for cut in body..b.len() {
            let e = read(&b[..cut]).unwrap_err();
            assert!(e.contains("the file ends"), "cut {cut}: {e}");
        }
    }

    #[test]
    fn bad_ply_is_located() {
        let ascii = |body: &str| {
            format!("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nproperty float radius\nend_header\n{body}")
        };
        for (bytes, expect) in [
            (ascii("1 2 3 0.5\n").into_bytes(), ""),
            (ascii("1 2 nan 0.5\n").into_bytes(), "Line(9): point 0: position"),
            (ascii("1 2 3 -0.5\n").into_bytes(), "Line(9): point 0: radius -0.5"),
            (ascii("1 2 3\n").into_bytes(), "Line(9): vertex 0: the line ends before 'radius'"),
            (ascii("1 2 x 1\n").into_bytes(), "Line(9): vertex 0: 'z' = 'x' is not a number"),
            (ascii("").into_bytes(), "Line(8): the file ends after 0 lines"),
            (b"ply\nformat ascii 1.0\nelement vertex 1\n".to_vec(), "Line(4): the header has no 'end_header'"),
            (b"ply\nformat ascii 2.0\nend_header\n".to_vec(), "Line(2): PLY version 2.0"),
            (b"ply\nformat ascii 1.0\nelement vertex -3\nend_header\n".to_vec(), "Line(3): element 'vertex': count '-3'"),
            (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n".to_vec(), "Line(1): vertex element: no position"),
            (b"ply\nformat ascii 1.0\nelement face 1\nend_header\n".to_vec(), "Line(1): no 'vertex' element"),
            (b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0".to_vec(), "Line(1): 4000000000 vertices, more than"),
            (b"ply\nformat binary_little_endian 1.0\nelement vertex 400000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0".to_vec(), "Byte("),
            (b"ply\nformat ascii 1.0\nproperty float x\nend_header\n".to_vec(), "Line(3): a property before any element"),
            (b"plyx\n".to_vec(), "Line(1): not a PLY file"),
        ] {
            match read(&bytes) {
                Ok(_) => assert!(expect.is_empty(), "{expect}: read fine"),
                Err(e) => assert!(!expect.is_empty() && e.starts_with(expect), "expected {expect:?}, got {e}"),
            }
        }
    }
}
