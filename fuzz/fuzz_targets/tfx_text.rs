//! Fuzz target: the tfx_text strand reader must return, never panic or abort.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = pelt_strands::tfx::parse_text(data);
});
