//! OBJ polylines: `v x y z` vertices and `l i j k …` line elements.
//!
//! Widths, in order of precedence:
//! - a sidecar file `NAME.obj.widths` with one number per `v`, in order;
//! - a comment `# width W` sets the width of the `l` elements after it;
//! - otherwise none, and the scene's `width` applies.
//!
//! Faces and other elements are ignored: this reader is for curves.

use crate::{check_strand, Curves, Format, ParseError, StrandFile};

/// Files are read in pieces of about this many bytes, cut at line ends,
/// in parallel; a smaller file is one piece.
const PIECE: usize = 4 << 20;

/// One `l` element of a piece, its indices not yet resolved.
struct Element {
    /// Line number within the piece, from 1.
    line: usize,
    /// The piece's `v` lines before it.
    vertices_before: usize,
    /// Its `indices` of the piece.
    indices: std::ops::Range<usize>,
    /// The width a `# width` comment earlier in the piece set; `None`:
    /// whatever the pieces before left.
    width: Option<f32>,
}

/// What one piece of the file holds, in order, up to its first error.
#[derive(Default)]
struct Piece {
    vertices: Vec<[f32; 3]>,
    elements: Vec<Element>,
    /// Every element's vertex indices, as written (1-based, or negative).
    indices: Vec<i64>,
    /// The width the piece's last `# width` comment set.
    last_width: Option<f32>,
    /// Its number of lines.
    lines: usize,
    /// The first malformed line: (line within the piece, message).
    error: Option<(usize, String)>,
}

/// Tokenizes one piece: vertices parsed, elements kept as written. OBJ's
/// separators are ASCII whitespace: scanning bytes, not chars, with no
/// allocation per line.
fn read_piece(text: &str) -> Piece {
    let mut p = Piece::default();
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        p.lines = n;
        let line = raw.trim_ascii();
        if let Some(comment) = line.strip_prefix('#') {
            let mut w = comment.split_ascii_whitespace();
            if w.next() == Some("width") {
                let v = w
                    .next()
                    .and_then(|x| x.parse::<f32>().ok())
                    .filter(|v| v.is_finite() && *v >= 0.0);
                match v {
                    Some(v) => p.last_width = Some(v),
                    None => {
                        p.error = Some((n, "'# width' needs a finite number >= 0".into()));
                        return p;
                    }
                }
            }
            continue;
        }
        let mut w = line.split_ascii_whitespace();
        match w.next() {
            Some("v") => {
                let mut coordinate = || w.next().map(|x| x.parse::<f32>());
                let (Some(Ok(x)), Some(Ok(y)), Some(Ok(z))) = (coordinate(), coordinate(), coordinate()) else {
                    p.error = Some((n, format!("expected 'v x y z', found '{line}'")));
                    return p;
                };
                if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                    p.error = Some((n, "the vertex is not finite".into()));
                    return p;
                }
                p.vertices.push([x, y, z]);
            }
            Some("l") => {
                let first = p.indices.len();
                for tok in w {
                    let idx = tok.split_once('/').map_or(tok, |(v, _)| v);
                    match idx.parse::<i64>() {
                        Ok(k) => p.indices.push(k),
                        Err(_) => {
                            p.error = Some((n, format!("bad vertex index '{tok}'")));
                            return p;
                        }
                    }
                }
                p.elements.push(Element {
                    line: n,
                    vertices_before: p.vertices.len(),
                    indices: first..p.indices.len(),
                    width: p.last_width,
                });
            }
            _ => {}
        }
    }
    p
}

/// `text` cut into pieces of about `size` bytes, each ending at a line end.
fn pieces(text: &str, size: usize) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = text;
    while rest.len() > size {
        let cut = rest.as_bytes()[size..].iter().position(|&b| b == b'\n');
        let Some(at) = cut.map(|c| size + c + 1) else { break };
        let (piece, tail) = rest.split_at(at);
        out.push(piece);
        rest = tail;
    }
    out.push(rest);
    out
}

/// Parses the text of an OBJ file; `vertex_widths` comes from a sidecar.
///
/// The pieces of a large file are tokenized in parallel ([`read_piece`]),
/// then joined in order: indices resolved against the vertices so far,
/// widths carried over, each strand checked. The result, and the first
/// error, are those of reading it line by line.
pub fn parse(data: &[u8], vertex_widths: Option<Vec<f32>>) -> Result<StrandFile, ParseError> {
    parse_in_pieces(data, vertex_widths, PIECE)
}

