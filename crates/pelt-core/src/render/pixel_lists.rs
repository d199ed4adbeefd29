//! A tile's fragments kept per pixel as they arrive, in arrival order.
//!
//! The camera's consumer needs each pixel's fragments together, in the
//! order the tile pass made them. Pushing them all into one vector and
//! grouping by pixel at the end holds each fragment twice, copies it three
//! times (the vector's growth, the grouping's copy, its initialisation)
//! and touches tens of megabytes of fresh memory a tile, whose page faults
//! alone were a tenth of a dense render's time; the grouping's writes land
//! all over the tile's fragments. Writing each fragment straight into its
//! pixel's own chain of blocks instead has the same scattered writes, now
//! among the rasterizer's work, and measured slower.
//!
//! Here the tile's pixels are cut into bands of [`BAND_PIXELS`] (four
//! rows of a 64² tile), and each fragment, with its pixel, is appended to
//! its band's chain of blocks (64, 128, … 2048 items long) in a tile
//! arena: sixteen sequential write streams, which the hardware prefetches.
//! At the end each band's fragments are grouped by pixel with a counting
//! sort in a buffer the size of one band, near the core's cache (see
//! [`BAND_PIXELS`]); the counts are kept as the fragments come, so the
//! grouping reads them once, not twice.
//!
//! The arena ([`Arena`], which also keeps exact hiding's outlines) is made
//! of fixed-size chunks lent by a [`ChunkPool`] that the whole pass
//! shares: a finished tile gives its chunks back and the next tile reuses
//! them, already paged in. The pool holds no more than the tiles in flight
//! have held at once, so peak memory is what the fragments need, not a
//! worker's largest tile per worker.

use std::sync::Mutex;

/// Items a pool's chunk holds.
const CHUNK: usize = 1 << 15;
/// The largest block: a dense band's chain grows 2048 items at a time.
const MAX_BLOCK: u32 = 2048;

/// The size of the block a band holding `count` items starts next: 64,
/// 128, 256, … 2048, 2048, … (its chain then holds 64, 192, 448, …).
#[inline]
fn block_size(count: u32) -> u32 {
    (count + 64).min(MAX_BLOCK)
}

/// Chunks of `CHUNK` items, shared by the tiles of one pass.
pub struct ChunkPool<T> {
    free: Mutex<Vec<Vec<T>>>,
}

impl<T> Default for ChunkPool<T> {
    fn default() -> Self {
        ChunkPool {
            free: Mutex::new(Vec::new()),
        }
    }
}

impl<T: Copy> ChunkPool<T> {
    /// A chunk of at least `len` items: one given back, or a new one
    /// filled with `fill`; `None` without the memory.
    fn take(&self, len: usize, fill: T) -> Option<Vec<T>> {
        if len <= CHUNK {
            if let Some(c) = self.free.lock().unwrap_or_else(|e| e.into_inner()).pop() {
                return Some(c);
            }
        }
        let len = len.max(CHUNK);
        let mut c = Vec::new();
        c.try_reserve_exact(len).ok()?;
        c.resize(len, fill);
        Some(c)
    }

    /// Takes back `chunks`' chunks of the pool's size (an outsize one,
    /// made for one large allocation, is freed).
    fn give(&self, chunks: &mut Vec<Vec<T>>) {
        chunks.retain(|c| c.len() == CHUNK);
        self.free.lock().unwrap_or_else(|e| e.into_inner()).append(chunks);
    }
}

/// Where a run of items lies in an [`Arena`]: its chunk, and its first
/// item's place in it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Slot {
    chunk: u32,
    offset: u32,
}

/// A tile's bump allocator of runs of items, in chunks lent by a
/// [`ChunkPool`] and given back when it is dropped. A run never spans two
/// chunks, so it reads back as one slice.
pub struct Arena<'p, T: Copy> {
    pool: &'p ChunkPool<T>,
    chunks: Vec<Vec<T>>,
    /// The next free item of the last chunk.
    next: usize,
}

impl<'p, T: Copy> Arena<'p, T> {
    /// An empty arena drawing on `pool`.
    pub fn new(pool: &'p ChunkPool<T>) -> Self {
        Arena {
            pool,
            chunks: Vec::new(),
            next: 0,
        }
    }

    /// Room for `n` items in a row: where they go, or `None` without the
    /// memory. A new chunk's items are `fill` until written.
    #[inline]
    pub fn alloc(&mut self, n: usize, fill: T) -> Option<Slot> {
        match self.chunks.last() {
            Some(c) if self.next + n <= c.len() => {}
            _ => self.new_chunk(n, fill)?,
        }
        let slot = Slot {
            chunk: self.chunks.len() as u32 - 1,
            offset: self.next as u32,
        };
        self.next += n;
        Some(slot)
    }

    #[cold]
    #[inline(never)]
    fn new_chunk(&mut self, n: usize, fill: T) -> Option<()> {
        if self.chunks.len() >= u32::MAX as usize || self.chunks.try_reserve(1).is_err() {
            return None;
        }
        self.chunks.push(self.pool.take(n, fill)?);
        self.next = 0;
        Some(())
    }

