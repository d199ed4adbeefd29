//! The camera's consumer of a tile pass: fragments kept by pixel,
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

use super::pixel_lists::{Arena, ChunkPool, PixelLists, Slot, BAND_PIXELS};

use super::tile_pass::FragmentSink;

/// A fragment kept for `hiding = "exact"`, with its outline where it has
/// one (most have: a segment's trapezoid), so that grouping a band by
/// pixel brings each pixel's outlines together with its fragments, in
/// the core's cache, where composited near to far they are read in an
/// order unrelated to the order they were made in. The rare rest (a
/// fragment of no outline or of several, or one partly behind a surface)
/// is told by an [`Extra`] (64 bytes an entry, where each field in it
/// would make 76).
#[derive(Clone, Copy)]
struct Kept {
    fragment: Fragment,
    /// The fragment's outline, when it has one.
    outline: Outline,
    /// Its [`Extra`], or `u32::MAX`: one outline, `outline`, and in front
    /// of the whole pixel's opaque sub-samples.
    extra: u32,
}

/// What a [`Kept`] fragment of other than one outline, or partly behind
/// a surface, keeps apart: its outlines in the tile's arena (two or more),
/// and where among the tile's `InFront` masks the sub-samples of its pixel
/// it is in front of are (`u32::MAX`: all of them).
#[derive(Clone, Copy)]
struct Extra {
    rest: Slot,
    count: u32,
    hidden: u32,
}

impl Kept {
    /// The fragment's outlines and the opaque sub-samples it is in front of.
    #[inline]
    fn shape<'a>(
        &'a self,
        extras: &[Extra],
        arena: &'a Arena<'_, Outline>,
        hidden: &'a [InFront],
    ) -> (&'a [Outline], &'a InFront) {
        let Some(e) = extras.get(self.extra as usize) else {
            return (std::slice::from_ref(&self.outline), &InFront::ALL);
        };
        let outlines = match e.count {
            0 => &[],
            1 => std::slice::from_ref(&self.outline),
            n => arena.get(e.rest, n as usize),
        };
        (outlines, hidden.get(e.hidden as usize).unwrap_or(&InFront::ALL))
    }
}

/// The chunks the tiles of one camera pass keep their fragments in, lent
/// from tile to tile ([`PixelLists`]).
#[derive(Default)]
pub struct TilePools {
    fragments: ChunkPool<(u32, Fragment)>,
    exact: ChunkPool<(u32, Kept)>,
    outlines: ChunkPool<Outline>,
}

/// Collects one tile's fragments; [`CameraComposite::finish`] composites.
pub struct CameraComposite<'z> {
    rect: PixelRect,
    hiding: Hiding,
    stand_in: Option<(StandIn, f64)>,
    /// The fragments by band of pixels, each pixel's in generation order
    /// (empty with `hiding = "exact"`, which keeps `kept_exact`).
    kept: PixelLists<'z, Fragment>,
    /// With `hiding = "exact"`: the fragments with their outlines, kept
    /// the same way.
    kept_exact: PixelLists<'z, Kept>,
    /// The sub-samples that partly hidden fragments are in front of.
    hidden: Vec<InFront>,
    /// With `hiding = "exact"`: what fragments of other than one outline,
    /// or partly hidden, keep apart.
    extras: Vec<Extra>,
    /// The opaque surfaces' depths, which exact hiding reads per fragment.
    zbuffer: Option<&'z ZBuffer>,
    /// With `hiding = "exact"`: the outlines of fragments of several.
    outlines: Arena<'z, Outline>,
    /// Whether any kept outline has an opacity below 1; in a tile with
    /// none, exact hiding need not look for one pixel by pixel.
    translucent: bool,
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
    /// many hairs (the `fragment` or `pooled` model's layer). The
    /// fragments are kept in chunks lent by `pools`, which the tiles of a
    /// pass share.
    pub fn new(rect: PixelRect, hiding: Hiding, stand_in: Option<(StandIn, f64)>, pools: &'z TilePools) -> Self {
        let npix = rect.width() * rect.height();
        let exact = hiding == Hiding::Exact;
        CameraComposite {
            rect,
            hiding,
            stand_in,
            kept: PixelLists::new(&pools.fragments, if exact { 0 } else { npix }),
            kept_exact: PixelLists::new(&pools.exact, if exact { npix } else { 0 }),
            hidden: Vec::new(),
            extras: Vec::new(),
            zbuffer: None,
            outlines: Arena::new(&pools.outlines),
            translucent: false,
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
            kept_exact,
            hidden,
            extras,
            outlines,
            translucent,
            out_of_memory,
            first_particle,
            zbuffer: _,
        } = self;
        let fragments = kept.len() + kept_exact.len();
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
        let mut overlap = Overlap::default();
        let mut far_to_near_order = FarToNear::default();
        let mut near_to_far: Vec<Fragment> = Vec::new();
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
        // A band of pixels at a time, its fragments grouped by pixel.
        let (mut band, mut band_exact): (Vec<Fragment>, Vec<Kept>) = (Vec::new(), Vec::new());
        let mut starts = Vec::new();
        for i in 0..npix {
            let j = i % BAND_PIXELS;
            if j == 0 {
                let b = i / BAND_PIXELS;
                let grouped = if exact {
                    kept_exact.group_band(b, &mut band_exact, &mut starts)
                } else {
                    kept.group_band(b, &mut band, &mut starts)
                };
                if !grouped {
                    return Err(too_many());
                }
            }
            let (a, z) = (starts[j], starts[j + 1]);
            if a == z {
                continue;
            }
            let scratch = (&mut by_depth, &mut far_to_near);
            match hiding {
                Hiding::Exact => {
                    // Far to near as `depth` orders them (the `fragment`
                    // layer and the measurements use that order); the
                    // exact overlap runs the other way, near to far.
                    let items = &band_exact[a..z];
                    let order = far_to_near_order.order_of(items, |k| &k.fragment);
                    near_to_far.clear();
                    near_to_far.extend(order.iter().rev().map(|&k| items[k as usize].fragment));
                    out.pixels[i] = overlap.composite_exact(&near_to_far, translucent, |k| {
                        items[order[order.len() - 1 - k] as usize].shape(&extras, &outlines, &hidden)
                    });
                    measure(
                        &mut out,
                        i,
                        near_to_far.iter().rev(),
                        hiding,
                        (stand_in, first_particle),
                        scratch,
                    );
                }
                Hiding::Depth => {
                    // Read in order where they lie, not copied into it.
                    let pixel = &band[a..z];
                    let order = far_to_near_order.order(pixel);
                    let group = order.iter().map(|&k| &pixel[k as usize]);
                    out.pixels[i] = composite_ordered(group.clone());
                    measure(&mut out, i, group, hiding, (stand_in, first_particle), scratch);
                }
                Hiding::Unordered => {
                    let pixel = &mut band[a..z];
                    out.pixels[i] = composite_pixel(pixel, hiding);
                    measure(&mut out, i, pixel.iter(), hiding, (stand_in, first_particle), scratch);
                }
            }
        }
        Ok(out)
    }
}