/// [`parse`], cut into pieces of about `piece` bytes.
fn parse_in_pieces(data: &[u8], vertex_widths: Option<Vec<f32>>, piece: usize) -> Result<StrandFile, ParseError> {
    use rayon::prelude::*;
    // A byte-order mark would otherwise hide the first `v` and shift every index.
    let data = crate::files::strip_bom(data);
    let text = std::str::from_utf8(data).map_err(|e| {
        let line = data[..e.valid_up_to()].iter().filter(|&&c| c == b'\n').count() + 1;
        ParseError::at_line(line, "not UTF-8 text")
    })?;
    let read: Vec<Piece> = pieces(text, piece).into_par_iter().map(read_piece).collect();
    let total_vertices: usize = read.iter().map(|p| p.vertices.len()).sum();
    let mut vertices: Vec<[f32; 3]> = Vec::with_capacity(total_vertices);
    let mut points = Vec::new();
    let mut offsets = vec![0usize];
    let mut widths: Vec<f32> = Vec::new();
    let mut any_width = false;
    let mut current_width: Option<f32> = None;
    let mut lines_seen = Vec::new();
    let mut line_offset = 0;
    for piece in read {
        let base = vertices.len();
        vertices.extend_from_slice(&piece.vertices);
        for e in &piece.elements {
            let n = line_offset + e.line;
            let so_far = base + e.vertices_before;
            let width = e.width.or(current_width);
            let first = points.len();
            for &k in &piece.indices[e.indices.clone()] {
                // 1-based; negative counts back from the last vertex.
                let v = if k > 0 { k - 1 } else { so_far as i64 + k };
                if k == 0 || v < 0 || v >= so_far as i64 {
                    return Err(ParseError::at_line(
                        n,
                        format!("vertex index {k} is out of range: {so_far} vertices so far"),
                    ));
                }
                points.push(vertices[v as usize]);
                lines_seen.push(v as usize);
                widths.push(width.unwrap_or(f32::NAN));
            }
            any_width |= width.is_some();
            check_strand(&points[first..], |_| ParseError::at_line(n, "")).map_err(|mut e| {
                e.message = format!("polyline {}: {}", offsets.len() - 1, e.message);
                e
            })?;
            offsets.push(points.len());
        }
        if let Some((line, message)) = piece.error {
            return Err(ParseError::at_line(line_offset + line, message));
        }
        current_width = piece.last_width.or(current_width);
        line_offset += piece.lines;
    }
    if offsets.len() == 1 {
        return Err(ParseError::at_line(line_offset.max(1), "no 'l' polylines in the file"));
    }
    let mut warnings = Vec::new();
    let edges = offsets.len() - 1;
    if edges > 1 && offsets.windows(2).all(|w| w[1] - w[0] == 2) {
        // Every element is one edge: Blender writes hair this way, each
        // hair a chain `l a b`, `l b c`, … Join the chains back into hairs,
        // so that taper and root-to-tip colour run along whole hairs.
        let chained = chain_edges(&mut points, &mut offsets, &mut widths, &mut lines_seen);
        if chained < edges {
            warnings.push(format!(
                "{edges} two-point 'l' edges chained into {chained} polylines (Blender's hair export)"
            ));
        }
    }
    let widths = match vertex_widths {
        Some(vw) => {
            if vw.len() != vertices.len() {
                return Err(ParseError::at_line(
                    1,
                    format!(
                        "the widths sidecar has {} values for {} vertices",
                        vw.len(),
                        vertices.len()
                    ),
                ));
            }
            Some(lines_seen.iter().map(|&v| vw[v]).collect())
        }
        None if any_width => {
            if widths.iter().any(|w| w.is_nan()) {
                return Err(ParseError::at_line(1, "some polylines come before any '# width' line"));
            }
            Some(widths)
        }
        None => None,
    };
    Ok(StrandFile {
        format: Format::Obj,
        curves: Curves {
            points,
            offsets,
            widths,
            colors: None,
        },
        follow_hairs: 0,
        info: String::new(),
        warnings,
    })
}

/// Joins consecutive two-point elements where one starts at the vertex the
/// previous ended on. Returns the number of polylines left.
fn chain_edges(
    points: &mut Vec<[f32; 3]>,
    offsets: &mut Vec<usize>,
    widths: &mut Vec<f32>,
    seen: &mut Vec<usize>,
) -> usize {
    let (mut p, mut o, mut w, mut v) = (Vec::new(), vec![0usize], Vec::new(), Vec::new());
    for (e, &a) in offsets[..offsets.len() - 1].iter().enumerate() {
        let b = a + 1;
        let continues = !v.is_empty() && *o.last().unwrap() < v.len() && v.last() == Some(&seen[a]);
        if !continues {
            if e > 0 {
                o.push(p.len());
            }
            p.push(points[a]);
            w.push(widths[a]);
            v.push(seen[a]);
        }
        p.push(points[b]);
        w.push(widths[b]);
        v.push(seen[b]);
    }
    o.push(p.len());
    (*points, *offsets, *widths, *seen) = (p, o, w, v);
    offsets.len() - 1
}