    /// The `n` items from `slot` on.
    #[inline]
    pub fn get(&self, slot: Slot, n: usize) -> &[T] {
        let o = slot.offset as usize;
        &self.chunks[slot.chunk as usize][o..o + n]
    }

    /// The `n` items from `slot` on, to write.
    #[inline]
    pub fn get_mut(&mut self, slot: Slot, n: usize) -> &mut [T] {
        let o = slot.offset as usize;
        &mut self.chunks[slot.chunk as usize][o..o + n]
    }
}

impl<T: Copy> Drop for Arena<'_, T> {
    /// The chunks go back to the pool, for the next tile.
    fn drop(&mut self) {
        self.pool.give(&mut self.chunks);
    }
}

/// A band's chain: its item count, first and last block, and where in
/// the last its next item goes.
#[derive(Clone, Copy, Default)]
struct Chain {
    count: u32,
    head: u32,
    tail: u32,
    /// Free slots left in the last block.
    room: u32,
    /// The arena slot of the next item.
    slot: Slot,
}

/// A block of the arena: its first slot and the band's next block.
#[derive(Clone, Copy)]
struct Block {
    start: Slot,
    next: u32,
}

/// Pixels a band holds: four rows of a 64² tile. A band's fragments are
/// grouped by pixel in a buffer one band long: some 2.4 MB in a 64² tile
/// of 330 hairs a pixel, 5.7 MB with exact hiding's outlines, about a
/// core's L2 cache here and more. Bands of two rows, which fit it better,
/// took a dense render 6–10 % longer: twice the write streams, each with
/// its own chain of blocks, cost more than the better fit saves.
pub const BAND_PIXELS: usize = 256;

/// One tile's items by pixel, each pixel's in the order they were pushed.
pub struct PixelLists<'p, T: Copy> {
    pixels: usize,
    /// Each pixel's items: counted as they come, so that grouping a band
    /// knows where each pixel's go without a pass over them to count.
    counts: Vec<u32>,
    chains: Vec<Chain>,
    blocks: Vec<Block>,
    /// Each item with its pixel.
    arena: Arena<'p, (u32, T)>,
    len: u64,
}

impl<'p, T: Copy> PixelLists<'p, T> {
    /// Empty lists for `pixels` pixels, their blocks from `pool`'s chunks.
    pub fn new(pool: &'p ChunkPool<(u32, T)>, pixels: usize) -> Self {
        PixelLists {
            pixels,
            counts: vec![0; pixels],
            chains: vec![Chain::default(); pixels.div_ceil(BAND_PIXELS)],
            blocks: Vec::new(),
            arena: Arena::new(pool),
            len: 0,
        }
    }

    /// Items pushed so far.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether none were.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Bands of [`BAND_PIXELS`] pixels (the last may hold fewer).
    pub fn bands(&self) -> usize {
        self.chains.len()
    }

    /// Appends `item` to pixel `pixel`'s list; `false`, with nothing
    /// kept, when memory for it ran out.
    #[inline]
    pub fn push(&mut self, pixel: usize, item: T) -> bool {
        let band = pixel / BAND_PIXELS;
        if self.chains[band].room == 0 && !self.new_block(band, (pixel as u32, item)) {
            return false;
        }
        let c = &mut self.chains[band];
        let slot = c.slot;
        c.slot.offset += 1;
        c.room -= 1;
        c.count += 1;
        self.counts[pixel] += 1;
        self.arena.get_mut(slot, 1)[0] = (pixel as u32, item);
        self.len += 1;
        true
    }

    /// Starts band `band`'s next block; `false` without the memory.
    #[cold]
    #[inline(never)]
    fn new_block(&mut self, band: usize, fill: (u32, T)) -> bool {
        let size = block_size(self.chains[band].count);
        if self.blocks.len() >= u32::MAX as usize || self.blocks.try_reserve(1).is_err() {
            return false;
        }
        let Some(start) = self.arena.alloc(size as usize, fill) else {
            return false;
        };
        let b = self.blocks.len() as u32;
        self.blocks.push(Block { start, next: u32::MAX });
        let c = &mut self.chains[band];
        if c.count == 0 {
            c.head = b;
        } else {
            self.blocks[c.tail as usize].next = b;
        }
        c.tail = b;
        c.slot = start;
        c.room = size;
        true
    }