/// What a composited pixel `i` adds beside its hair layer, from its
/// fragments `group` in compositing order: its pixel of the `fragment` or
/// `pooled` layer when `stand_in` asks for it, the δα of its hair and
/// particle fragments (from global number `first_particle` on), and the
/// same-pixel pairs of the independence checks (δα far to near; `scratch`
/// holds them, and their depths in `unordered` mode).
fn measure<'f>(
    out: &mut TileOutput,
    i: usize,
    group: impl Iterator<Item = &'f Fragment> + Clone,
    hiding: Hiding,
    (stand_in, first_particle): (Option<(StandIn, f64)>, u32),
    (by_depth, far_to_near): (&mut Vec<(f32, f64)>, &mut Vec<f64>),
) {
    if let (Some((kind, rf)), Some(e)) = (stand_in, out.extrapolated.as_mut()) {
        let (pixel, excess) = composite_extrapolated(group.clone(), rf, kind);
        e[i] = pixel;
        if let Some(x) = out.excess.get_mut(i) {
            *x = excess as f32;
        }
    }
    for f in group.clone() {
        if f.hair < first_particle {
            out.dalpha.add_f32(f.dalpha);
        } else {
            out.particle_dalpha.add_f32(f.dalpha);
        }
    }
    // The independence checks want δα in depth order, far first: the
    // group's order but in `unordered` mode.
    far_to_near.clear();
    if hiding == Hiding::Unordered {
        by_depth.clear();
        by_depth.extend(group.map(|f| (f.depth, f.dalpha as f64)));
        by_depth.sort_by(|a, b| b.0.total_cmp(&a.0));
        far_to_near.extend(by_depth.iter().map(|p| p.1));
    } else {
        far_to_near.extend(group.map(|f| f.dalpha as f64));
    }
    out.pairs.add_pixel(far_to_near);
}

impl FragmentSink for CameraComposite<'_> {
    fn wants_outlines(&self) -> bool {
        self.hiding == Hiding::Exact
    }

    #[inline]
    fn fragment(&mut self, hair: u32, f: &HairFragment, outline: &[Outline]) {
        if self.out_of_memory {
            return;
        }
        let kept = Fragment {
            hair,
            depth: f.depth as f32,
            dalpha: f.dalpha as f32,
            color: [f.color.x as f32, f.color.y as f32, f.color.z as f32],
        };
        if self.hiding != Hiding::Exact {
            if !self.kept.push(f.pixel as usize, kept) {
                self.out_of_memory = true;
            }
            return;
        }
        let (first, rest) = match outline {
            [o] => (*o, Slot::default()),
            _ => {
                let Some(at) = self.outlines.alloc(outline.len(), Outline::NONE) else {
                    self.out_of_memory = true;
                    return;
                };
                self.outlines.get_mut(at, outline.len()).copy_from_slice(outline);
                (Outline::NONE, at)
            }
        };
        self.translucent |= outline.iter().any(|o| o.opacity < 1.0);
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
        let mut extra = u32::MAX;
        if outline.len() != 1 || h != u32::MAX {
            if self.extras.try_reserve(1).is_err() {
                self.out_of_memory = true;
                return;
            }
            extra = self.extras.len() as u32;
            self.extras.push(Extra {
                rest,
                count: outline.len() as u32,
                hidden: h,
            });
        }
        let item = Kept {
            fragment: kept,
            outline: first,
            extra,
        };
        if !self.kept_exact.push(f.pixel as usize, item) {
            self.out_of_memory = true;
        }
    }
}
