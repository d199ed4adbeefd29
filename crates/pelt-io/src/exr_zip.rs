//! A layered image's pixel blocks, ZIP-compressed on the render's threads.
//!
//! The `exr` crate writes the header, the offset table and the chunks; this
//! module makes the chunks, reading each channel's samples where they lie
//! in [`pelt_core::Layers`]. The crate's own path copies every channel
//! out first and deflates with `miniz_oxide` on a thread pool of its own:
//! 0.21 s of a 1024² render's 1.3 s (20 channels). zlib-rs (through
//! `flate2`) deflates the same bytes at the same level twice as fast, to
//! within 0.5 % of the size, on the rayon pool the render has already
//! started. The file is the same OpenEXR, every block holding what `exr`
//! would put there; only the deflate stream differs.
//!
//! A ZIP block is 16 scan lines, each line every channel in the header's
//! order, little-endian. Before deflating, OpenEXR's predictor splits the
//! bytes into the even- and the odd-numbered ones and replaces each by its
//! difference from the one before, plus 128. A block that does not shrink
//! is stored raw, which readers tell by its size.

use std::io::{Seek, Write};
use std::ops::Range;

use exr::block::chunk::{Chunk, CompressedBlock, CompressedScanLineBlock};
use exr::block::writer::ChunksWriter;
use exr::error::{Error, UnitResult};
use exr::meta::{BlockDescription, Headers};
use exr::prelude::*;
use rayon::prelude::*;

/// The zlib level: what the `exr` crate uses for ZIP.
const LEVEL: u32 = 4;

/// One channel's samples, read in place: pixel i's is
/// `values[i * stride + offset]` (an RGBA plane's component is one of four).
#[derive(Clone, Copy)]
pub(crate) struct Samples<'a> {
    /// The channel's name in the file.
    pub name: &'static str,
    values: &'a [f32],
    stride: usize,
    offset: usize,
}

impl<'a> Samples<'a> {
    /// Channel `name`, pixel i's sample at `values[i * stride + offset]`.
    pub fn strided(name: &'static str, values: &'a [f32], stride: usize, offset: usize) -> Self {
        Samples {
            name,
            values,
            stride,
            offset,
        }
    }

    /// Pixels `from..from + width`.
    #[inline]
    fn row(&self, from: usize, width: usize) -> impl Iterator<Item = f32> + '_ {
        let start = from * self.stride + self.offset;
        self.values[start..].iter().step_by(self.stride).take(width).copied()
    }
}

/// Writes one part of `headers` (f32 channels, ZIP, scan lines in
/// increasing order) with the samples of `channels`, which must name every
/// channel of the header and hold all its pixels, to `out`.
pub(crate) fn write_zip<W: Write + Seek>(headers: Headers, channels: &[Samples], out: W) -> UnitResult {
    write_batched(headers, channels, out, BATCH_BYTES)
}

/// [`write_zip`], compressing about `batch_bytes` of raw blocks at a time.
fn write_batched<W: Write + Seek>(headers: Headers, channels: &[Samples], out: W, batch_bytes: usize) -> UnitResult {
    let header = &headers[0];
    if headers.len() != 1
        || header.compression != Compression::ZIP16
        || header.blocks != BlockDescription::ScanLines
        || header.line_order != LineOrder::Increasing
    {
        return Err(Error::NotSupported(
            "only one part of ZIP scan lines in increasing order".into(),
        ));
    }
    let (width, height) = (header.layer_size.width(), header.layer_size.height());
    // The header lists the channels in the order the blocks hold them.
    let mut planes = Vec::with_capacity(header.channels.list.len());
    for description in &header.channels.list {
        let samples = channels
            .iter()
            .find(|c| description.name == *c.name)
            .ok_or_else(|| Error::Invalid("a header channel without samples".into()))?;
        if description.sample_type != SampleType::F32
            || samples.stride == 0
            || samples.values.len() < (width * height).saturating_sub(1) * samples.stride + samples.offset + 1
        {
            return Err(Error::Invalid(
                format!("channel {} does not hold the image's f32 samples", samples.name).into(),
            ));
        }
        planes.push(*samples);
    }
    let lines = header.compression.scan_lines_per_block();
    let block = |b: usize| {
        let y0 = b * lines;
        let rows = y0..(y0 + lines).min(height);
        let bytes = rows.len() * planes.len() * width * 4;
        let pixels = deflate(&predicted(&planes, width, rows.clone()))
            .filter(|z| z.len() < bytes)
            .unwrap_or_else(|| raw(&planes, width, rows));
        Chunk {
            layer_index: 0,
            compressed_block: CompressedBlock::ScanLine(CompressedScanLineBlock {
                y_coordinate: (y0 as i32) + header.own_attributes.layer_position.y(),
                compressed_pixels_le: pixels,
            }),
        }
    };
    // Blocks are compressed a batch at a time, each batch in parallel and
    // written in order, so that a frame of any size holds about
    // `batch_bytes` of blocks at once (a block a thread at the least).
    let raw_block = (lines * planes.len() * width * 4).max(1);
    let batch = (batch_bytes / raw_block).max(rayon::current_num_threads()).max(1);
    let blocks = height.div_ceil(lines);
    exr::block::write(out, headers.clone(), true, |_, writer| {
        for first in (0..blocks).step_by(batch) {
            let chunks: Vec<Chunk> = (first..(first + batch).min(blocks))
                .into_par_iter()
                .map(block)
                .collect();
            for (index, chunk) in (first..).zip(chunks) {
                writer.write_chunk(index, chunk)?;
            }
        }
        Ok(())
    })
}

