//! Every default value of a scene key, in one place.
//!
//! `scene.rs` takes its serde defaults from here, and `docs/scene-format.md`
//! quotes them. Change a default here and only here.

/// `camera.margin`: room around framed bounds, as a fraction of their size.
pub const FRAME_MARGIN: f64 = 0.05;
/// `camera.up`.
pub const UP: [f64; 3] = [0.0, 1.0, 0.0];
/// `camera.fov`: vertical field of view, degrees.
pub const FOV_DEGREES: f64 = 40.0;

/// `render.renormalization_factor`: 1 renders what is there.
pub const RENORMALIZATION_FACTOR: f64 = 1.0;
/// `render.min_pixel_width`, pixels (`compensation = "opacity"`).
pub const MIN_PIXEL_WIDTH: f64 = 1.0;
/// `render.compensation_contrast`.
pub const COMPENSATION_CONTRAST: bool = true;
/// `render.renormalization_contrast`.
pub const RENORMALIZATION_CONTRAST: bool = true;
/// `render.background`: black.
pub const BACKGROUND: [f64; 3] = [0.0; 3];
/// `render.samples`: opaque sub-samples per pixel along each axis.
pub const SAMPLES: u32 = 4;
/// The most `render.samples` are taken (more is clamped to this).
pub const MAX_SAMPLES: u32 = 16;
/// `render.max_segment_length`: longest diced piece, pixels.
pub const MAX_SEGMENT_LENGTH: f64 = 1.0;
/// Lights' `shadows`: whether they cast deep opacity shadows.
pub const SHADOWS: bool = true;
/// `render.shading_rate`: most pixels between shaded vertices of a hair.
pub const SHADING_RATE: f64 = 2.0;
/// `render.tile_size`, pixels.
pub const TILE_SIZE: u32 = 64;
/// The smallest `render.tile_size`: below it the per-tile bookkeeping
/// outweighs the pixels (tile 1 at 512² takes 16 GB of address space).
pub const MIN_TILE_SIZE: u32 = 8;
/// The largest `render.tile_size`.
pub const MAX_TILE_SIZE: u32 = 1024;
/// The largest `groom.segments`: each segment is a vertex per hair per
/// thread, and 1e8 of them exhaust memory.
pub const MAX_SEGMENTS: u32 = 10_000;
/// The largest `tessellation`: 1024 gives 2–4 M triangles.
pub const MAX_TESSELLATION: u32 = 1024;
/// The largest `strands.follow_hairs` per guide (TressFX uses up to ~30).
pub const MAX_FOLLOW_HAIRS: u32 = 10_000;

/// Light and ambient colour: white.
pub const LIGHT_COLOR: [f64; 3] = [1.0; 3];
/// A light's `intensity`.
pub const LIGHT_INTENSITY: f64 = 1.0;
/// `ambient.intensity`: no ambient light.
pub const AMBIENT_INTENSITY: f64 = 0.0;

/// A surface's `color`.
pub const SURFACE_COLOR: [f64; 3] = [0.5; 3];
/// `nurbs.tessellation` and `sphere.tessellation`: quads per direction.
pub const TESSELLATION: u32 = 96;

/// `groom.segments`.
pub const SEGMENTS: u32 = 8;
/// `groom.gravity_direction`.
pub const GRAVITY_DIRECTION: [f64; 3] = [0.0, -1.0, 0.0];
/// `groom.curl_turns`.
pub const CURL_TURNS: f64 = 2.0;
/// Kajiya-Kay `diffuse`.
pub const DIFFUSE: f64 = 0.8;
/// Kajiya-Kay `specular`.
pub const SPECULAR: f64 = 0.2;
/// Kajiya-Kay `specular_exponent`.
pub const SPECULAR_EXPONENT: f64 = 40.0;
/// `specular_color`.
pub const SPECULAR_COLOR: [f64; 3] = [1.0; 3];

/// Albedo of imported strands when neither the file nor the scene gives one.
pub const STRAND_COLOR: [f64; 3] = [0.4, 0.3, 0.2];
/// Albedo of particles when neither the file nor the scene gives one.
pub const PARTICLE_COLOR: [f64; 3] = [0.8; 3];
/// `strands.follow_radius`, as a fraction of the strands' bounding diagonal.
pub const FOLLOW_RADIUS_FRACTION: f64 = 0.01;
/// `strands.follow_tip_spread`.
pub const FOLLOW_TIP_SPREAD: f64 = 1.0;

/// Hairs of each source that a geometric compensation measures (at most).
pub const COMPENSATION_SAMPLE: u64 = 20_000;
