//! The camera's consumer of a tile pass: fragments grouped by pixel,
//! ordered, and composited into the hair layer with the paper's recurrence.
//!
//! It also takes the measurements the analysis needs (δα of every visible
//! fragment, same-pixel pairs in depth order) and, for the `fragment`
//! renormalization model, composites each pixel a second time with every
//! fragment standing for RF hairs.

use crate::composite::HairPixel;
use crate::coverage::{HairFragment, Outline, PixelRect};
use crate::hide::{composite_extrapolated, composite_ordered, composite_pixel, FarToNear, Fragment, Hiding, StandIn};
use crate::limits::LimitError;
use crate::measure::{DalphaAccumulator, PairAccumulator};
use crate::overlap::Overlap;
use crate::zbuffer::{InFront, ZBuffer};

use super::tile_pass::FragmentSink;

/// Collects one tile's fragments; [`CameraComposite::finish`] composites.
pub struct CameraComposite<'z> {
    rect: PixelRect,
    hiding: Hiding,
    stand_in: Option<(StandIn, f64)>,
    kept: Vec<Fragment>,
    /// With `hiding = "exact"`: each kept fragment's outlines, as a range
    /// of `outlines`, and where in `hidden` the sub-samples of its pixel
    /// it is in front of are (`u32::MAX`: all of them).
    spans: Vec<([u32; 2], u32)>,
    /// The sub-samples that partly hidden fragments are in front of.
    hidden: Vec<InFront>,
    /// The opaque surfaces' depths, which exact hiding reads per fragment.
    zbuffer: Option<&'z ZBuffer>,
    outlines: Vec<Outline>,
    /// Set when memory for the fragments ran out: the tile then fails
    /// with an error instead of aborting the process.
    out_of_memory: bool,
    /// Global numbers from this one on are particles, measured apart.
    first_particle: u32,
}

/// One composited tile.
pub struct TileOutput {
    /// The tile's pixels.
    pub rect: PixelRect,
    /// Its hair layer, row-major within `rect`.
    pub pixels: Vec<HairPixel>,
    /// The same, renormalized per fragment (the `fragment` or `pooled`
    /// model's layer), when asked.
    pub extrapolated: Option<Vec<HairPixel>>,
    /// Per pixel, the stand-in coverage its fragments had beyond 1
    /// ([`StandIn::excess`]), with the `pooled` model's layer.
    pub excess: Vec<f32>,
    /// δα of its visible hair fragments.
    pub dalpha: DalphaAccumulator,
    /// δα of its visible particle fragments.
    pub particle_dalpha: DalphaAccumulator,
    /// Its same-pixel pair sums.
    pub pairs: PairAccumulator,
}

impl<'z> CameraComposite<'z> {
    /// A consumer for tile `rect`, ordering by `hiding`; `stand_in` asks for
    /// the pixels composited again with each fragment standing for that
    /// many hairs (the `fragment` or `pooled` model's layer).
    pub fn new(rect: PixelRect, hiding: Hiding, stand_in: Option<(StandIn, f64)>) -> Self {
        CameraComposite {
            rect,
            hiding,
            stand_in,
            kept: Vec::new(),
            spans: Vec::new(),
            hidden: Vec::new(),
            zbuffer: None,
            outlines: Vec::new(),
            out_of_memory: false,
            first_particle: u32::MAX,
        }
    }

    /// Measures the fragments of global numbers `first` and above as
    /// particles'.
    pub fn with_particles_from(mut self, first: u32) -> Self {
        self.first_particle = first;
        self
    }

    /// The opaque surfaces the fragments were hidden by: exact hiding
    /// measures a fragment's overlap only over the sub-samples of its pixel
    /// where it is in front of them.
    pub fn with_zbuffer(mut self, zbuffer: &'z ZBuffer) -> Self {
        self.zbuffer = Some(zbuffer);
        self
    }

