//! The real strand files in `../shared/data/real`: every one loads with
//! the counts its SOURCE.md gives, and thousands of damaged copies are
//! refused cleanly — an error or a warning, never a panic.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use pelt_strands::{detect, parse, read, Format};

/// `../shared/data/real`, or `None` (and a note) when it is not beside the
/// checkout. CI sets `PELT_REQUIRE_SHARED`, and there a missing folder fails.
fn shared() -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/real");
    if root.is_dir() {
        return Some(root);
    }
    assert!(
        std::env::var_os("PELT_REQUIRE_SHARED").is_none(),
        "../shared/data/real is missing and PELT_REQUIRE_SHARED is set"
    );
    eprintln!("skipped: this test reads ../shared/data/real, which is not beside the checkout");
    None
}

fn real(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/real")
        .join(path)
}

/// (file, format, strands, vertices per strand), from each SOURCE.md.
const FILES: &[(&str, Format, usize, usize)] = &[
    ("tressfx3-amd/bear/bear.tfx", Format::TfxV3, 48_113, 4),
    ("tressfx3-amd/ponytail/front_top.tfx", Format::TfxV3, 876, 16),
    ("tressfx3-amd/ponytail/side.tfx", Format::TfxV3, 3_066, 16),
    ("tressfx3-amd/ponytail/back.tfx", Format::TfxV3, 517, 16),
    ("tressfx3-amd/ponytail/tail.tfx", Format::TfxV3, 474, 16),
    ("tressfx3-amd/testhair1/TestHair1.tfx", Format::TfxV3, 10_027, 4),
    ("tressfx4-ratboy/Ratboy_mohawk.tfx", Format::TfxV4, 2_228, 32),
    (
        "sintel-frostbitten/SintelHairOriginal-sintel_hair.16points.tfx",
        Format::TfxV4,
        11_400,
        16,
    ),
    (
        "sintel-tressfx-opengl/GEO-sintel_hair_emit.001-sintel_hair.tfx",
        Format::TfxV4,
        228,
        32,
    ),
];

#[test]
fn every_real_file_loads_with_its_documented_counts() {
    if shared().is_none() {
        return;
    }
    for &(file, format, strands, verts) in FILES {
        let f = read(&real(file)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(f.format, format, "{file}");
        assert_eq!(f.curves.len(), strands, "{file}");
        assert_eq!(f.curves.points.len(), strands * verts, "{file}");
        assert!(
            f.curves.widths.is_none() && f.curves.colors.is_none(),
            "{file}: no thickness or colour arrays"
        );
        let (lo, hi) = f.curves.bounds().unwrap();
        assert!((0..3).all(|c| hi[c] > lo[c]), "{file}");
    }
}

/// A small deterministic generator (xorshift) for the mutations.
struct Xs(u64);
impl Xs {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Damages `bytes` in one of several ways.
fn mutate(bytes: &[u8], rng: &mut Xs, header: usize) -> Vec<u8> {
    let mut b = bytes.to_vec();
    match rng.below(5) {
        // Truncate anywhere, often inside the header.
        0 => {
            let at = if rng.below(2) == 0 {
                rng.below(header + 8)
            } else {
                rng.below(b.len())
            };
            b.truncate(at);
        }
        // Flip a few random bytes anywhere.
        1 => {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
        }
        // Overwrite one 32-bit header field with an extreme or random value.
        2 => {
            let field = 4 * rng.below(header.min(b.len()) / 4);
            let v = [
                0u32,
                1,
                2,
                3,
                u32::MAX,
                0x7fc0_0000,
                0x7f80_0000,
                0x4040_0000,
                rng.next() as u32,
            ][rng.below(9)];
            b[field..field + 4].copy_from_slice(&v.to_le_bytes());
        }
        // Write NaN or infinity into the data.
        3 => {
            let i = 4 * (rng.below(b.len() / 4 - 1));
            let v = [f32::NAN, f32::INFINITY, -f32::INFINITY][rng.below(3)];
            b[i..i + 4].copy_from_slice(&v.to_le_bytes());
        }
        // Append junk.
        _ => {
            for _ in 0..1 + rng.below(64) {
                b.push(rng.next() as u8);
            }
        }
    }
    b
}

#[test]
fn damaged_real_files_never_panic() {
    if shared().is_none() {
        return;
    }
    let mut rng = Xs(0x9e37_79b9_7f4a_7c15);
    let mut total = 0;
    let mut refused = 0;
    for &(file, _, strands, _) in FILES {
        let bytes = std::fs::read(real(file)).unwrap();
        let header = if bytes[0..4] == 3.0f32.to_le_bytes() { 296 } else { 160 };
        // Fewer mutations of the largest files keep the test quick.
        let n = if strands > 5_000 { 150 } else { 600 };
        for k in 0..n {
            let damaged = mutate(&bytes, &mut rng, header);
            let path = real(file);
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                detect(&damaged, &path).and_then(|f| parse(&damaged, f))
            }));
            match outcome {
                Err(_) => panic!("{file}: mutation {k} panicked"),
                Ok(Err(e)) => {
                    assert!(!e.message.is_empty());
                    refused += 1;
                }
                Ok(Ok(f)) => assert!(f.curves.points.iter().all(|p| p.iter().all(|c| c.is_finite()))),
            }
            total += 1;
        }
    }
    assert!(total >= 3_000, "{total}");
    // Most damage is detected; flips inside coordinates may stay valid.
    assert!(refused > total / 4, "{refused} of {total} refused");
}

#[test]
fn damaged_hair_files_never_panic() {
    if shared().is_none() {
        return;
    }
    // No .hair file ships here; damage one written from a real groom.
    let tfx = read(&real("tressfx3-amd/ponytail/tail.tfx")).unwrap();
    let mut s = tfx.curves.clone();
    s.widths = Some(vec![0.1; s.points.len()]);
    s.colors = Some(vec![[0.6, 0.4, 0.3]; s.points.len()]);
    let bytes = pelt_strands::cyhair::write(&s);
    assert_eq!(pelt_strands::cyhair::parse(&bytes).unwrap().curves, s);
    let mut rng = Xs(12345);
    for k in 0..1_000 {
        let damaged = mutate(&bytes, &mut rng, 128);
        let r = catch_unwind(AssertUnwindSafe(|| pelt_strands::cyhair::parse(&damaged)));
        assert!(r.is_ok(), "mutation {k} panicked");
    }
}
