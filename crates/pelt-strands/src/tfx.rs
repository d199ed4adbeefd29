//! AMD TressFX `.tfx`: binary v3 and v4, and the v2 text format, per the
//! appendix of `shared/docs/strand-formats.md`.
//!
//! TressFX files hold guide strands with a fixed vertex count each; the
//! renderer grows follow hairs around them.

use crate::{check_strand, f32_array, Bytes, Curves, Format, ParseError, StrandFile};

const V3_HEADER: u64 = 296;
const V4_HEADER: u64 = 160;
/// Vertices per strand beyond which a header is taken to be corrupt.
const MAX_VERTS: u32 = 1 << 16;

/// Tells the binary versions and the text format apart.
pub fn detect(bytes: &[u8]) -> Result<Format, ParseError> {
    if bytes.len() >= 4 {
        let v = f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
        if v == 3.0 {
            return Ok(Format::TfxV3);
        }
        if v == 4.0 {
            return Ok(Format::TfxV4);
        }
    }
    let text = crate::files::strip_bom(bytes);
    let head = String::from_utf8_lossy(&text[..text.len().min(64)]).into_owned();
    if head.trim_start().starts_with("version") {
        return Ok(Format::TfxText);
    }
    Err(ParseError::at_byte(
        0,
        "wrong signature: not a TressFX file (expected version 3.0 or 4.0, or a 'version' text line)",
    ))
}

/// Binary v3 or v4.
pub fn parse_binary(data: &[u8]) -> Result<StrandFile, ParseError> {
    let b = Bytes { data };
    let version = b.f32(0, "the version")?;
    let v3 = match version {
        3.0 => true,
        4.0 => false,
        v => {
            return Err(ParseError::at_byte(
                0,
                format!("wrong signature: version {v}, expected 3.0 or 4.0"),
            ))
        }
    };
    let header = if v3 { V3_HEADER } else { V4_HEADER };
    b.slice(0, header, "the header")?;
    let strands = b.u32(4, "the strand count")? as u64;
    let verts = b.u32(8, "the vertex count")?;
    if verts < 2 {
        return Err(ParseError::at_byte(
            8,
            format!("{verts} vertices per strand: a strand needs at least 2"),
        ));
    }
    if verts > MAX_VERTS {
        return Err(ParseError::at_byte(
            8,
            format!("{verts} vertices per strand is beyond {MAX_VERTS}"),
        ));
    }
    let (follow, both_ends) = if v3 {
        (b.u32(12, "follow hairs")?, b.u32(16, "bothEndsImmovable")?)
    } else {
        (0, 0)
    };
    // Array offsets: v3 at 144 (vertices, strand thickness, strand uv,
    // vertex colour, guide index, vertex uv); v4 at 12 (positions, strand
    // uv, vertex uv, strand thickness, vertex colour).
    let (pos_at, thick_at, color_at, stride) = if v3 { (144, 148, 156, 12) } else { (12, 24, 28, 16) };
    let pos = b.u32(pos_at, "the vertex offset")? as u64;
    let thick = b.u32(thick_at, "the thickness offset")? as u64;
    let color = b.u32(color_at, "the colour offset")? as u64;
    if pos == 0 {
        return Err(ParseError::at_byte(pos_at, "the vertex array is absent (offset 0)"));
    }
    let n = strands * verts as u64;
    let what = format!("{strands} strands of {verts} vertices");
    let vbytes = b.slice(pos, n * stride, &what)?;
    let mut warnings = Vec::new();
    if follow > 0 {
        warnings.push(format!(
            "the file asks for {follow} follow hairs per guide; set follow_hairs in the scene"
        ));
    }
    let _ = both_ends;

    let points: Vec<[f32; 3]> = f32_array(vbytes, n as usize, 3, stride as usize)
        .into_iter()
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    let offsets: Vec<usize> = (0..=strands as usize).map(|i| i * verts as usize).collect();
    for i in 0..strands as usize {
        let a = offsets[i];
        check_strand(&points[a..offsets[i + 1]], |k| {
            ParseError::at_byte(pos + stride * (a + k) as u64, "")
        })
        .map_err(|mut e| {
            e.message = format!("strand {i}: {}", e.message);
            e
        })?;
    }
    let widths = if thick != 0 {
        let t = b.slice(thick, 4 * strands, "the per-strand thickness")?;
        let per_strand: Vec<f32> = f32_array(t, strands as usize, 1, 4).into_iter().map(|v| v[0]).collect();
        if let Some(i) = per_strand.iter().position(|w| !w.is_finite() || *w < 0.0) {
            return Err(ParseError::at_byte(
                thick + 4 * i as u64,
                format!("thickness of strand {i} is not a finite number >= 0"),
            ));
        }
        Some(
            per_strand
                .iter()
                .flat_map(|&w| std::iter::repeat_n(w, verts as usize))
                .collect(),
        )
    } else {
        None
    };
    let colors = if color != 0 {
        let c = b.slice(color, 16 * n, "the per-vertex colours")?;
        let cs: Vec<[f32; 3]> = f32_array(c, n as usize, 3, 16)
            .into_iter()
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        if let Some(k) = cs.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(ParseError::at_byte(
                color + 16 * k as u64,
                format!("colour of vertex {k} is not finite"),
            ));
        }
        Some(cs)
    } else {
        None
    };
    Ok(StrandFile {
        format: if v3 { Format::TfxV3 } else { Format::TfxV4 },
        curves: Curves {
            points,
            offsets,
            widths,
            colors,
        },
        follow_hairs: follow,
        info: String::new(),
        warnings,
    })
}

