//! Fuzz target: any scene text is parsed and resolved into a world, or
//! refused with an error; never a panic or an abort. Worlds that build are
//! checked against the core's limits, as a render would be.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(scene) = pelt_core::SceneFile::parse(std::path::Path::new("fuzz.toml"), text.to_string()) else {
        return;
    };
    // Resolving reads files the scene names: keep to the ones it cannot.
    if text.contains("file") {
        return;
    }
    if let Ok(world) = pelt_core::World::build(&scene) {
        let _ = pelt_core::limits::check(
            world.camera.width,
            world.camera.height,
            world.settings.samples,
            world.hair_count(),
            1.0,
            false,
            1 << 30,
        );
    }
});