    /// Composites every pixel of the tile; fails, rather than aborting,
    /// when its fragments do not fit in memory.
    pub fn finish(self) -> Result<TileOutput, LimitError> {
        let CameraComposite {
            rect,
            hiding,
            stand_in,
            kept,
            spans,
            hidden,
            outlines,
            out_of_memory,
            first_particle,
            zbuffer: _,
        } = self;
        let fragments = kept.len() as u64;
        let too_many = || LimitError::TileFragments {
            x: rect.x0 as u32,
            y: rect.y0 as u32,
            fragments,
        };
        if out_of_memory {
            return Err(too_many());
        }
        let npix = rect.width() * rect.height();
        let exact = hiding == Hiding::Exact;
        let spans = if exact {
            match group_by_pixel(&spans, |i| kept[i].pixel, npix) {
                Some((_, s)) => s,
                None => return Err(too_many()),
            }
        } else {
            Vec::new()
        };
        let Some((start, mut grouped)) = group_by_pixel(&kept, |i| kept[i].pixel, npix) else {
            return Err(too_many());
        };
        drop(kept);
        let mut overlap = Overlap::default();
        let mut far_to_near_order = FarToNear::default();
        let mut near_to_far: Vec<Fragment> = Vec::new();
        let mut near_spans: Vec<([u32; 2], u32)> = Vec::new();
        let mut out = TileOutput {
            rect,
            pixels: vec![HairPixel::default(); npix],
            extrapolated: stand_in.map(|_| vec![HairPixel::default(); npix]),
            excess: match stand_in {
                Some((StandIn::Expected, _)) => vec![0.0; npix],
                _ => Vec::new(),
            },
            dalpha: DalphaAccumulator::default(),
            particle_dalpha: DalphaAccumulator::default(),
            pairs: PairAccumulator::default(),
        };
        let mut by_depth: Vec<(f32, f64)> = Vec::new();
        let mut far_to_near: Vec<f64> = Vec::new();
        for i in 0..npix {
            let group = &mut grouped[start[i]..start[i + 1]];
            if group.is_empty() {
                continue;
            }
            if exact {
                // Far to near as `depth` orders them (the `fragment` layer
                // and the measurements use that order); the exact overlap
                // runs the other way, near to far.
                near_to_far.clear();
                near_spans.clear();
                for &k in far_to_near_order.order(group).iter().rev() {
                    near_to_far.push(group[k as usize]);
                    near_spans.push(spans[start[i] + k as usize]);
                }
                out.pixels[i] = overlap.composite_exact(&near_to_far, |k| {
                    let ([a, b], h) = near_spans[k];
                    (
                        &outlines[a as usize..b as usize],
                        hidden.get(h as usize).unwrap_or(&InFront::ALL),
                    )
                });
                group.copy_from_slice(&near_to_far);
                group.reverse();
            } else if hiding == Hiding::Depth {
                far_to_near_order.sort(group);
                out.pixels[i] = composite_ordered(group);
            } else {
                out.pixels[i] = composite_pixel(group, hiding);
            }
            if let (Some((kind, rf)), Some(e)) = (stand_in, out.extrapolated.as_mut()) {
                let (pixel, excess) = composite_extrapolated(group.iter(), rf, kind);
                e[i] = pixel;
                if let Some(x) = out.excess.get_mut(i) {
                    *x = excess as f32;
                }
            }
            for f in group.iter() {
                if f.hair < first_particle {
                    out.dalpha.add_f32(f.dalpha);
                } else {
                    out.particle_dalpha.add_f32(f.dalpha);
                }
            }
            // The independence checks want δα in depth order, far first:
            // the group's order but in `unordered` mode.
            far_to_near.clear();
            if hiding == Hiding::Unordered {
                by_depth.clear();
                by_depth.extend(group.iter().map(|f| (f.depth, f.dalpha as f64)));
                by_depth.sort_by(|a, b| b.0.total_cmp(&a.0));
                far_to_near.extend(by_depth.iter().map(|p| p.1));
            } else {
                far_to_near.extend(group.iter().map(|f| f.dalpha as f64));
            }
            out.pairs.add_pixel(&far_to_near);
        }
        Ok(out)
    }
}