/// A widths sidecar: whitespace-separated numbers >= 0.
pub fn parse_widths(data: &[u8]) -> Result<Vec<f32>, ParseError> {
    let text = String::from_utf8_lossy(data);
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        for tok in line.split_whitespace() {
            let v: f32 = tok
                .parse()
                .map_err(|_| ParseError::at_line(i + 1, format!("'{tok}' is not a number")))?;
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParseError::at_line(
                    i + 1,
                    format!("width {v} is not a finite number >= 0"),
                ));
            }
            out.push(v);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Location;

    #[test]
    fn blender_edge_chains_become_whole_hairs() {
        // Two hairs of three points each, as Blender writes them: edges.
        let obj = "v 0 0 0\nv 0 1 0\nv 0 2 0\nv 1 0 0\nv 1 1 0\nv 1 2 0\nl 1 2\nl 2 3\nl 4 5\nl 5 6\n";
        let f = parse(obj.as_bytes(), None).unwrap();
        assert_eq!(f.curves.offsets, vec![0, 3, 6]);
        assert_eq!(f.curves.strand(1), &[[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 2.0, 0.0]]);
        assert_eq!(f.warnings.len(), 1, "{:?}", f.warnings);
        // With a widths sidecar, each chained point keeps its vertex's width.
        let f = parse(obj.as_bytes(), Some(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])).unwrap();
        assert_eq!(f.curves.widths, Some(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]));
        // Edges that do not continue one another stay apart.
        let apart = "v 0 0 0\nv 0 1 0\nv 1 0 0\nv 1 1 0\nl 1 2\nl 3 4\n";
        let f = parse(apart.as_bytes(), None).unwrap();
        assert_eq!(f.curves.offsets, vec![0, 2, 4]);
        assert!(f.warnings.is_empty());
    }

    #[test]
    fn a_byte_order_mark_does_not_shift_the_vertices() {
        let obj = "\u{feff}v 0 0 0\nv 0 1 0\nl 1 2\n";
        let f = parse(obj.as_bytes(), None).unwrap();
        assert_eq!(f.curves.points, vec![[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    }

    const OBJ: &str = "# curves\nv 0 0 0\nv 0 1 0\nv 0 2 0\nv 1 0 0\nv 1 1 0\n# width 0.02\nl 1 2 3\n# width 0.01\nl 4/1 -1\nf 1 2 3\n";

    #[test]
    fn reads_polylines_and_widths() {
        let f = parse(OBJ.as_bytes(), None).unwrap();
        assert_eq!(f.curves.offsets, vec![0, 3, 5]);
        assert_eq!(f.curves.strand(1), &[[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]);
        assert_eq!(f.curves.widths, Some(vec![0.02, 0.02, 0.02, 0.01, 0.01]));
        let side = parse_widths(b"0.1 0.2\n0.3 0.4 0.5\n").unwrap();
        let f = parse(OBJ.as_bytes(), Some(side)).unwrap();
        assert_eq!(f.curves.widths, Some(vec![0.1, 0.2, 0.3, 0.4, 0.5]));
        let plain = parse(b"v 0 0 0\nv 1 0 0\nl 1 2\n", None).unwrap();
        assert_eq!(plain.curves.widths, None);
    }

    #[test]
    fn pieces_read_as_the_whole_file() {
        // Cut after every few bytes, the file is the same: vertices and
        // negative indices across pieces, widths carried over, and each
        // error at the same line.
        let cases = [
            OBJ.to_string(),
            OBJ.replace("l 4/1 -1", "l 4 9"),
            OBJ.replace("v 1 1 0", "v 1 nan 0"),
            OBJ.replace("l 1 2 3", "l 1 x 3"),
            OBJ.replace("# width 0.01", "# width -1"),
            format!("{OBJ}l 2 -5\n"),
            format!("{OBJ}l 5 6\n"),
            "v 0 0 0\nv 0 1 0\n".to_string(),
        ];
        for text in &cases {
            let whole = parse_in_pieces(text.as_bytes(), None, usize::MAX);
            for size in [1, 3, 7, 16, 40] {
                assert_eq!(pieces(text, size).concat(), *text);
                let cut = parse_in_pieces(text.as_bytes(), None, size);
                match (&whole, &cut) {
                    (Ok(a), Ok(b)) => {
                        assert_eq!(a.curves, b.curves, "{size}: {text}");
                        assert_eq!(a.warnings, b.warnings);
                    }
                    (Err(a), Err(b)) => assert_eq!(a, b, "{size}: {text}"),
                    _ => panic!("{size}: {whole:?} against {cut:?}"),
                }
            }
        }
        // A file of one piece per line holds its second polyline's width.
        let f = parse_in_pieces(OBJ.as_bytes(), None, 1).unwrap();
        assert_eq!(f.curves.widths, Some(vec![0.02, 0.02, 0.02, 0.01, 0.01]));
    }

    #[test]
    fn bad_obj_is_located() {
        let e = parse(OBJ.replace("l 4/1 -1", "l 4 9").as_bytes(), None).unwrap_err();
        assert_eq!(e.location, Location::Line(10));
        let e = parse(OBJ.replace("v 1 1 0", "v 1 nan 0").as_bytes(), None).unwrap_err();
        assert_eq!(e.location, Location::Line(6));
        let e = parse(b"v 0 0 0\nv 0 0 0\nl 1 2\n", None).unwrap_err();
        assert!(e.message.contains("zero length"), "{e:?}");
        assert!(parse(b"v 0 0 0\n", None).is_err());
        assert!(parse(OBJ.as_bytes(), Some(vec![0.1])).is_err());
    }
}
