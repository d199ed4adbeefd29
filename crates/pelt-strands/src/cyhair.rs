//! Cem Yuksel's HAIR format (`.hair`), per `shared/docs/strand-formats.md`.
//!
//! A 128-byte header, then the arrays its bit field names, in the order
//! segments, points, thickness, transparency, colours, back to back.
//! Every check of the spec's section 7 is made; trailing bytes and unknown
//! bits are warnings, as the reference reader ignores them.

use crate::{check_strand, f32_array, Bytes, Curves, Format, ParseError, StrandFile};

/// Size of the `.hair` header, bytes.
pub const HEADER: u64 = 128;
const SEGMENTS: u32 = 1;
const POINTS: u32 = 2;
const THICKNESS: u32 = 4;
const TRANSPARENCY: u32 = 8;
const COLORS: u32 = 16;

/// Parses the bytes of a `.hair` file.
pub fn parse(data: &[u8]) -> Result<StrandFile, ParseError> {
    let b = Bytes { data };
    if (data.len() as u64) < HEADER {
        return Err(ParseError::at_byte(
            data.len(),
            format!(
                "truncated header: the file has {} bytes, a HAIR header needs 128",
                data.len()
            ),
        ));
    }
    if &data[0..4] != b"HAIR" {
        return Err(ParseError::at_byte(
            0,
            format!(
                "wrong signature {:?}: expected \"HAIR\"",
                String::from_utf8_lossy(&data[0..4])
            ),
        ));
    }
    let hair_count = b.u32(4, "hair_count")? as u64;
    let point_count = b.u32(8, "point_count")? as u64;
    let arrays = b.u32(12, "arrays")?;
    let default_segments = b.u32(16, "default_segments")?;
    let default_thickness = b.f32(20, "default_thickness")?;
    let default_color = [
        b.f32(28, "default_color")?,
        b.f32(32, "default_color")?,
        b.f32(36, "default_color")?,
    ];
    let info_bytes = &data[40..128];
    let info_end = info_bytes.iter().position(|&c| c == 0).unwrap_or(88);
    let info = String::from_utf8_lossy(&info_bytes[..info_end]).into_owned();

    let mut warnings = Vec::new();
    if arrays & !0x1f != 0 {
        warnings.push(format!(
            "byte 12: unknown bits 0x{:x} in the array field are ignored",
            arrays & !0x1f
        ));
    }
    if arrays & POINTS == 0 {
        return Err(ParseError::at_byte(
            12,
            "the points array is absent (bit 1 of the array field): no geometry",
        ));
    }

    // Sizes first, in u64, so a lying header cannot make us allocate.
    let has = |bit| arrays & bit != 0;
    let sizes = [
        (SEGMENTS, 2 * hair_count),
        (POINTS, 12 * point_count),
        (THICKNESS, 4 * point_count),
        (TRANSPARENCY, 4 * point_count),
        (COLORS, 12 * point_count),
    ];
    let mut offset = [0u64; 5];
    let mut end = HEADER;
    for (i, &(bit, size)) in sizes.iter().enumerate() {
        offset[i] = end;
        if has(bit) {
            end += size;
        }
    }
    if end > data.len() as u64 {
        return Err(ParseError::at_byte(
            data.len(),
            format!(
                "truncated: {hair_count} strands and {point_count} points with arrays 0x{arrays:x} need {end} bytes, the file has {}",
                data.len()
            ),
        ));
    }
    if end < data.len() as u64 {
        warnings.push(format!(
            "byte {end}: {} trailing bytes after the last array are ignored",
            data.len() as u64 - end
        ));
    }

    // Segment counts and the consistency rule.
    let segments: Vec<u32> = if has(SEGMENTS) {
        data[offset[0] as usize..(offset[0] + 2 * hair_count) as usize]
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]) as u32)
            .collect()
    } else {
        if hair_count > point_count {
            return Err(ParseError::at_byte(
                4,
                format!("hair_count {hair_count} exceeds point_count {point_count}"),
            ));
        }
        vec![default_segments; hair_count as usize]
    };
    if let Some(i) = segments.iter().position(|&s| s == 0) {
        let at = if has(SEGMENTS) { offset[0] + 2 * i as u64 } else { 16 };
        return Err(ParseError::at_byte(
            at,
            format!("strand {i} has 0 segments: a zero-length strand"),
        ));
    }
    let total: u64 = segments.iter().map(|&s| s as u64 + 1).sum();
    if total != point_count {
        let at = if has(SEGMENTS) { offset[0] } else { 16 };
        return Err(ParseError::at_byte(
            at,
            format!("segment counts add up to {total} points, but the header's point_count is {point_count}"),
        ));
    }

    let n = point_count as usize;
    let points: Vec<[f32; 3]> = f32_array(&data[offset[1] as usize..], n, 3, 12)
        .into_iter()
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    let mut offsets = Vec::with_capacity(segments.len() + 1);
    offsets.push(0);
    for &s in &segments {
        offsets.push(offsets.last().unwrap() + s as usize + 1);
    }
    for i in 0..segments.len() {
        let (a, z) = (offsets[i], offsets[i + 1]);
        check_strand(&points[a..z], |k| {
            ParseError::at_byte(offset[1] + 12 * (a + k) as u64, format!("strand {i}"))
        })
        .map_err(|mut e| {
            e.message = format!("strand {i}: {}", e.message);
            e
        })?;
    }

    let widths = if has(THICKNESS) {
        let t: Vec<f32> = f32_array(&data[offset[2] as usize..], n, 1, 4)
            .into_iter()
            .map(|v| v[0])
            .collect();
        if let Some(k) = t.iter().position(|w| !w.is_finite()) {
            return Err(ParseError::at_byte(
                offset[2] + 4 * k as u64,
                format!("thickness of point {k} is not finite"),
            ));
        }
        if t.iter().any(|&w| w < 0.0) {
            warnings.push("negative thickness values are clamped to 0".into());
        }
        Some(t.into_iter().map(|w| w.max(0.0)).collect())
    } else if default_thickness.is_finite() && default_thickness >= 0.0 {
        Some(vec![default_thickness; n])
    } else {
        return Err(ParseError::at_byte(
            20,
            format!("default_thickness {default_thickness} is not a finite number >= 0"),
        ));
    };

    let colors = if has(COLORS) {
        let c: Vec<[f32; 3]> = f32_array(&data[offset[4] as usize..], n, 3, 12)
            .into_iter()
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        if let Some(k) = c.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(ParseError::at_byte(
                offset[4] + 12 * k as u64,
                format!("colour of point {k} is not finite"),
            ));
        }
        Some(c)
    } else if default_color.iter().all(|v| v.is_finite()) {
        Some(vec![default_color; n])
    } else {
        return Err(ParseError::at_byte(28, "default_color is not finite"));
    };
    if colors
        .as_ref()
        .is_some_and(|c| c.iter().any(|p| p.iter().any(|&v| !(-0.01..=1.01).contains(&v))))
    {
        warnings.push("colours outside [0, 1] are kept as they are".into());
    }

    Ok(StrandFile {
        format: Format::CyHair,
        curves: Curves {
            points,
            offsets,
            widths,
            colors,
        },
        follow_hairs: 0,
        info,
        warnings,
    })
}