impl FragmentSink for CameraComposite<'_> {
    fn wants_outlines(&self) -> bool {
        self.hiding == Hiding::Exact
    }

    #[inline]
    fn fragment(&mut self, hair: u32, f: &HairFragment, outline: &[Outline]) {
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
        if self.hiding == Hiding::Exact {
            let a = self.outlines.len() as u32;
            if self.spans.try_reserve(1).is_err() || self.outlines.try_reserve(outline.len()).is_err() {
                self.out_of_memory = true;
                return;
            }
            self.outlines.extend_from_slice(outline);
            let mut h = u32::MAX;
            if let (Some(z), true) = (self.zbuffer, f.in_front < 1.0) {
                let (x, y) = self.rect.position(f.pixel);
                if self.hidden.try_reserve(1).is_err() {
                    self.out_of_memory = true;
                    return;
                }
                h = self.hidden.len() as u32;
                self.hidden.push(z.in_front(x, y, f.depth));
            }
            self.spans.push(([a, self.outlines.len() as u32], h));
        }
    }
}

/// Groups items by pixel (`pixel(i)` is item i's) with a counting sort:
/// linear, and stable, so each group keeps generation order. Returns the
/// group starts (`npix + 1` of them) and the grouped items, or `None`
/// without the memory.
///
/// Each item is read once, in order, and written to its group's next
/// place: a pass over `kept` and one write stream a pixel, whose open
/// cache lines (a tile's pixels' worth) stay in cache. Gathering instead,
/// each place reading the item it holds, reads `kept` at random, which
/// misses the cache on every item once a tile's fragments outgrow it (a
/// 64² tile of 200 hairs a pixel holds 23 MB).
fn group_by_pixel<T: Copy>(kept: &[T], pixel: impl Fn(usize) -> u32, npix: usize) -> Option<(Vec<usize>, Vec<T>)> {
    let mut start = vec![0usize; npix + 1];
    for i in 0..kept.len() {
        start[pixel(i) as usize + 1] += 1;
    }
    for i in 0..npix {
        start[i + 1] += start[i];
    }
    let mut grouped = Vec::new();
    grouped.try_reserve_exact(kept.len()).ok()?;
    if let Some(&first) = kept.first() {
        // Every place is written below; this only makes them.
        grouped.resize(kept.len(), first);
    }
    let mut next = start.clone();
    for (i, &item) in kept.iter().enumerate() {
        let slot = &mut next[pixel(i) as usize];
        grouped[*slot] = item;
        *slot += 1;
    }
    Some((start, grouped))
}

#[cfg(test)]
mod tests {
    use super::group_by_pixel;

    #[test]
    fn grouping_is_a_stable_sort_by_pixel() {
        // (pixel, generation order) pairs, pixels scattered and repeated,
        // some pixels left empty.
        let items: Vec<(u32, u32)> = (0..5000u32).map(|i| ((i * 7919 + i / 3) % 613, i)).collect();
        let (start, grouped) = group_by_pixel(&items, |i| items[i].0, 640).unwrap();
        let mut sorted = items.clone();
        sorted.sort_by_key(|&(p, _)| p); // stable: generation order kept within a pixel
        assert_eq!(grouped, sorted);
        assert_eq!(start.len(), 641);
        for p in 0..640 {
            assert!(grouped[start[p]..start[p + 1]].iter().all(|&(q, _)| q == p as u32));
        }
        assert_eq!(start[640], items.len());
        let (start, grouped) = group_by_pixel::<(u32, u32)>(&[], |_| 0, 4).unwrap();
        assert_eq!((start, grouped), (vec![0; 5], vec![]));
    }
}
