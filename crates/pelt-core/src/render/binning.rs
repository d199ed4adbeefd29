//! Binning: which hairs touch which tiles of a view.
//!
//! Every hair is projected once (grown, or taken from the render's
//! [`StrandCache`]); only `(tile, hair)` pairs its screen bounds touch are
//! kept, so memory grows with the hair count and not with the fragment
//! count. Tiles then take their hairs from the cache again, or grow them.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use super::seam_colours::{several_tiles, shaded_once, SeamChunk, SeamColours};
use super::strand_cache::StrandCache;
use super::view::View;
use crate::shade::{place_unshaded, project_strand, shade_particle, Adjust, Lighting};
use crate::strand::{Contrast, ShadedVertex, Strand};
use crate::world::World;

/// Global numbering of the unresolved objects: hair sources in order, then
/// particle sources, each object by its index. Global numbers are the
/// generation order of `hiding = "unordered"`.
#[derive(Clone, Debug)]
pub struct HairIndex {
    starts: Vec<u64>,
}

impl HairIndex {
    /// Numbers `counts[g]` hairs for each source g.
    pub fn new(counts: &[u64]) -> Self {
        let mut starts = vec![0];
        for c in counts {
            starts.push(starts.last().unwrap() + c);
        }
        HairIndex { starts }
    }

    /// All hairs.
    pub fn total(&self) -> u64 {
        *self.starts.last().unwrap()
    }

    /// Hairs of source `g`.
    pub fn count(&self, g: usize) -> u64 {
        self.starts[g + 1] - self.starts[g]
    }

    /// The global number of source `g`'s first hair (or of the end, for
    /// `g` = the number of sources).
    pub fn start(&self, g: usize) -> u64 {
        self.starts[g]
    }

    /// (source, hair within source) of global hair `h`.
    pub fn locate(&self, h: u64) -> (usize, u64) {
        let g = self.starts.partition_point(|&s| s <= h) - 1;
        (g, h - self.starts[g])
    }
}

/// The hairs of each tile, in increasing order.
#[derive(Clone, Debug, Default)]
pub struct Bins {
    /// Hair numbers per tile. u32 is enough: the core refuses more than
    /// [`crate::limits::MAX_HAIRS`] hairs before it bins.
    pub per_tile: Vec<Vec<u32>>,
    /// Number of `(tile, hair)` pairs.
    pub pairs: u64,
}

/// Hairs are projected in chunks of this many, in parallel (the seams'
/// chunks).
const CHUNK: u64 = super::seam_colours::CHUNK;

/// What binning finds a lit camera view's seam vertices with.
#[derive(Clone, Copy)]
pub struct Seams<'a> {
    /// The lights that shade the view.
    pub lighting: &'a Lighting,
    /// Bytes of cells it may keep.
    pub capacity: u64,
}

/// Bins every hair of `index` into the tiles of `view`, each as wide as
/// `adjust` (its source's geometric compensation, which the tile pass
/// applies) makes it: a hair widened toward a tile it did not reach must
/// be drawn there too. With `seams`, the vertices more than one tile
/// draws get a cell for their radiance. `progress` is called with the
/// number of hairs binned, chunk by chunk. Chunks not yet started when
/// `cancel` turns true are skipped (the caller then reports the render
/// interrupted).
#[allow(clippy::too_many_arguments)]
pub fn bin(
    world: &World,
    view: &View,
    index: &HairIndex,
    strands: &StrandCache,
    adjust: &[Adjust],
    seams: Option<Seams>,
    progress: &(dyn Fn(u64) + Sync),
    cancel: Option<&std::sync::atomic::AtomicBool>,
) -> (Bins, SeamColours) {
    let total = index.total();
    debug_assert!(total <= crate::limits::MAX_HAIRS);
    let count = total.div_ceil(CHUNK);
    // Each chunk gets an equal share of the cells, whatever thread bins it.
    let share = seams.map_or(0, |s| s.capacity / count.max(1));
    let chunks: Vec<(Vec<(u32, u32)>, SeamChunk)> = (0..count)
        .into_par_iter()
        .map(|c| {
            if super::cancelled(cancel) {
                return (Vec::new(), SeamChunk::default());
            }
            let (lo, hi) = (c * CHUNK, ((c + 1) * CHUNK).min(total));
            let binned = bin_chunk(world, view, index, (strands, adjust), (seams, share), lo..hi);
            progress(hi - lo);
            binned
        })
        .collect();
    let mut bins = Bins {
        per_tile: vec![Vec::new(); view.grid.len()],
        pairs: 0,
    };
    let mut kept = Vec::with_capacity(chunks.len());
    for (pairs, chunk) in chunks {
        for &(t, hair) in &pairs {
            bins.per_tile[t as usize].push(hair);
        }
        bins.pairs += pairs.len() as u64;
        kept.push(chunk);
    }
    (bins, SeamColours::from_chunks(kept))
}