/// About how many raw bytes of blocks are compressed at once.
const BATCH_BYTES: usize = 64 << 20;

/// The lines of samples of scan lines `rows` in the order a block holds
/// them: each scan line every plane's line in turn.
fn block_lines<'a>(
    planes: &'a [Samples],
    width: usize,
    rows: Range<usize>,
) -> impl Iterator<Item = impl Iterator<Item = f32> + 'a> + 'a {
    rows.flat_map(move |y| planes.iter().map(move |plane| plane.row(y * width, width)))
}

/// The samples of scan lines `rows` in the order a block holds them
/// ([`block_lines`], one after another).
fn block_samples<'a>(planes: &'a [Samples], width: usize, rows: Range<usize>) -> impl Iterator<Item = f32> + 'a {
    block_lines(planes, width, rows).flatten()
}

/// Scan lines `rows` as a block holds them raw: [`block_samples`],
/// little-endian.
fn raw(planes: &[Samples], width: usize, rows: Range<usize>) -> Vec<u8> {
    block_samples(planes, width, rows).flat_map(f32::to_le_bytes).collect()
}

/// [`raw`] through OpenEXR's predictor: its even-numbered bytes, then its
/// odd-numbered ones, each replaced by its difference from the byte before
/// it plus 128 (the first kept). A sample's four bytes start at an even
/// place: bytes 0 and 2 go to the first half, 1 and 3 to the second.
fn predicted(planes: &[Samples], width: usize, rows: Range<usize>) -> Vec<u8> {
    let half = rows.len() * planes.len() * width * 2;
    if half == 0 {
        return Vec::new();
    }
    let mut split = vec![0u8; 2 * half];
    let (even, odd) = split.split_at_mut(half);
    // Two bytes of each half a sample, a line at a time.
    let halves = even.chunks_exact_mut(2 * width).zip(odd.chunks_exact_mut(2 * width));
    for (samples, (e, o)) in block_lines(planes, width, rows).zip(halves) {
        for ((v, e), o) in samples.zip(e.chunks_exact_mut(2)).zip(o.chunks_exact_mut(2)) {
            let [b0, b1, b2, b3] = v.to_le_bytes();
            (e[0], e[1], o[0], o[1]) = (b0, b2, b1, b3);
        }
    }
    // Differences from a copy, not in place, so that they run as vectors.
    let mut out = Vec::with_capacity(split.len());
    out.push(split[0]);
    out.extend(split.windows(2).map(|w| w[1].wrapping_sub(w[0]).wrapping_add(128)));
    out
}

/// Each byte after the first replaced by its difference from the one
/// before it, plus 128: the predictor's second step as it is defined, to
/// test [`predicted`] by.
#[cfg(test)]
fn differences(bytes: &mut [u8]) {
    let mut previous = bytes.first().copied().unwrap_or(0);
    for b in bytes.iter_mut().skip(1) {
        let here = *b;
        *b = here.wrapping_sub(previous).wrapping_add(128);
        previous = here;
    }
}

