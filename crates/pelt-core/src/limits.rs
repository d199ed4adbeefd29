//! The limits a render must fit in, checked by the core before it
//! allocates, so that a library caller is as safe as the command line.
//!
//! - hairs: at most [`MAX_HAIRS`], since tiles number hairs with u32;
//! - pixels: at most [`MAX_PIXELS`];
//! - memory: an estimate of the render's peak ([`MemoryEstimate`]) against
//!   a budget, by default [`DEFAULT_MEMORY_SHARE`] of physical memory.

use std::fmt;

/// The most hairs one render takes: tiles number hairs with u32.
pub const MAX_HAIRS: u64 = u32::MAX as u64;
/// The most pixels one image has.
pub const MAX_PIXELS: u64 = 1 << 28;
/// The most memory one light's deep opacity map may take (1 GiB).
pub const MAX_SHADOW_MAP_BYTES: u64 = 1 << 30;
/// The share of physical memory a render may plan to use by default.
pub const DEFAULT_MEMORY_SHARE: f64 = 0.75;
/// The budget when physical memory cannot be read.
pub const FALLBACK_MEMORY_BUDGET: u64 = 8 << 30;

/// A render over one of the limits.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum LimitError {
    /// More hairs than [`MAX_HAIRS`].
    Hairs {
        /// Hairs asked for (at the render's density).
        hairs: u64,
        /// Density that multiplied the scene's count.
        density: f64,
    },
    /// More pixels than [`MAX_PIXELS`].
    Pixels {
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// One tile's fragments did not fit in memory.
    TileFragments {
        /// The tile's left pixel.
        x: u32,
        /// The tile's top pixel.
        y: u32,
        /// Fragments it held when memory ran out.
        fragments: u64,
    },
    /// The estimated peak memory is over the budget.
    Memory {
        /// The estimate, and what drives it.
        estimate: MemoryEstimate,
        /// The budget, bytes.
        budget: u64,
    },
}

impl fmt::Display for LimitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LimitError::Hairs { hairs, density } => write!(
                f,
                "{hairs} hairs asked for (density {density}): at most {MAX_HAIRS} are supported"
            ),
            LimitError::Pixels { width, height } => write!(
                f,
                "camera.resolution: {width} x {height} is more than {MAX_PIXELS} pixels"
            ),
            LimitError::TileFragments { x, y, fragments } => write!(
                f,
                "the tile at pixel ({x}, {y}) ran out of memory after {fragments} fragments: lower the hair count \
                 or width, or render.tile_size"
            ),
            LimitError::Memory { estimate, budget } => write!(
                f,
                "the render would need about {} (budget {}): {}; lower camera.resolution or render.samples, \
                 or raise the budget with --max-memory",
                gib(estimate.total()),
                gib(*budget),
                estimate.drivers()
            ),
        }
    }
}

impl std::error::Error for LimitError {}

fn gib(bytes: u64) -> String {
    format!("{:.2} GiB", bytes as f64 / (1u64 << 30) as f64)
}

/// What a render's peak memory is made of, in bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemoryEstimate {
    /// Pixels of the image.
    pub pixels: u64,
    /// Opaque sub-samples per pixel (`render.samples`²).
    pub subsamples: u64,
    /// The per-pixel layers, tile outputs, z-buffer and file buffers.
    pub image_bytes: u64,
    /// Hairs to bin.
    pub hairs: u64,
    /// The bins, at least one tile per hair.
    pub bin_bytes: u64,
}

impl MemoryEstimate {
    /// Per pixel: layers (hair 16, n 4, δᾱ 4, surface 16, z 4, beauty 16),
    /// a composited tile pixel (48), the EXR planes and their compressed
    /// copy (2 × 76), and the z-buffer's depth (4 per sub-sample).
    const BYTES_PER_PIXEL: u64 = 16 + 4 + 4 + 16 + 4 + 16 + 48 + 2 * 76;
    /// The `fragment` model's layer and its tile pixels.
    const FRAGMENT_BYTES_PER_PIXEL: u64 = 16 + 48 + 2 * 16;
    /// A binned (tile, hair) pair, and its entry in the tile's list.
    const BYTES_PER_BIN: u64 = 8 + 4;