/// `(tile, hair)` pairs of the hairs in `hairs`, and their seam vertices.
fn bin_chunk(
    world: &World,
    view: &View,
    index: &HairIndex,
    (strands, adjust): (&StrandCache, &[Adjust]),
    (seams, share): (Option<Seams>, u64),
    hairs: std::ops::Range<u64>,
) -> (Vec<(u32, u32)>, SeamChunk) {
    let mut strand = Strand::default();
    let mut verts = Vec::new();
    let mut pairs = Vec::new();
    let grid = &view.grid;
    let mut kept = SeamChunk::with_capacity((hairs.end - hairs.start) as usize, share);
    let mut keys = Vec::new();
    for hair in hairs {
        let (g, k) = index.locate(hair);
        let bounds = match world.hairs.get(g) {
            Some(source) => {
                let s = strands.strand(world, (hair, g, k), Contrast::NONE, &mut strand);
                project_strand(s, view.camera, source.profile(), &mut verts);
                let adjust = adjust.get(g).unwrap_or(&Adjust::NONE);
                adjust.apply(&mut verts);
                let bounds = screen_bounds(&verts);
                if let Some(seams) = seams.filter(|s| shaded_once(s.lighting, source.shading())) {
                    // A hair drawn in several tiles is placed as they place
                    // it (over the whole raster), to find the vertices they
                    // share.
                    let several = bounds
                        .and_then(|(lo, hi)| grid.touched(lo, hi))
                        .is_some_and(several_tiles);
                    // The strand already in hand: its brightness, which
                    // the tiles narrow, changes no point of it (under
                    // lights every segment gets its points between).
                    let placed = several.then(|| {
                        let rate = world.settings.shading_rate;
                        place_unshaded(
                            s,
                            view.camera,
                            seams.lighting,
                            source.profile(),
                            rate,
                            grid.full(),
                            &mut verts,
                            &mut keys,
                        );
                        adjust.apply(&mut verts);
                        (&verts[..], &keys[..])
                    });
                    kept.add(placed, grid);
                }
                bounds
            }
            None => {
                let source = &world.particles[g - world.hairs.len()];
                let p = source.particle(&world.surfaces, k);
                shade_particle(&p, view.camera, None, DVec3::ZERO).map(|s| {
                    let r = DVec2::splat(s.radius + 1e-6);
                    let close = s.open + s.motion;
                    (s.open.min(close) - r, s.open.max(close) + r)
                })
            }
        };
        let Some((lo, hi)) = bounds else {
            continue;
        };
        let Some(([tx0, tx1], [ty0, ty1])) = grid.touched(lo, hi) else {
            continue;
        };
        for ty in ty0..=ty1 {
            for tx in tx0..=tx1 {
                pairs.push(((ty * grid.tiles_x + tx) as u32, hair as u32));
            }
        }
    }
    (pairs, kept)
}

/// Raster bounds of a projected strand, padded by its half width.
pub fn screen_bounds(verts: &[ShadedVertex]) -> Option<(DVec2, DVec2)> {
    if verts.len() < 2 {
        return None;
    }
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    // Run breaks (near-plane clipping) have no position.
    for v in verts.iter().filter(|v| v.xy.is_finite()) {
        let r = DVec2::splat(0.5 * (v.width + v.motion.length()) + 1e-6);
        lo = lo.min(v.xy - r);
        hi = hi.max(v.xy + r);
    }
    (lo.is_finite() && hi.is_finite()).then_some((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hair_index_locates_across_sources() {
        let ix = HairIndex::new(&[3, 0, 5]);
        assert_eq!(ix.total(), 8);
        assert_eq!(ix.locate(0), (0, 0));
        assert_eq!(ix.locate(2), (0, 2));
        assert_eq!(ix.locate(3), (2, 0));
        assert_eq!(ix.locate(7), (2, 4));
        assert_eq!((ix.count(0), ix.count(1), ix.count(2)), (3, 0, 5));
    }
}
