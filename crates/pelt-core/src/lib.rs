//! pelt's renderer, after J. Tessendorf, "Renormalized Rendering of
//! Unresolved Objects" (1998).
//!
//! Data flows one way through the stages, one module each:
//!
//! | stage | module | in → out |
//! | --- | --- | --- |
//! | scene | [`scene`], [`world`] | TOML → [`world::World`] |
//! | groom | [`groom`], [`imported`], [`particle`] | (seed, k) → [`strand::Strand`] or [`particle::Particle`] |
//! | shade | [`shade`] | strand → [`strand::ShadedVertex`]es; particle → [`shade::ShadedParticle`] |
//! | rasterize | [`coverage`], [`disc`], [`motion`] | shaded strand or particle → [`coverage::HairFragment`] per pixel (exact δα, averaged over the shutter when it moves) |
//! | hide | [`zbuffer`], [`hide`] | surfaces → sub-sample depths; fragments kept where in front, ordered |
//! | composite | [`composite`] | ordered fragments → [`composite::HairPixel`] (i_n, α_n, n, δᾱ) |
//! | renormalize | [`renormalize`] | T = ⟨α_m⟩/⟨α_n⟩ on the hair layer |
//! | layers | [`layers`] | everything a file stores; composes the final image |
//!
//! [`render::render`] drives them: a [`render::view::View`] is binned, its
//! tiles run through a [`render::tile_pass::TilePass`] whose fragments go
//! to a consumer, and the tiles are assembled. What a render measures for
//! the analysis is in [`measure`]; the analysis itself is the
//! `pelt-analysis` crate. Every limit a render must fit is checked here
//! ([`limits`]), so the core is safe to call as a library.

#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod camera;
pub mod compensation;
pub mod composite;
pub mod coverage;
pub mod defaults;
pub mod disc;
pub mod dual_scattering;
pub mod error;
pub mod geometry;
pub mod groom;
pub mod hair_bsdf;
pub mod hide;
pub mod imported;
pub mod layers;
pub mod limits;
pub mod measure;
pub mod motion;
pub mod names;
pub mod overlap;
pub mod particle;
pub mod pooled;
pub mod render;
pub mod renormalize;
mod ribbon_scan;
pub mod rng;
pub mod scene;
pub mod shade;
pub mod shadow;
pub mod strand;
pub mod world;
pub mod zbuffer;

pub use error::{Error, InputError};
pub use layers::Layers;
pub use render::{render, Render, RenderOptions};
pub use scene::SceneFile;
pub use world::World;

/// Reads a scene file and builds its world.
pub fn load_world(path: &std::path::Path) -> Result<World, InputError> {
    World::build(&SceneFile::load(path)?)
}