/// Header keys of the v2 text format that carry simulation settings,
/// which pelt reads past without a warning.
const KNOWN_KEYS: &[&str] = &[
    "bothEndsImmovable",
    "maxNumVerticesInStrand",
    "maxRadiusAroundGuideHair",
    "is", // `is sorted 1`
    "tipSeparationFactor",
];

/// The v2 text format: header lines, then `strand <i> numVerts <n> texcoord
/// <u> <v>` followed by n lines of `x y z`. The header's scale, rotation and
/// translation are not applied (their conventions are not documented); the
/// scene's transform places the strands.
/// Vertices may also be written `x, y, z`.
pub fn parse_text(data: &[u8]) -> Result<StrandFile, ParseError> {
    let data = crate::files::strip_bom(data);
    let text = std::str::from_utf8(data).map_err(|e| {
        let line = data[..e.valid_up_to()].iter().filter(|&&c| c == b'\n').count() + 1;
        ParseError::at_line(line, "not UTF-8 text")
    })?;
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let mut warnings = Vec::new();
    let mut declared: Option<(usize, usize)> = None;
    let mut follow = 0u32;
    let mut points = Vec::new();
    let mut offsets = vec![0usize];
    // Counts are whole numbers >= 0, said as such: `numStrands -2` or `nan`
    // is an error that quotes what the file says.
    let count = |line: usize, s: Option<&str>, what: &str| -> Result<usize, ParseError> {
        let s = s.unwrap_or("");
        s.parse::<usize>()
            .map_err(|_| ParseError::at_line(line, format!("{what} '{s}' is not a whole number >= 0")))
    };
    let mut unknown: Vec<usize> = Vec::new();
    match lines.next() {
        Some((_, l)) if l.starts_with("version") => {}
        Some((n, _)) => {
            return Err(ParseError::at_line(
                n,
                "wrong signature: expected a 'version' line first",
            ))
        }
        None => return Err(ParseError::at_line(1, "empty file")),
    }
    while let Some((n, line)) = lines.next() {
        let mut w = line.split_whitespace();
        let key = w.next().unwrap_or("");
        match key {
            "numStrands" => declared = Some((count(n, w.next(), key)?, n)),
            "numFollowHairsPerGuideHair" => follow = count(n, w.next(), key)?.min(u32::MAX as usize) as u32,
            "scale" | "rotation" | "translation" => {
                let v: Vec<f64> = w.filter_map(|x| x.parse().ok()).collect();
                let identity = if key == "scale" {
                    v.iter().all(|&x| x == 1.0)
                } else {
                    v.iter().all(|&x| x == 0.0)
                };
                if !identity {
                    warnings.push(format!(
                        "line {n}: the header's {key} is not applied; use the scene's transform"
                    ));
                }
            }
            "strand" => {
                // strand <i> numVerts <n> texcoord <u> <v>
                let fields: Vec<&str> = w.collect();
                let count = fields
                    .iter()
                    .position(|&f| f == "numVerts")
                    .and_then(|i| fields.get(i + 1))
                    .and_then(|v| v.parse::<usize>().ok())
                    .ok_or_else(|| ParseError::at_line(n, "a strand line needs 'numVerts <n>'"))?;
                let first = points.len();
                for k in 0..count {
                    let (m, l) = lines.next().ok_or_else(|| {
                        ParseError::at_line(n, format!("the file ends inside this strand: {k} of {count} vertices"))
                    })?;
                    // `x y z`, or `x, y, z` as FiberMesh converters write it.
                    let xyz: Vec<f32> = l
                        .split(|c: char| c == ',' || c.is_whitespace())
                        .filter(|x| !x.is_empty())
                        .map(|x| x.parse::<f32>())
                        .collect::<Result<_, _>>()
                        .map_err(|_| ParseError::at_line(m, format!("expected a vertex 'x y z', found '{l}'")))?;
                    if xyz.len() != 3 {
                        return Err(ParseError::at_line(
                            m,
                            format!("expected 3 coordinates, found {}", xyz.len()),
                        ));
                    }
                    if !xyz.iter().all(|c| c.is_finite()) {
                        return Err(ParseError::at_line(m, "the vertex is not finite"));
                    }
                    points.push([xyz[0], xyz[1], xyz[2]]);
                }
                check_strand(&points[first..], |_| ParseError::at_line(n, "")).map_err(|mut e| {
                    e.message = format!("strand {}: {}", offsets.len() - 1, e.message);
                    e
                })?;
                offsets.push(points.len());
            }
            k if KNOWN_KEYS.contains(&k) => {} // simulation settings pelt does not use
            _ => unknown.push(n),
        }
    }
    if let Some(&first) = unknown.first() {
        warnings.push(format!(
            "{} line(s) with an unknown key were ignored (the first is line {first})",
            unknown.len()
        ));
    }
    let found = offsets.len() - 1;
    if let Some((want, line)) = declared {
        if want != found {
            return Err(ParseError::at_line(
                line,
                format!("numStrands says {want}, the file has {found} strands"),
            ));
        }
    }
    Ok(StrandFile {
        format: Format::TfxText,
        curves: Curves {
            points,
            offsets,
            widths: None,
            colors: None,
        },
        follow_hairs: follow,
        info: String::new(),
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Location;

    /// A v4 file: `strands` strands of `verts` vertices along x.
    fn v4(strands: u32, verts: u32) -> Vec<u8> {
        let mut b = vec![0u8; 160];
        b[0..4].copy_from_slice(&4.0f32.to_le_bytes());
        b[4..8].copy_from_slice(&strands.to_le_bytes());
        b[8..12].copy_from_slice(&verts.to_le_bytes());
        b[12..16].copy_from_slice(&160u32.to_le_bytes());
        for s in 0..strands {
            for v in 0..verts {
                for c in [s as f32, v as f32, 0.0, 1.0] {
                    b.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
        b
    }

    #[test]
    fn v4_reads_positions_and_drops_w() {
        let f = parse_binary(&v4(3, 4)).unwrap();
        assert_eq!(f.format, Format::TfxV4);
        assert_eq!(f.curves.len(), 3);
        assert_eq!(f.curves.strand(2)[3], [2.0, 3.0, 0.0]);
    }

    #[test]
    fn v3_reads_positions() {
        let mut b = vec![0u8; 296];
        b[0..4].copy_from_slice(&3.0f32.to_le_bytes());
        b[4..8].copy_from_slice(&2u32.to_le_bytes());
        b[8..12].copy_from_slice(&2u32.to_le_bytes());
        b[12..16].copy_from_slice(&4u32.to_le_bytes());
        b[144..148].copy_from_slice(&296u32.to_le_bytes());
        for p in [[0.0f32, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0]] {
            for c in p {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        let f = parse_binary(&b).unwrap();
        assert_eq!(f.format, Format::TfxV3);
        assert_eq!(f.follow_hairs, 4);
        assert_eq!(f.curves.strand(1), &[[1.0, 0.0, 0.0], [1.0, 2.0, 0.0]]);
    }

    #[test]
    fn bad_binaries_are_located() {
        let good = v4(3, 4);
        let e = parse_binary(&good[..good.len() - 5]).unwrap_err();
        assert_eq!(e.location, Location::Byte(good.len() as u64 - 5));
        let mut count = good.clone();
        count[4..8].copy_from_slice(&4u32.to_le_bytes());
        assert!(parse_binary(&count)
            .unwrap_err()
            .message
            .contains("4 strands of 4 vertices"));
        let mut nan = good.clone();
        let at = 160 + 16 * 5 + 4;
        nan[at..at + 4].copy_from_slice(&f32::INFINITY.to_le_bytes());
        let e = parse_binary(&nan).unwrap_err();
        assert_eq!(e.location, Location::Byte(160 + 16 * 5));
        assert!(e.message.contains("strand 1"), "{e:?}");
        assert_eq!(detect(b"\x00\x00\x80\x3f....").unwrap_err().location, Location::Byte(0));
    }

    const TEXT: &str = "version 2.0\nscale 1.0\nrotation 0 0 0\ntranslation 0 0 0\nnumFollowHairsPerGuideHair 4\nnumStrands 2\nis sorted 1\nstrand 0 numVerts 2 texcoord 0.000000 000000\n0 0 0\n0 1 0\nstrand 1 numVerts 3 texcoord 0.5 0.5\n1 0 0\n1 1 0\n1 2 0.5\n";

    #[test]
    fn text_format_reads_strands() {
        assert_eq!(detect(TEXT.as_bytes()).unwrap(), Format::TfxText);
        let f = parse_text(TEXT.as_bytes()).unwrap();
        assert_eq!(f.curves.offsets, vec![0, 2, 5]);
        assert_eq!(f.follow_hairs, 4);
        assert!(f.warnings.is_empty());
    }

    #[test]
    fn bad_text_is_located() {
        let e = parse_text(TEXT.replace("1 1 0\n", "1 x 0\n").as_bytes()).unwrap_err();
        assert_eq!(e.location, Location::Line(13));
        let e = parse_text(TEXT.replace("numStrands 2", "numStrands 3").as_bytes()).unwrap_err();
        assert_eq!(e.location, Location::Line(6));
        let e = parse_text(&TEXT.as_bytes()[..TEXT.len() - 8]).unwrap_err();
        assert_eq!(e.location, Location::Line(11));
    }

    #[test]
    fn text_files_as_converters_write_them() {
        // Comma-separated vertices and a byte-order mark, as FiberMesh
        // converters and Windows tools write them.
        let commas = TEXT.replace("1 1 0\n", "1, 1, 0\n").replace("0 1 0\n", "0,1,0\n");
        let with_bom = format!("\u{feff}{commas}");
        assert_eq!(detect(with_bom.as_bytes()).unwrap(), Format::TfxText);
        let f = parse_text(with_bom.as_bytes()).unwrap();
        assert_eq!(f.curves.strand(1)[1], [1.0, 1.0, 0.0]);
        assert_eq!(f.curves.strand(0)[1], [0.0, 1.0, 0.0]);
    }

    #[test]
    fn text_counts_and_garbage_are_named() {
        for (bad, says) in [
            ("numStrands nan", "numStrands 'nan'"),
            ("numStrands -2", "numStrands '-2'"),
        ] {
            let e = parse_text(TEXT.replace("numStrands 2", bad).as_bytes()).unwrap_err();
            assert!(
                e.message.contains(says) && e.message.contains("whole number"),
                "{}",
                e.message
            );
            assert_eq!(e.location, Location::Line(6));
        }
        let f = parse_text(TEXT.replace("is sorted 1", "is sorted 1\nqwerty 3\nzz").as_bytes()).unwrap();
        assert_eq!(f.warnings.len(), 1, "{:?}", f.warnings);
        assert!(
            f.warnings[0].contains("2 line(s)") && f.warnings[0].contains("line 8"),
            "{:?}",
            f.warnings
        );
        assert!(parse_text(TEXT.as_bytes()).unwrap().warnings.is_empty());
    }
}
