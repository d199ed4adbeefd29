//! The strand cache: hairs grown once, for every view that reads them.
//!
//! Growing a hair (a surface point from the area CDF, the NURBS frame,
//! combing, gravity, curl) costs about as much as rasterizing it in one
//! tile of a light's map. Without a cache each view grows every hair once
//! to bin it and once more for each tile it touches: some five times a
//! hair for two shadowed lights, and three for the camera alone (the
//! demo's hairs touch 1.9 tiles each). The cache grows the first hairs
//! that fit its capacity once, in parallel, and lends them out; the rest
//! are grown as before. It keeps a hair's points and the [`Look`] its
//! widths and colours are made from (24 bytes a vertex, where the whole
//! strand takes 56), so a cached strand is the grown one, bit for bit, and
//! the output does not depend on the cache or its size. The camera's pass
//! keeps only the procedural hairs ([`StrandCache::keep_first`]): a strand
//! file's hair is placed from points already in memory, as fast as the
//! cache would be read (see `render::render`).

use std::sync::atomic::AtomicBool;

use glam::DVec3;
use rayon::prelude::*;

use super::binning::HairIndex;
use crate::strand::{Contrast, Look, Strand, StrandView};
use crate::world::World;

/// Hairs are grown in chunks of this many, in parallel.
const CHUNK: u64 = 4096;

/// Bytes one cached vertex takes: its position.
pub const BYTES_PER_VERTEX: u64 = 3 * 8;

/// Bytes one cached hair takes beside its vertices: where they start, and
/// its look.
const BYTES_PER_HAIR: u64 = 4 + 16;

/// At most this many bytes of strands are cached: 256 MiB, about 600,000
/// hairs of 9 vertices. Beyond it hairs are grown as needed.
pub const MAX_CAPACITY: u64 = 256 << 20;

/// Grown strands of the hairs `0..cached` (global numbers).
#[derive(Default)]
pub struct StrandCache {
    chunks: Vec<Chunk>,
}

/// The strands of `CHUNK` consecutive hairs, one after another.
#[derive(Default)]
struct Chunk {
    /// Hair i of the chunk owns points `starts[i]..starts[i + 1]`.
    starts: Vec<u32>,
    points: Vec<DVec3>,
    looks: Vec<Look>,
}

impl Chunk {
    fn bytes(&self) -> u64 {
        self.points.len() as u64 * BYTES_PER_VERTEX + self.starts.len() as u64 * BYTES_PER_HAIR
    }
}

impl StrandCache {
    /// No hair cached: every one is grown when asked for.
    pub fn none() -> Self {
        StrandCache::default()
    }

    /// Grows the hairs `0..hairs` of `index` (hair sources only; particles
    /// are not strands) in order until `capacity` bytes are used, or until
    /// `cancel` turns true (checked between batches of chunks: what is
    /// grown by then is kept, a prefix like any other).
    pub fn build(world: &World, index: &HairIndex, hairs: u64, capacity: u64, cancel: Option<&AtomicBool>) -> Self {
        let hairs = hairs.min(index.start(world.hairs.len()));
        let chunks = hairs.div_ceil(CHUNK);
        // Chunks a batch at a time, so that growing stops near the capacity.
        let batch = (2 * rayon::current_num_threads()).max(1) as u64;
        let mut cache = StrandCache::default();
        let mut bytes = 0;
        let mut next = 0;
        while next < chunks && bytes < capacity && !super::cancelled(cancel) {
            let end = (next + batch).min(chunks);
            // Each chunk of the batch gets an equal share of what is left.
            let share = (capacity - bytes) / (end - next);
            let grown: Vec<Chunk> = (next..end)
                .into_par_iter()
                .map(|c| grow_chunk(world, index, c * CHUNK..((c + 1) * CHUNK).min(hairs), share))
                .collect();
            for chunk in grown {
                let whole = chunk.starts.len() as u64 > CHUNK;
                bytes += chunk.bytes();
                cache.chunks.push(chunk);
                // A chunk cut short ends the cache: chunk c must hold hairs
                // from c·CHUNK on.
                if !whole {
                    return cache;
                }
            }
            next = end;
        }
        cache
    }

    /// Keeps the hairs `0..hairs` and frees the rest.
    pub fn keep_first(&mut self, hairs: u64) {
        let whole = (hairs / CHUNK) as usize;
        self.chunks.truncate(whole + 1);
        if let Some(last) = self.chunks.get_mut(whole) {
            let kept = (hairs % CHUNK) as usize;
            if kept == 0 {
                self.chunks.truncate(whole);
            } else if last.looks.len() > kept {
                last.starts.truncate(kept + 1);
                last.looks.truncate(kept);
                last.points.truncate(last.starts[kept] as usize);
                last.points.shrink_to_fit();
            }
        }
    }

    /// Bytes held.
    pub fn bytes(&self) -> u64 {
        self.chunks.iter().map(Chunk::bytes).sum()
    }

    /// Hairs held: global numbers `0..cached()`.
    pub fn cached(&self) -> u64 {
        self.chunks
            .iter()
            .map(|c| c.starts.len().saturating_sub(1) as u64)
            .sum()
    }

    /// Whether hair `hair` (global number) is cached.
    pub fn holds(&self, hair: u64) -> bool {
        hair < self.cached()
    }

    /// Hair `hair` (global number; source `g`, index `k` in it): the
    /// cached points dressed into `scratch`, or the hair grown there now,
    /// its brightness variation narrowed by `contrast`.
    pub fn strand<'a>(
        &'a self,
        world: &World,
        (hair, g, k): (u64, usize, u64),
        contrast: Contrast,
        scratch: &'a mut Strand,
    ) -> StrandView<'a> {
        let narrowed = |look: Look| Look {
            factor: contrast.narrow(look.factor),
            ..look
        };
        let cached = self.chunks.get((hair / CHUNK) as usize).and_then(|c| {
            let i = (hair % CHUNK) as usize;
            let (a, b) = (*c.starts.get(i)? as usize, *c.starts.get(i + 1)? as usize);
            Some((&c.points[a..b], c.looks[i]))
        });
        match cached {
            Some((points, look)) => {
                world.hairs[g].dress(narrowed(look), points.len(), scratch);
                StrandView {
                    points,
                    ..scratch.view()
                }
            }
            None => {
                // Grown as `HairSource::grow` grows it, its look narrowed
                // between the shape and the dressing.
                let source = &world.hairs[g];
                let look = source.grow_shape(&world.surfaces, k, scratch);
                source.dress(narrowed(look), scratch.points.len(), scratch);
                scratch.view()
            }
        }
    }
}

/// The strands of `hairs`, as many of them as fit in `capacity` bytes.
fn grow_chunk(world: &World, index: &HairIndex, hairs: std::ops::Range<u64>, capacity: u64) -> Chunk {
    let mut chunk = Chunk {
        starts: vec![0],
        ..Chunk::default()
    };
    let mut strand = Strand::default();
    for hair in hairs {
        let (g, k) = index.locate(hair);
        let look = world.hairs[g].grow_shape(&world.surfaces, k, &mut strand);
        if chunk.bytes() + strand.points.len() as u64 * BYTES_PER_VERTEX + BYTES_PER_HAIR > capacity {
            break;
        }
        chunk.points.extend_from_slice(&strand.points);
        chunk.looks.push(look);
        chunk.starts.push(chunk.points.len() as u32);
    }
    chunk
}
