//! Fuzz target: the tfx_binary strand reader must return, never panic or abort.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = pelt_strands::tfx::parse_binary(data);
});