    /// The estimate for an image of `width × height` with `samples`² opaque
    /// sub-samples, `hairs` hairs, and the `fragment` layer or not.
    pub fn new(width: u32, height: u32, samples: u32, hairs: u64, fragment_layer: bool) -> Self {
        let pixels = width as u64 * height as u64;
        let subsamples = samples as u64 * samples as u64;
        let per_pixel = Self::BYTES_PER_PIXEL
            + 4 * subsamples
            + if fragment_layer {
                Self::FRAGMENT_BYTES_PER_PIXEL
            } else {
                0
            };
        MemoryEstimate {
            pixels,
            subsamples,
            image_bytes: pixels.saturating_mul(per_pixel),
            hairs,
            bin_bytes: hairs.saturating_mul(Self::BYTES_PER_BIN),
        }
    }

    /// The whole estimate, bytes.
    pub fn total(&self) -> u64 {
        self.image_bytes.saturating_add(self.bin_bytes)
    }

    /// The keys that drive it, with their share.
    pub fn drivers(&self) -> String {
        format!(
            "{} for {} pixels with {} sub-samples each (camera.resolution, render.samples), {} for {} hairs \
             (count, follow_hairs, --density)",
            gib(self.image_bytes),
            self.pixels,
            self.subsamples,
            gib(self.bin_bytes),
            self.hairs
        )
    }
}

/// The default memory budget: [`DEFAULT_MEMORY_SHARE`] of physical memory.
pub fn default_memory_budget() -> u64 {
    physical_memory().map_or(FALLBACK_MEMORY_BUDGET, |m| (m as f64 * DEFAULT_MEMORY_SHARE) as u64)
}

/// Physical memory in bytes, where the system says (Linux).
pub fn physical_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Checks a render of `hairs` hairs (at `density`) into a `width × height`
/// image against every limit; `budget` in bytes.
pub fn check(
    width: u32,
    height: u32,
    samples: u32,
    hairs: u64,
    density: f64,
    fragment_layer: bool,
    budget: u64,
) -> Result<MemoryEstimate, LimitError> {
    if width as u64 * height as u64 > MAX_PIXELS {
        return Err(LimitError::Pixels { width, height });
    }
    if hairs > MAX_HAIRS {
        return Err(LimitError::Hairs { hairs, density });
    }
    let estimate = MemoryEstimate::new(width, height, samples, hairs, fragment_layer);
    if estimate.total() > budget {
        return Err(LimitError::Memory { estimate, budget });
    }
    Ok(estimate)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_limit_is_enforced() {
        let big = 1u64 << 40;
        assert!(check(1920, 1080, 4, 1_800_000, 1.0, true, big).is_ok());
        assert!(matches!(
            check(16385, 16384, 4, 1, 1.0, false, big),
            Err(LimitError::Pixels { .. })
        ));
        assert!(matches!(
            check(64, 64, 4, MAX_HAIRS + 1, 1.0, false, big),
            Err(LimitError::Hairs { .. })
        ));
        // 2^28 pixels with 16 sub-samples: some 100 GB, refused under 24 GiB.
        let e = check(16384, 16384, 4, 0, 1.0, false, 24 << 30).unwrap_err();
        assert!(matches!(e, LimitError::Memory { .. }));
        assert!(e.to_string().contains("camera.resolution"), "{e}");
    }

    #[test]
    fn the_estimate_grows_with_pixels_samples_and_hairs() {
        let a = MemoryEstimate::new(100, 100, 4, 1000, false);
        assert_eq!(a.image_bytes, 10_000 * (MemoryEstimate::BYTES_PER_PIXEL + 64));
        assert_eq!(a.bin_bytes, 12_000);
        assert!(MemoryEstimate::new(100, 100, 8, 1000, false).total() > a.total());
        assert!(MemoryEstimate::new(100, 100, 4, 1000, true).total() > a.total());
        assert!(MemoryEstimate::new(200, 100, 4, 1000, false).total() > a.total());
        assert_eq!(MemoryEstimate::new(100, 100, 4, 2000, false).bin_bytes, 24_000);
    }
}