/// zlib at [`LEVEL`]; `None` if it fails.
fn deflate(bytes: &[u8]) -> Option<Vec<u8>> {
    let mut z = flate2::write::ZlibEncoder::new(Vec::with_capacity(bytes.len() / 4), flate2::Compression::new(LEVEL));
    z.write_all(bytes).ok()?;
    z.finish().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    type Flat = Image<Layer<AnyChannels<FlatSamples>>>;

    /// An image of f32 channels `names`, channel c's pixel i `samples(c, i)`.
    fn image(w: usize, h: usize, names: &[&'static str], samples: impl Fn(usize, usize) -> f32) -> Flat {
        let list = names
            .iter()
            .enumerate()
            .map(|(c, name)| AnyChannel::new(*name, FlatSamples::F32((0..w * h).map(|i| samples(c, i)).collect())))
            .collect();
        Image::from_layer(Layer::new(
            (w, h),
            LayerAttributes::default(),
            Encoding::SMALL_LOSSLESS,
            AnyChannels::sort(list),
        ))
    }

    /// The samples of `img`'s channels `names`, read in place.
    fn samples<'a>(img: &'a Flat, names: &[&'static str]) -> Vec<Samples<'a>> {
        names
            .iter()
            .map(|name| {
                let c = img
                    .layer_data
                    .channel_data
                    .list
                    .iter()
                    .find(|c| c.name == **name)
                    .unwrap();
                let FlatSamples::F32(v) = &c.sample_data else { panic!() };
                Samples::strided(name, v, 1, 0)
            })
            .collect()
    }

    fn ours(img: &Flat, names: &[&'static str]) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        write_zip(img.write().infer_meta_data(), &samples(img, names), &mut out).unwrap();
        out.into_inner()
    }

    fn theirs(img: &Flat) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        img.write().to_buffered(&mut out).unwrap();
        out.into_inner()
    }

    /// Each channel's name and its samples' bits, as the `exr` crate reads them.
    fn decoded(bytes: &[u8]) -> Vec<(String, Vec<u32>)> {
        let img = crate::exr_layers::read_flat(bytes).unwrap();
        img.layer_data
            .channel_data
            .list
            .iter()
            .map(|c| {
                let FlatSamples::F32(v) = &c.sample_data else {
                    panic!("not f32")
                };
                (c.name.to_string(), v.iter().map(|x| x.to_bits()).collect())
            })
            .collect()
    }

    #[test]
    fn the_predictor_is_openexrs() {
        // One sample, bytes 0x04030201: the even bytes 01 03, then the odd
        // 02 04; each after the first is its difference from the one
        // before, plus 128 (0x80).
        let v = [f32::from_bits(0x0403_0201)];
        let p = predicted(&[Samples::strided("R", &v, 1, 0)], 1, 0..1);
        assert_eq!(p, vec![0x01, 0x82, 0x7f, 0x82]);
        // Two planes, one strided: a line holds the first plane's samples,
        // then the second's, as `raw` lays them out.
        let rgba = [[1.0f32, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]];
        let z = [9.0f32, 10.0];
        let planes = [
            Samples::strided("G", rgba.as_flattened(), 4, 1),
            Samples::strided("Z", &z, 1, 0),
        ];
        let r = raw(&planes, 2, 0..1);
        let le: Vec<u8> = [2.0f32, 6.0, 9.0, 10.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        assert_eq!(r, le);
        let mut split: Vec<u8> = r
            .iter()
            .step_by(2)
            .chain(r.iter().skip(1).step_by(2))
            .copied()
            .collect();
        differences(&mut split);
        assert_eq!(predicted(&planes, 2, 0..1), split);
    }

    #[test]
    fn blocks_read_back_as_the_exr_crates_own() {
        // Several blocks, the last part-filled; smooth channels that deflate
        // well, one of random bits whose blocks do not shrink and are stored
        // raw, and the values a render writes (+inf, zero, integers).
        let (w, h) = (37, 70);
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let noise: Vec<f32> = (0..w * h)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                f32::from_bits((state >> 34) as u32 & 0x3fff_ffff)
            })
            .collect();
        let names = ["Z", "hair.A", "B", "noise", "hair.n"];
        let img = image(w, h, &names, |c, i| match c {
            0 if i % 3 == 0 => f32::INFINITY,
            0 => i as f32 * 0.5,
            1 => (i as f32 * 0.01).sin().abs(),
            2 => 0.0,
            3 => noise[i],
            _ => (i % 23) as f32,
        });
        let (a, b) = (ours(&img, &names), theirs(&img));
        let (da, db) = (decoded(&a), decoded(&b));
        assert_eq!(da.len(), 5);
        assert_eq!(da, db);
        // A block a thread at a time, in batches, writes the same bytes.
        let mut small = std::io::Cursor::new(Vec::new());
        write_batched(img.write().infer_meta_data(), &samples(&img, &names), &mut small, 1).unwrap();
        assert_eq!(small.into_inner(), a);
        // Every sample as it went in.
        for (name, bits) in &da {
            let c = img
                .layer_data
                .channel_data
                .list
                .iter()
                .find(|c| c.name.to_string() == *name)
                .unwrap();
            let FlatSamples::F32(v) = &c.sample_data else { panic!() };
            assert_eq!(bits, &v.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), "{name}");
        }
        // Both compress, to within a tenth of each other's size.
        let ratio = a.len() as f64 / b.len() as f64;
        assert!((0.9..1.1).contains(&ratio), "{} against {} bytes", a.len(), b.len());
    }

    #[test]
    fn a_block_that_does_not_shrink_is_stored_raw() {
        // One block of 2×1 samples: deflate's header alone outgrows them.
        let img = image(2, 1, &["R"], |_, i| i as f32 + 0.25);
        let bytes = ours(&img, &["R"]);
        assert_eq!(
            decoded(&bytes),
            vec![("R".to_string(), vec![0.25f32.to_bits(), 1.25f32.to_bits()])]
        );
        // The file ends with the block: its 8 raw bytes, little-endian.
        let tail: Vec<u8> = [0.25f32, 1.25].iter().flat_map(|v| v.to_le_bytes()).collect();
        assert!(bytes.ends_with(&tail));
    }

    #[test]
    fn channels_that_do_not_fit_the_header_are_refused() {
        let img = image(4, 4, &["R"], |_, i| i as f32);
        let headers = || img.write().infer_meta_data();
        let short = [1.0f32; 15];
        let mut out = std::io::Cursor::new(Vec::new());
        assert!(write_zip(headers(), &[Samples::strided("R", &short, 1, 0)], &mut out).is_err());
        assert!(write_zip(headers(), &[Samples::strided("G", &[0.0; 16], 1, 0)], &mut out).is_err());
    }
}