/// Writes strands as a `.hair` file with segments, points and, when
/// present, thickness and colours. For tests and conversions.
pub fn write(strands: &Curves) -> Vec<u8> {
    let mut arrays = SEGMENTS | POINTS;
    if strands.widths.is_some() {
        arrays |= THICKNESS;
    }
    if strands.colors.is_some() {
        arrays |= COLORS;
    }
    let mut out = Vec::new();
    out.extend_from_slice(b"HAIR");
    out.extend_from_slice(&(strands.len() as u32).to_le_bytes());
    out.extend_from_slice(&(strands.points.len() as u32).to_le_bytes());
    out.extend_from_slice(&arrays.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&1.0f32.to_le_bytes());
    out.extend_from_slice(&0.0f32.to_le_bytes());
    for c in [1.0f32; 3] {
        out.extend_from_slice(&c.to_le_bytes());
    }
    let mut info = [0u8; 88];
    info[..4].copy_from_slice(b"pelt");
    out.extend_from_slice(&info);
    for i in 0..strands.len() {
        out.extend_from_slice(&((strands.offsets[i + 1] - strands.offsets[i] - 1) as u16).to_le_bytes());
    }
    for p in &strands.points {
        for c in p {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    if let Some(w) = &strands.widths {
        for v in w {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    if let Some(cs) = &strands.colors {
        for p in cs {
            for c in p {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Location;

    fn sample() -> Curves {
        Curves {
            points: vec![
                [0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 2.0, 0.5],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
            ],
            offsets: vec![0, 3, 5],
            widths: Some(vec![0.1, 0.08, 0.05, 0.1, 0.05]),
            colors: Some(vec![[0.5, 0.4, 0.3]; 5]),
        }
    }

    #[test]
    fn round_trip() {
        let s = sample();
        let f = parse(&write(&s)).unwrap();
        assert_eq!(f.curves, s);
        assert_eq!(f.info, "pelt");
        assert!(f.warnings.is_empty());
    }

    #[test]
    fn defaults_fill_absent_arrays() {
        // straight.hair's layout: points only, every strand default_segments
        // long. Here two strands of one segment.
        let mut s = sample();
        s.points.truncate(4);
        s.offsets = vec![0, 2, 4];
        let mut b = write(&Curves {
            widths: None,
            colors: None,
            ..s
        });
        let arrays = POINTS;
        b[12..16].copy_from_slice(&arrays.to_le_bytes());
        b[16..20].copy_from_slice(&1u32.to_le_bytes());
        b[20..24].copy_from_slice(&0.25f32.to_le_bytes());
        b.drain(128..132); // drop the two u16 segment counts
        let f = parse(&b).unwrap();
        assert_eq!(f.curves.offsets, vec![0, 2, 4]);
        assert_eq!(f.curves.widths, Some(vec![0.25; 4]));
        assert_eq!(f.curves.colors, Some(vec![[1.0; 3]; 4]));
    }

    fn err(b: &[u8]) -> ParseError {
        parse(b).unwrap_err()
    }

    #[test]
    fn bad_files_are_located() {
        let good = write(&sample());
        assert_eq!(err(&good[..100]).location, Location::Byte(100));
        let mut sig = good.clone();
        sig[0] = b'X';
        assert_eq!(err(&sig).location, Location::Byte(0));
        assert_eq!(
            err(&good[..good.len() - 1]).location,
            Location::Byte(good.len() as u64 - 1)
        );
        // Point count that disagrees with the segments.
        let mut count = good.clone();
        count[8..12].copy_from_slice(&4u32.to_le_bytes());
        let e = err(&count);
        assert!(e.message.contains("add up to 5 points"), "{e:?}");
        // NaN in a point: strand 0 point 1, at 128 + 4 + 12.
        let mut nan = good.clone();
        nan[144..148].copy_from_slice(&f32::NAN.to_le_bytes());
        let e = err(&nan);
        assert_eq!(e.location, Location::Byte(144));
        assert!(e.message.contains("not finite"), "{e:?}");
        // A zero-segment strand.
        let mut zero = good.clone();
        zero[130..132].copy_from_slice(&0u16.to_le_bytes());
        assert_eq!(err(&zero).location, Location::Byte(130));
        // A strand whose points coincide.
        let mut s = sample();
        s.points[3] = s.points[4];
        let e = err(&write(&s));
        assert!(e.message.contains("zero length"), "{e:?}");
    }

    #[test]
    fn trailing_bytes_and_unknown_bits_warn() {
        let mut b = write(&sample());
        b.extend_from_slice(&[0; 7]);
        b[12] |= 0x40;
        let f = parse(&b).unwrap();
        assert_eq!(f.warnings.len(), 2, "{:?}", f.warnings);
    }
}
