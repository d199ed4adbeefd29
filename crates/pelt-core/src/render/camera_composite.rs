//! The camera's consumer of a tile pass: fragments grouped by pixel,
//! ordered, and composited into the hair layer with the paper's recurrence.
//!
//! It also takes the measurements the analysis needs (δα of every visible
//! fragment, same-pixel pairs in depth order) and, for the `fragment`
//! renormalization model, composites each pixel a second time with every
//! fragment standing for RF hairs.

use crate::composite::HairPixel;
use crate::coverage::{HairFragment, PixelRect};
use crate::hide::{composite_extrapolated, composite_pixel, Fragment, Hiding};
use crate::limits::LimitError;
use crate::measure::{DalphaAccumulator, PairAccumulator};

use super::tile_pass::FragmentSink;

/// Collects one tile's fragments; [`CameraComposite::finish`] composites.
pub struct CameraComposite {
    rect: PixelRect,
    hiding: Hiding,
    fragment_rf: Option<f64>,
    kept: Vec<Fragment>,
    /// Set when memory for the fragments ran out: the tile then fails
    /// with an error instead of aborting the process.
    out_of_memory: bool,
}

/// One composited tile.
pub struct TileOutput {
    /// The tile's pixels.
    pub rect: PixelRect,
    /// Its hair layer, row-major within `rect`.
    pub pixels: Vec<HairPixel>,
    /// The same, renormalized per fragment (the `fragment` model), when asked.
    pub extrapolated: Option<Vec<HairPixel>>,
    /// δα of its visible fragments.
    pub dalpha: DalphaAccumulator,
    /// Its same-pixel pair sums.
    pub pairs: PairAccumulator,
}

impl CameraComposite {
    /// A consumer for tile `rect`, ordering by `hiding`; `fragment_rf` asks
    /// for the `fragment` model's layer with that factor.
    pub fn new(rect: PixelRect, hiding: Hiding, fragment_rf: Option<f64>) -> Self {
        CameraComposite {
            rect,
            hiding,
            fragment_rf,
            kept: Vec::new(),
            out_of_memory: false,
        }
    }

    /// Composites every pixel of the tile; fails, rather than aborting,
    /// when its fragments do not fit in memory.
    pub fn finish(self) -> Result<TileOutput, LimitError> {
        let CameraComposite {
            rect,
            hiding,
            fragment_rf,
            kept,
            out_of_memory,
        } = self;
        let too_many = || LimitError::TileFragments {
            x: rect.x0 as u32,
            y: rect.y0 as u32,
            fragments: kept.len() as u64,
        };
        if out_of_memory {
            return Err(too_many());
        }
        let npix = rect.width() * rect.height();
        let Some((start, mut grouped)) = group_by_pixel(&kept, npix) else {
            return Err(too_many());
        };
        drop(kept);
        let mut out = TileOutput {
            rect,
            pixels: vec![HairPixel::default(); npix],
            extrapolated: fragment_rf.map(|_| vec![HairPixel::default(); npix]),
            dalpha: DalphaAccumulator::default(),
            pairs: PairAccumulator::default(),
        };
        let mut by_depth: Vec<(f32, f64)> = Vec::new();
        let mut far_to_near: Vec<f64> = Vec::new();
        for i in 0..npix {
            let group = &mut grouped[start[i]..start[i + 1]];
            if group.is_empty() {
                continue;
            }
            out.pixels[i] = composite_pixel(group, hiding);
            if let (Some(rf), Some(e)) = (fragment_rf, out.extrapolated.as_mut()) {
                e[i] = composite_extrapolated(group, rf);
            }
            for f in group.iter() {
                out.dalpha.add(f.dalpha as f64);
            }
            // The independence checks want δα in depth order, far first.
            by_depth.clear();
            by_depth.extend(group.iter().map(|f| (f.depth, f.dalpha as f64)));
            if hiding == Hiding::Unordered {
                by_depth.sort_by(|a, b| b.0.total_cmp(&a.0));
            }
            far_to_near.clear();
            far_to_near.extend(by_depth.iter().map(|p| p.1));
            out.pairs.add_pixel(&far_to_near);
        }
        Ok(out)
    }
}

impl FragmentSink for CameraComposite {
    #[inline]
    fn fragment(&mut self, hair: u32, f: &HairFragment) {
        if self.kept.len() == self.kept.capacity() {
            // Grow by doubling, but fallibly: a tile of more fragments than
            // memory holds is reported, not an abort.
            let more = self.kept.capacity().max(1024);
            if self.out_of_memory || self.kept.try_reserve_exact(more).is_err() {
                self.out_of_memory = true;
                return;
            }
        }
        self.kept.push(Fragment {
            pixel: f.pixel,
            hair,
            depth: f.depth as f32,
            dalpha: f.dalpha as f32,
            color: [f.color.x as f32, f.color.y as f32, f.color.z as f32],
        });
    }
}

/// Groups fragments by pixel with a counting sort: linear, and stable, so
/// each group keeps generation order. Returns the group starts (`npix + 1`
/// of them) and the grouped fragments, or `None` without the memory.
fn group_by_pixel(kept: &[Fragment], npix: usize) -> Option<(Vec<usize>, Vec<Fragment>)> {
    let mut start = vec![0usize; npix + 1];
    for f in kept {
        start[f.pixel as usize + 1] += 1;
    }
    for i in 0..npix {
        start[i + 1] += start[i];
    }
    let mut grouped = Vec::new();
    grouped.try_reserve_exact(kept.len()).ok()?;
    grouped.extend_from_slice(kept);
    let mut next = start.clone();
    for f in kept {
        let slot = &mut next[f.pixel as usize];
        grouped[*slot] = *f;
        *slot += 1;
    }
    Some((start, grouped))
}
