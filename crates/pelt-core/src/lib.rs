//! pelt's render pipeline, after J. Tessendorf, "Renormalized Rendering of
//! Unresolved Objects" (1998).
//!
//! Data flows one way through the stages, one module each:
//!
//! | stage | module | in → out |
//! | --- | --- | --- |
//! | scene | [`scene`], [`world`] | TOML → [`world::World`] |
//! | groom | [`groom`] | (seed, k) → [`groom::Strand`] |
//! | shade | [`shade`] | strand → [`shade::ShadedVertex`]es |
//! | rasterize | [`coverage`] | shaded strand → [`coverage::HairFragment`] per pixel (exact δα) |
//! | hide | [`zbuffer`], [`hide`] | surfaces → sub-sample depths; fragments kept where in front, ordered |
//! | composite | [`composite`] | ordered fragments → [`composite::HairPixel`] (i_n, α_n, n, δᾱ) |
//! | renormalize | [`renormalize`] | T = ⟨α_m⟩/⟨α_n⟩ on the hair layer |
//! | layers | [`layers`] | everything a file stores; composes the final image |
//!
//! [`render::render`] drives them over tiles; [`stats`] measures the result.

pub mod assumptions;
pub mod camera;
pub mod compare;
pub mod composite;
pub mod coverage;
pub mod error;
pub mod fits;
pub mod geometry;
pub mod groom;
pub mod hide;
pub mod layers;
pub mod render;
pub mod renormalize;
pub mod rng;
pub mod scene;
pub mod shade;
pub mod stats;
pub mod strands;
pub mod world;
pub mod zbuffer;

pub use error::InputError;
pub use layers::Layers;
pub use render::{render, Render, RenderOptions, RenderStats};
pub use scene::SceneFile;
pub use world::World;

/// Reads a scene file and builds its world.
pub fn load_world(path: &std::path::Path) -> Result<World, InputError> {
    World::build(&SceneFile::load(path)?)
}