    /// Band `band`'s items grouped by pixel into `out`, each pixel's in
    /// push order, with `starts` (one more than the band's pixels): pixel
    /// `band × BAND_PIXELS + j` holds `out[starts[j]..starts[j + 1]]`.
    /// `false`, with `out` untouched, without the memory.
    pub fn group_band(&self, band: usize, out: &mut Vec<T>, starts: &mut Vec<usize>) -> bool {
        let first = band * BAND_PIXELS;
        let width = BAND_PIXELS.min(self.pixels - first);
        let chain = self.chains[band];
        starts.clear();
        starts.push(0);
        let mut sum = 0;
        starts.extend(self.counts[first..first + width].iter().map(|&c| {
            sum += c as usize;
            sum
        }));
        let n = chain.count as usize;
        if n == 0 {
            return true;
        }
        if out.len() < n {
            // Every place below `n` is written before it is read; this only
            // makes them (`out` keeps its length from band to band).
            let fill = self.arena.get(self.blocks[chain.head as usize].start, 1)[0].1;
            if out.try_reserve(n - out.len()).is_err() {
                return false;
            }
            out.resize(n, fill);
        }
        // Each pixel's next place, from its start.
        let mut next = [0usize; BAND_PIXELS];
        next[..width].copy_from_slice(&starts[..width]);
        self.each_block(chain, |items| {
            for &(p, item) in items {
                let slot = &mut next[p as usize - first];
                out[*slot] = item;
                *slot += 1;
            }
        });
        true
    }

    /// Calls `f` on each block's items of `chain`, in push order.
    fn each_block(&self, chain: Chain, mut f: impl FnMut(&[(u32, T)])) {
        let (mut b, mut seen) = (chain.head, 0u32);
        while seen < chain.count {
            let block = self.blocks[b as usize];
            let n = block_size(seen).min(chain.count - seen);
            f(self.arena.get(block.start, n as usize));
            seen += n;
            b = block.next;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_pixel_keeps_its_items_in_push_order() {
        // Pixels of very different counts (0 to thousands of items, past
        // several blocks and chunk boundaries), interleaved, over three
        // bands and a short fourth; a second tile reuses the first one's
        // chunks.
        let pool = ChunkPool::default();
        for round in 0..2u32 {
            let pixels = 3 * BAND_PIXELS + 37;
            let mut lists = PixelLists::new(&pool, pixels);
            assert_eq!(lists.bands(), 4);
            let mut expect = vec![Vec::new(); pixels];
            let mut rng = crate::rng::Rng::keyed(3, round as u64);
            let mut skipped = 0;
            for i in 0..60_000u32 {
                // Skewed: low pixels far denser than high ones.
                let p = ((rng.uniform().powi(3) * pixels as f64) as usize).min(pixels - 1);
                if p == 13 || (200..BAND_PIXELS * 2).contains(&p) {
                    skipped += 1;
                    continue; // a pixel, and most of a band, left empty
                }
                assert!(lists.push(p, (i, round)));
                expect[p].push((i, round));
            }
            assert_eq!(lists.len(), 60_000 - skipped);
            assert!(lists.arena.chunks.len() > 1, "the test crosses chunks");
            let (mut out, mut starts) = (Vec::new(), Vec::new());
            for band in 0..lists.bands() {
                assert!(lists.group_band(band, &mut out, &mut starts));
                let first = band * BAND_PIXELS;
                assert_eq!(starts.len(), BAND_PIXELS.min(pixels - first) + 1);
                for j in 0..starts.len() - 1 {
                    assert_eq!(
                        &out[starts[j]..starts[j + 1]],
                        &expect[first + j][..],
                        "pixel {}",
                        first + j
                    );
                }
            }
        }
        // Both tiles drew on the same chunks: the second made none.
        let free = pool.free.lock().unwrap().len();
        assert!((2..=4).contains(&free), "{free}");
    }

    #[test]
    fn an_arena_run_is_contiguous_and_an_outsize_one_gets_its_own_chunk() {
        let pool = ChunkPool::default();
        {
            let mut arena = Arena::new(&pool);
            // Runs that do not fit what is left of a chunk start the next.
            let a = arena.alloc(CHUNK - 3, 0u16).unwrap();
            let b = arena.alloc(5, 0).unwrap();
            assert_eq!((a.chunk, a.offset, b.chunk, b.offset), (0, 0, 1, 0));
            // Longer than a chunk: a chunk of its own, written and read
            // back whole.
            let big = arena.alloc(CHUNK + 10, 0).unwrap();
            assert_eq!((big.chunk, big.offset), (2, 0));
            for (i, x) in arena.get_mut(big, CHUNK + 10).iter_mut().enumerate() {
                *x = i as u16;
            }
            arena.get_mut(b, 5).copy_from_slice(&[7, 8, 9, 10, 11]);
            let after = arena.alloc(1, 0).unwrap();
            assert_eq!((after.chunk, after.offset), (3, 0));
            assert_eq!(arena.get(b, 5), &[7, 8, 9, 10, 11]);
            assert!(arena
                .get(big, CHUNK + 10)
                .iter()
                .enumerate()
                .all(|(i, &x)| x == i as u16));
        }
        // The pool keeps the three chunks of its size, not the outsize one.
        let free = pool.free.lock().unwrap();
        assert_eq!(free.len(), 3);
        assert!(free.iter().all(|c| c.len() == CHUNK));
    }
}
