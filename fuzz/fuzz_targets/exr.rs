//! Fuzz target: the EXR reader returns layers or an error for any bytes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = pelt_io::exr_layers::read_layers_from(data, std::path::Path::new("fuzz.exr"));
});
