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
    /// Its number of lines: all of them, after an error too.
    lines: usize,
    /// The first malformed line: (line within the piece, message).
    error: Option<(usize, String)>,
    /// Where the piece stops being UTF-8: the line within it (then nothing
    /// else of it is read).
    not_utf8: Option<usize>,
}

/// Reads one piece of the file's bytes: checked for UTF-8 (a piece ends
/// at a line end, which no multi-byte character straddles, so the pieces
/// are UTF-8 exactly when the file is), then tokenized.
fn read_bytes(bytes: &[u8]) -> Piece {
    let newlines = |b: &[u8]| b.iter().filter(|&&c| c == b'\n').count();
    match std::str::from_utf8(bytes) {
        Ok(text) => read_piece(text),
        Err(e) => Piece {
            not_utf8: Some(newlines(&bytes[..e.valid_up_to()]) + 1),
            lines: newlines(bytes),
            ..Piece::default()
        },
    }
}

/// A number of the text, as `str::parse::<f32>` reads it (the same
/// grammar, correctly rounded to the same bits), by `fast-float2`, which
/// takes a tenth less of the whole read.
#[inline]
fn number(token: &str) -> Result<f32, fast_float2::Error> {
    fast_float2::parse(token)
}

/// Tokenizes one piece: vertices parsed, elements kept as written. OBJ's
/// separators are ASCII whitespace: scanning bytes, not chars, with no
/// allocation per line.
fn read_piece(text: &str) -> Piece {
    let mut p = Piece::default();
    let mut lines = text.lines().enumerate();
    'lines: for (i, raw) in &mut lines {
        let n = i + 1;
        p.lines = n;
        let line = raw.trim_ascii();
        if let Some(comment) = line.strip_prefix('#') {
            let mut w = comment.split_ascii_whitespace();
            if w.next() == Some("width") {
                let v = w
                    .next()
                    .and_then(|x| number(x).ok())
                    .filter(|v| v.is_finite() && *v >= 0.0);
                match v {
                    Some(v) => p.last_width = Some(v),
                    None => {
                        p.error = Some((n, "'# width' needs a finite number >= 0".into()));
                        break 'lines;
                    }
                }
            }
            continue;
        }
        let mut w = line.split_ascii_whitespace();
        match w.next() {
            Some("v") => {
                let mut coordinate = || w.next().map(number);
                let (Some(Ok(x)), Some(Ok(y)), Some(Ok(z))) = (coordinate(), coordinate(), coordinate()) else {
                    p.error = Some((n, format!("expected 'v x y z', found '{}'", shown(line))));
                    break 'lines;
                };
                if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                    p.error = Some((n, "the vertex is not finite".into()));
                    break 'lines;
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
                            p.error = Some((n, format!("bad vertex index '{}'", shown(tok))));
                            break 'lines;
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
    // Every line counts, after an error too: the pieces after it are
    // numbered on from this one's last line.
    p.lines += lines.count();
    p
}

/// `text` as an error message quotes it: its first 60 characters, and an
/// ellipsis where it goes on (a line may be megabytes long).
fn shown(text: &str) -> String {
    match text.char_indices().nth(60) {
        Some((cut, _)) => format!("{}…", &text[..cut]),
        None => text.to_string(),
    }
}

/// `text` cut into pieces of about `size` bytes, each ending at a line end.
fn pieces(text: &[u8], size: usize) -> Vec<&[u8]> {
    let mut out = Vec::new();
    let mut rest = text;
    while rest.len() > size {
        let cut = rest[size..].iter().position(|&b| b == b'\n');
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
/// then joined ([`join`]). The result, and the first error, are those of
/// reading it line by line.
pub fn parse(data: &[u8], vertex_widths: Option<Vec<f32>>) -> Result<StrandFile, ParseError> {
    parse_in_pieces(data, vertex_widths, PIECE)
}

/// [`parse`], cut into pieces of about `piece` bytes.
fn parse_in_pieces(data: &[u8], vertex_widths: Option<Vec<f32>>, piece: usize) -> Result<StrandFile, ParseError> {
    use rayon::prelude::*;
    // A byte-order mark would otherwise hide the first `v` and shift every index.
    let data = crate::files::strip_bom(data);
    join(
        pieces(data, piece).into_par_iter().map(read_bytes).collect(),
        vertex_widths,
    )
}

/// Why an OBJ file was not read: the system could not read it, or its
/// text is wrong.
#[derive(Debug)]
pub enum ReadFailure {
    /// The system's error.
    Io(std::io::Error),
    /// The text's.
    Parse(ParseError),
}

/// [`parse`] of the open file `file`, `len` bytes long, read a piece at
/// a time, several at once ([`crate::files::map_line_pieces`]): each piece
/// is tokenized as it is read, and the file's bytes are never held whole.
/// The result is [`parse`]'s of its bytes.
pub fn read(file: &std::fs::File, len: u64, vertex_widths: Option<Vec<f32>>) -> Result<StrandFile, ReadFailure> {
    read_in_pieces(file, len, vertex_widths, PIECE)
}

/// [`read`] in pieces of about `piece` bytes.
fn read_in_pieces(
    file: &std::fs::File,
    len: u64,
    vertex_widths: Option<Vec<f32>>,
    piece: usize,
) -> Result<StrandFile, ReadFailure> {
    let read = crate::files::map_line_pieces(file, len, piece, |at, bytes| {
        // Only the file's first bytes can be a byte-order mark.
        read_bytes(if at == 0 { crate::files::strip_bom(bytes) } else { bytes })
    });
    join(read.map_err(ReadFailure::Io)?, vertex_widths).map_err(ReadFailure::Parse)
}

/// One piece's part of the joined file: its polylines' points, their
/// widths and vertex numbers, and each polyline's end.
struct Joined<'a> {
    points: &'a mut [[f32; 3]],
    widths: &'a mut [f32],
    seen: &'a mut [usize],
    ends: &'a mut [usize],
}

/// `v` cut into consecutive parts of the given lengths.
fn split_lengths<T>(mut v: &mut [T], lengths: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    lengths
        .map(|n| {
            let (part, rest) = std::mem::take(&mut v).split_at_mut(n);
            v = rest;
            part
        })
        .collect()
}

/// Joins the pieces in order, as reading the file line by line would:
/// indices resolved against the vertices so far, widths carried over from
/// piece to piece, each strand checked; the first error in the file.
///
/// What each piece starts from (its first vertex's number, first line,
/// width carried in, first point and polyline) is a running sum over the
/// pieces before it, so the pieces are then resolved in parallel, each
/// into its own part of the result.
fn join(read: Vec<Piece>, vertex_widths: Option<Vec<f32>>) -> Result<StrandFile, ParseError> {
    use rayon::prelude::*;
    // Text that is not UTF-8 is reported first, wherever it is. (Every
    // piece but the file's last ends at a line end, so its lines are its
    // line ends.)
    let mut lines = 0;
    for piece in &read {
        if let Some(line) = piece.not_utf8 {
            return Err(ParseError::at_line(lines + line, "not UTF-8 text"));
        }
        lines += piece.lines;
    }
    // Nothing after the first malformed line is read.
    let read = match read.iter().position(|p| p.error.is_some()) {
        Some(k) => &read[..k + 1],
        None => &read[..],
    };
    struct Start {
        vertex: usize,
        line: usize,
        width: Option<f32>,
        point: usize,
        polyline: usize,
    }
    let mut starts = Vec::with_capacity(read.len());
    let mut at = Start {
        vertex: 0,
        line: 0,
        width: None,
        point: 0,
        polyline: 0,
    };
    for piece in read {
        let next = Start {
            vertex: at.vertex + piece.vertices.len(),
            line: at.line + piece.lines,
            width: piece.last_width.or(at.width),
            point: at.point + piece.indices.len(),
            polyline: at.polyline + piece.elements.len(),
        };
        starts.push(std::mem::replace(&mut at, next));
    }
    let (vertices, line_offset) = (at.vertex, at.line);
    // Vertex v lies in the last piece that starts at or before it.
    let vertex = |v: usize| {
        let k = starts.partition_point(|s| s.vertex <= v) - 1;
        read[k].vertices[v - starts[k].vertex]
    };
    let mut points = vec![[0.0f32; 3]; at.point];
    let mut widths = vec![0.0f32; at.point];
    let mut lines_seen = vec![0usize; at.point];
    let mut offsets = vec![0usize; at.polyline + 1];
    let parts = {
        let lengths = || read.iter().map(|p| p.indices.len());
        let points = split_lengths(&mut points, lengths());
        let widths = split_lengths(&mut widths, lengths());
        let seen = split_lengths(&mut lines_seen, lengths());
        let ends = split_lengths(&mut offsets[1..], read.iter().map(|p| p.elements.len()));
        points
            .into_iter()
            .zip(widths)
            .zip(seen)
            .zip(ends)
            .map(|(((points, widths), seen), ends)| Joined {
                points,
                widths,
                seen,
                ends,
            })
            .collect::<Vec<_>>()
    };
    // Each piece's first error, and whether any of its polylines has a width.
    let resolved: Vec<Result<bool, ParseError>> = (read, &starts[..], parts)
        .into_par_iter()
        .map(|(piece, start, out)| {
            let mut any_width = false;
            let mut filled = 0;
            for (j, e) in piece.elements.iter().enumerate() {
                let n = start.line + e.line;
                let so_far = start.vertex + e.vertices_before;
                let width = e.width.or(start.width);
                let first = filled;
                for &k in &piece.indices[e.indices.clone()] {
                    // 1-based; negative counts back from the last vertex.
                    let v = if k > 0 { k - 1 } else { so_far as i64 + k };
                    if k == 0 || v < 0 || v >= so_far as i64 {
                        return Err(ParseError::at_line(
                            n,
                            format!("vertex index {k} is out of range: {so_far} vertices so far"),
                        ));
                    }
                    let v = v as usize;
                    out.points[filled] = if v >= start.vertex {
                        piece.vertices[v - start.vertex]
                    } else {
                        vertex(v)
                    };
                    out.seen[filled] = v;
                    out.widths[filled] = width.unwrap_or(f32::NAN);
                    filled += 1;
                }
                any_width |= width.is_some();
                check_strand(&out.points[first..filled], |_| ParseError::at_line(n, "")).map_err(|mut e| {
                    e.message = format!("polyline {}: {}", start.polyline + j, e.message);
                    e
                })?;
                out.ends[j] = start.point + filled;
            }
            match &piece.error {
                Some((line, message)) => Err(ParseError::at_line(start.line + line, message.clone())),
                None => Ok(any_width),
            }
        })
        .collect();
    let mut any_width = false;
    for r in resolved {
        any_width |= r?;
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
            if vw.len() != vertices {
                return Err(ParseError::at_line(
                    1,
                    format!("the widths sidecar has {} values for {vertices} vertices", vw.len()),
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
        // Cut after every few bytes, in memory or read from a file piece
        // by piece, the file is the same: vertices and negative indices
        // across pieces, widths carried over, and each error at the same
        // line, text that is not UTF-8 included.
        let mut cases: Vec<Vec<u8>> = [
            OBJ.to_string(),
            OBJ.replace("l 4/1 -1", "l 4 9"),
            OBJ.replace("v 1 1 0", "v 1 nan 0"),
            OBJ.replace("l 1 2 3", "l 1 x 3"),
            OBJ.replace("# width 0.01", "# width -1"),
            format!("{OBJ}l 2 -5\n"),
            format!("{OBJ}l 5 6\n"),
            format!("\u{feff}{OBJ}"),
            OBJ.trim_end().to_string(),
            OBJ.replace("# curves", &format!("# {}", "long ".repeat(30))),
            "v 0 0 0\nv 0 1 0\n".to_string(),
        ]
        .iter()
        .map(|t| t.as_bytes().to_vec())
        .collect();
        for at in [0, 9, 40, OBJ.len() - 2] {
            let mut bad = OBJ.as_bytes().to_vec();
            bad[at] = 0xff;
            cases.push(bad);
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("case.obj");
        for text in &cases {
            let whole = parse_in_pieces(text, None, usize::MAX);
            std::fs::write(&path, text).unwrap();
            let file = std::fs::File::open(&path).unwrap();
            for size in [1, 3, 7, 16, 40] {
                assert_eq!(pieces(text, size).concat(), *text);
                let cut = parse_in_pieces(text, None, size);
                let read = read_in_pieces(&file, text.len() as u64, None, size).map_err(|e| match e {
                    ReadFailure::Parse(e) => e,
                    ReadFailure::Io(e) => panic!("{e}"),
                });
                for other in [&cut, &read] {
                    match (&whole, other) {
                        (Ok(a), Ok(b)) => {
                            assert_eq!(a.curves, b.curves, "{size}: {text:?}");
                            assert_eq!(a.warnings, b.warnings);
                        }
                        (Err(a), Err(b)) => assert_eq!(a, b, "{size}: {text:?}"),
                        _ => panic!("{size}: {whole:?} against {other:?}"),
                    }
                }
            }
        }
        // A file of one piece per line holds its second polyline's width.
        let f = parse_in_pieces(OBJ.as_bytes(), None, 1).unwrap();
        assert_eq!(f.curves.widths, Some(vec![0.02, 0.02, 0.02, 0.01, 0.01]));
        // Bytes that are not UTF-8 are located by line, before any other error.
        let e = parse(b"v 0 0 0\nl 1 9\nv \xff\n", None).unwrap_err();
        assert_eq!(e, ParseError::at_line(3, "not UTF-8 text"));
    }

    #[test]
    fn numbers_read_as_the_standard_library_reads_them() {
        // Random tokens of the characters numbers are made of (and some
        // they are not), and the edge cases: the same value to the bit,
        // or an error from both.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let alphabet = b"0123456789012345678901234567890123456789..eE+-infatyINFATY_x";
        let mut tokens: Vec<String> = [
            "0",
            "-0",
            "+0",
            "1.",
            ".5",
            ".",
            "-",
            "e5",
            "1e",
            "1e+",
            "1e-45",
            "1e-46",
            "3.4028235e38",
            "3.4028236e38",
            "1e39",
            "inf",
            "-Infinity",
            "NaN",
            "nan",
            "infin",
            "0x10",
            "1_0",
            "00001.5000",
            "7.006492e-46",
            "1.17549435e-38",
            "0.63097755",
            "123456789012345678901234567890",
        ]
        .iter()
        .map(|t| t.to_string())
        .collect();
        for _ in 0..300_000 {
            let n = 1 + next() as usize % 14;
            tokens.push(
                (0..n)
                    .map(|_| alphabet[next() as usize % alphabet.len()] as char)
                    .collect(),
            );
        }
        for t in &tokens {
            let bits = |r: Result<f32, ()>| r.map(|v| if v.is_nan() { u32::MAX } else { v.to_bits() });
            assert_eq!(
                bits(number(t).map_err(|_| ())),
                bits(t.parse::<f32>().map_err(|_| ())),
                "{t:?}"
            );
        }
    }

    #[test]
    fn bad_obj_is_located() {
        let e = parse(OBJ.replace("l 1 2 3", "l 1 x 3").as_bytes(), None).unwrap_err();
        assert_eq!(e, ParseError::at_line(8, "bad vertex index 'x'"));
        // A long line is quoted in part.
        let long = format!("v 1 2 {}\n", "é".repeat(100_000));
        let e = parse(long.as_bytes(), None).unwrap_err();
        assert_eq!(
            e.message,
            format!("expected 'v x y z', found 'v 1 2 {}…'", "é".repeat(54))
        );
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
