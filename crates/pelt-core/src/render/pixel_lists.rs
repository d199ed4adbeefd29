//! A tile's fragments kept per pixel as they arrive, in arrival order.
//!
//! The camera's consumer needs each pixel's fragments together, in the
//! order the tile pass made them. Pushing them all into one vector and
//! grouping by pixel at the end holds each fragment twice, copies it three
//! times (the vector's growth, the grouping's copy, its initialisation)
//! and touches tens of megabytes of fresh memory a tile, whose page faults
//! alone were a tenth of a dense render's time. Here each pixel owns a
//! chain of blocks from a tile arena instead, 4, 8, 16, 32, then 64 items
//! long, so a fragment is written once, where its pixel will read it, and
//! a sparse pixel wastes few slots.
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
/// The largest block: a dense pixel's chain grows 64 items at a time.
const MAX_BLOCK: u32 = 64;

/// The size of the block a pixel holding `count` items starts next:
/// 4, 8, 16, 32, 64, 64, … (its chain then holds 4, 12, 28, 60, 124, …).
#[inline]
fn block_size(count: u32) -> u32 {
    (count + 4).min(MAX_BLOCK)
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

/// A pixel's chain: its item count, first and last block, and where in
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

/// A block of the arena: its first slot and the pixel's next block.
#[derive(Clone, Copy)]
struct Block {
    start: Slot,
    next: u32,
}

/// One tile's items by pixel, each pixel's in the order they were pushed.
pub struct PixelLists<'p, T: Copy> {
    chains: Vec<Chain>,
    blocks: Vec<Block>,
    arena: Arena<'p, T>,
    len: u64,
}

impl<'p, T: Copy> PixelLists<'p, T> {
    /// Empty lists for `pixels` pixels, their blocks from `pool`'s chunks.
    pub fn new(pool: &'p ChunkPool<T>, pixels: usize) -> Self {
        PixelLists {
            chains: vec![Chain::default(); pixels],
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

    /// Appends `item` to pixel `pixel`'s list; `false`, with nothing
    /// kept, when memory for it ran out.
    #[inline]
    pub fn push(&mut self, pixel: usize, item: T) -> bool {
        if self.chains[pixel].room == 0 && !self.new_block(pixel, item) {
            return false;
        }
        let c = &mut self.chains[pixel];
        let slot = c.slot;
        c.slot.offset += 1;
        c.room -= 1;
        c.count += 1;
        self.arena.get_mut(slot, 1)[0] = item;
        self.len += 1;
        true
    }

    /// Starts pixel `pixel`'s next block; `false` without the memory.
    #[cold]
    #[inline(never)]
    fn new_block(&mut self, pixel: usize, fill: T) -> bool {
        let size = block_size(self.chains[pixel].count);
        if self.blocks.len() >= u32::MAX as usize || self.blocks.try_reserve(1).is_err() {
            return false;
        }
        let Some(start) = self.arena.alloc(size as usize, fill) else {
            return false;
        };
        let b = self.blocks.len() as u32;
        self.blocks.push(Block { start, next: u32::MAX });
        let c = &mut self.chains[pixel];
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

    /// Appends pixel `pixel`'s items, in push order, to `out`.
    pub fn extend_pixel(&self, pixel: usize, out: &mut Vec<T>) {
        let chain = self.chains[pixel];
        let (mut b, mut seen) = (chain.head, 0u32);
        while seen < chain.count {
            let block = self.blocks[b as usize];
            let n = block_size(seen).min(chain.count - seen);
            out.extend_from_slice(self.arena.get(block.start, n as usize));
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
        // Pixels of very different counts (0 to 700 items, past several
        // 64-item blocks and chunk boundaries), interleaved; a second tile
        // reuses the first one's chunks.
        let pool = ChunkPool::default();
        for round in 0..2u32 {
            let pixels = 97;
            let mut lists = PixelLists::new(&pool, pixels);
            let mut expect = vec![Vec::new(); pixels];
            let mut rng = crate::rng::Rng::keyed(3, round as u64);
            let mut skipped = 0;
            for i in 0..60_000u32 {
                // Skewed: low pixels far denser than high ones.
                let p = ((rng.uniform().powi(3) * pixels as f64) as usize).min(pixels - 1);
                if p == 13 {
                    skipped += 1;
                    continue; // one pixel left empty
                }
                assert!(lists.push(p, (i, round)));
                expect[p].push((i, round));
            }
            assert_eq!(lists.len(), 60_000 - skipped);
            assert!(lists.arena.chunks.len() > 1, "the test crosses chunks");
            let mut out = Vec::new();
            for (p, e) in expect.iter().enumerate() {
                out.clear();
                lists.extend_pixel(p, &mut out);
                assert_eq!(&out, e, "pixel {p}");
            }
        }
        // Both tiles drew on the same chunks: the second made none.
        let free = pool.free.lock().unwrap().len();
        assert!((2..=3).contains(&free), "{free}");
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
