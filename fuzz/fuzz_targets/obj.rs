//! Fuzz target: the obj strand reader must return, never panic or abort.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = pelt_strands::obj::parse(data, None);
    let _ = pelt_strands::obj::parse_widths(data);
});
