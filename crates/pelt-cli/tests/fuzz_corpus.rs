//! The fuzzers' seed corpus (`fuzz/corpus/`), replayed as a plain test so
//! that CI checks every parser on it without libFuzzer: each input is read
//! or refused with an error, and nothing panics. `scripts/fuzz` runs the
//! real fuzzers from the same seeds.

use std::path::{Path, PathBuf};

fn corpus(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} is empty", dir.display());
    files
        .into_iter()
        .map(|p| (p.clone(), std::fs::read(&p).unwrap()))
        .collect()
}

/// Each seed, and every prefix of it at 37 lengths, through `parse`.
fn replay(target: &str, parse: impl Fn(&[u8]) -> bool) -> usize {
    let mut accepted = 0;
    for (path, bytes) in corpus(target) {
        let whole = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| parse(&bytes)))
            .unwrap_or_else(|_| panic!("{} panicked", path.display()));
        accepted += whole as usize;
        for k in 0..37 {
            let cut = bytes.len() * k / 37;
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| parse(&bytes[..cut])));
            assert!(r.is_ok(), "{} cut at {cut} panicked", path.display());
        }
    }
    accepted
}

#[test]
fn every_seed_is_read_and_every_truncation_refused_cleanly() {
    use pelt_strands::{cyhair, obj, tfx};
    // Every seed is a valid input of its format.
    assert_eq!(replay("cyhair", |b| cyhair::parse(b).is_ok()), 2);
    assert_eq!(replay("tfx_binary", |b| tfx::parse_binary(b).is_ok()), 2);
    assert_eq!(replay("tfx_text", |b| tfx::parse_text(b).is_ok()), 2);
    assert!(replay("obj", |b| obj::parse(b, None).is_ok() || obj::parse_widths(b).is_ok()) == 3);
    let scene = |b: &[u8]| {
        std::str::from_utf8(b).ok().is_some_and(|t| {
            pelt_core::SceneFile::parse(Path::new("seed.toml"), t.to_string())
                .ok()
                .is_some_and(|s| pelt_core::World::build(&s).is_ok())
        })
    };
    assert_eq!(replay("scene", scene), 4);
    let points = |b: &[u8]| {
        let as_ply = pelt_strands::points::parse(b, Path::new("seed.ply")).is_ok();
        let as_csv = pelt_strands::points::parse(b, Path::new("seed.csv")).is_ok();
        as_ply || as_csv
    };
    assert_eq!(replay("points", points), 3);
    let exr = |b: &[u8]| pelt_io::exr_layers::read_layers_from(b, Path::new("seed.exr")).is_ok();
    assert_eq!(replay("exr", exr), 2);
}
