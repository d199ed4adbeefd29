//! Geometric compensation: the production baselines that make up for
//! missing hairs in geometry instead of in the image.
//!
//! Each hair source's mean visible coverage per hair per pixel, r, and mean
//! radiance are measured on a sample of its hairs (at most
//! [`defaults::COMPENSATION_SAMPLE`], evenly strided). Then (Cook, Halstead,
//! Planck and Ryu 2007, eq. 6) every ribbon is widened by the area scale
//! s = (1 − (1 − r)^RF) / r, and optionally its colour pulled toward the
//! mean by √(1/RF). The result is a [`shade::Adjust`] per source, which the
//! tile pass applies to shaded vertices.
//!
//! [`shade::Adjust`]: crate::shade::Adjust

use std::sync::atomic::AtomicBool;

use glam::DVec3;
use rayon::prelude::*;

use crate::defaults;
use crate::render::binning::HairIndex;
use crate::render::cancelled;
use crate::render::seam_colours::SeamColours;
use crate::render::strand_cache::StrandCache;
use crate::render::tile_pass::{HairPass, Radiance, TilePass};
use crate::render::view::View;
use crate::renormalize::mean_alpha;
use crate::shade::Adjust;
use crate::strand::Contrast;
use crate::world::World;
use crate::zbuffer::ZBuffer;

crate::named_enum! {
    /// Geometric compensation for missing hairs.
    pub enum Compensation: "compensation", default None {
        /// Renormalize in the image (the paper's method), or not at all.
        None = "none",
        /// Widen each hair so its expected coverage matches RF hairs
        /// (Cook, Halstead, Planck and Ryu 2007, eq. 6).
        Widen = "widen",
        /// The same coverage through ribbons at least `min_pixel_width`
        /// wide, made transparent to match (the min-pixel-width family).
        Opacity = "opacity",
    }
}

/// What a geometric compensation measured and applied, per hair source.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CompensationStats {
    /// The method.
    pub method: Compensation,
    /// Mean visible coverage per hair per pixel, r, measured on a sample
    /// of hairs at their own width.
    pub coverage_per_hair: Vec<f64>,
    /// Area scale s = (1 − (1 − r)^RF) / r (Cook et al. 2007, eq. 6).
    pub area_scale: Vec<f64>,
    /// Colour pulled toward the mean by this factor, √(1/RF), or 1.
    pub contrast: f64,
}

/// Measures each hair source of `world` in `view` and plans `method` for
/// factor `rf`: one [`Adjust`] per source, and what was measured. When
/// `cancel` turns true it stops between chunks of the sample, and what it
/// returns is then not to be used.
pub fn plan(
    world: &World,
    view: View,
    index: &HairIndex,
    zbuffer: &ZBuffer,
    (method, rf): (Compensation, f64),
    cancel: Option<&AtomicBool>,
) -> (Vec<Adjust>, CompensationStats) {
    let settings = &world.settings;
    let k = if settings.compensation_contrast {
        (1.0 / rf).sqrt()
    } else {
        1.0
    };
    let none = vec![Adjust::NONE; world.hairs.len()];
    let pass = TilePass {
        world,
        view,
        index,
        zbuffer,
        adjust: &none,
        radiance: Radiance::Shaded,
        lighting: &world.lighting,
        // A sample of hairs, each grown once: nothing to cache.
        strands: &StrandCache::none(),
        seams: &SeamColours::none(),
        // A compensated render is composed with RF 1.
        contrast: Contrast::NONE,
    };
    let mut adjust = Vec::new();
    let mut stats = CompensationStats {
        method,
        coverage_per_hair: Vec::new(),
        area_scale: Vec::new(),
        contrast: k,
    };
    for g in 0..world.hairs.len() {
        let (sum, count, color) = measure_source(&pass, g, cancel);
        let r = if count > 0 { (sum / count as f64).min(1.0) } else { 0.0 };
        let s = if r > 0.0 { mean_alpha(r, rf) / r } else { rf };
        let mean = if sum > 0.0 { color / sum } else { DVec3::ZERO };
        stats.coverage_per_hair.push(r);
        stats.area_scale.push(s);
        adjust.push(Adjust {
            width_scale: s,
            min_width: if method == Compensation::Opacity {
                settings.min_pixel_width
            } else {
                0.0
            },
            contrast: (k != 1.0).then_some((mean, k)),
        });
    }
    (adjust, stats)
}

/// (Σ δα, fragments, Σ δα·δi) over a strided sample of source `g`'s hairs,
/// summed per chunk and merged in chunk order.
fn measure_source(pass: &TilePass, g: usize, cancel: Option<&AtomicBool>) -> (f64, u64, DVec3) {
    let n = pass.index.count(g);
    let stride = (n / defaults::COMPENSATION_SAMPLE).max(1);
    let sample: Vec<u64> = (0..n).step_by(stride as usize).collect();
    let full = pass.view.grid.full();
    let parts: Vec<(f64, u64, DVec3)> = sample
        .par_chunks(512)
        .map(|chunk| {
            let mut hair = HairPass::default();
            let mut acc = (0.0, 0u64, DVec3::ZERO);
            if cancelled(cancel) {
                return acc;
            }
            for &h in chunk {
                for (_, f) in hair.visible(pass, g, h, &Adjust::NONE, full).0 {
                    acc.0 += f.dalpha;
                    acc.1 += 1;
                    acc.2 += f.color * f.dalpha;
                }
            }
            acc
        })
        .collect();
    parts
        .iter()
        .fold((0.0, 0u64, DVec3::ZERO), |a, p| (a.0 + p.0, a.1 + p.1, a.2 + p.2))
}
