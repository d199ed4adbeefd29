//! Fuzz target: the PLY and CSV point readers must return, never panic or abort.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = pelt_strands::points::parse(data, std::path::Path::new("f.ply"));
    let _ = pelt_strands::points::parse(data, std::path::Path::new("f.csv"));
});
