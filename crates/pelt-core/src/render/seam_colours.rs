//! Seam colours: the radiance of a lit hair's vertices that more than one
//! tile draws, computed once.
//!
//! A tile shades the vertices of a hair that it draws. A vertex near a
//! tile's edge is drawn by the tiles on either side, and each shaded it:
//! on the demo's lit render, 1.2 shadings a point, where a fibre's
//! radiance under two shadowed lights costs some 40,000 instructions.
//! Binning now finds, for each lit hair drawn in more than one tile, the
//! vertices whose segments may reach more than one tile (the hair placed
//! in view of the whole raster, each point named by its segment and step,
//! a key that every tile placing it gives it: [`crate::shade::Reach`]),
//! and keeps an empty cell for each. The
//! first tile to shade such a vertex fills its cell, the others read it.
//! Radiance is a function of the vertex alone, so the image is the same
//! whichever tile fills it, bit for bit, and whatever the thread count.
//!
//! The cells take 40 bytes a seam vertex, at most [`MAX_CAPACITY`] in all:
//! each chunk of hairs binned together gets an equal share and keeps seam
//! vertices, hair by hair in order, while it lasts; the vertices of the
//! others are shaded by every tile that draws them, as before.

use std::sync::OnceLock;

use glam::DVec3;

use crate::render::view::TileGrid;
use crate::shade::Lighting;
use crate::strand::{ShadedVertex, Shading};

/// Whether hair shaded by `shading` under `lighting` has its seam
/// vertices shaded once: where its radiance costs more than placing the
/// hair once more in binning, which a fibre's does (some 40,000
/// instructions a point under two lights), and so does a shadow map's
/// lookup. Kajiya-Kay's lobes under lights without shadows do not
/// (`scenes/paper.toml` took 1.38 → 1.55 s with them), nor does ambient
/// light. Such hair is placed in every tile in view of the whole raster:
/// a vertex next to a segment in view that the tile does not draw reaches
/// its piece of hair halfway to the first point between on it, as in the
/// tiles that draw it, which keeps a deep shadow map's average over that
/// piece the same in every tile (it changed with the tile size before).
pub fn shaded_once(lighting: &Lighting, shading: &Shading) -> bool {
    !lighting.lights.is_empty() && (shading.fiber.is_some() || lighting.shadows.iter().any(Option::is_some))
}

/// Hairs are binned, and their seams kept, in chunks of this many.
pub const CHUNK: u64 = 4096;

/// At most this many bytes of cells are kept: 64 MiB, some 1.8 million
/// seam vertices.
pub const MAX_CAPACITY: u64 = 64 << 20;

/// Bytes one seam vertex takes: its key and its cell.
const BYTES_PER_SEAM: u64 = (std::mem::size_of::<u64>() + std::mem::size_of::<OnceLock<DVec3>>()) as u64;

/// Bytes one hair of a chunk that keeps seams takes: where its seams start.
const BYTES_PER_HAIR: u64 = 4;

/// The seam vertices of one view's lit hairs, by chunk of [`CHUNK`]
/// global hair numbers.
#[derive(Default)]
pub struct SeamColours {
    chunks: Vec<SeamChunk>,
}

/// The seam vertices of one chunk's hairs.
#[derive(Default)]
pub struct SeamChunk {
    /// Hair i of the chunk owns `vertex[starts[i]..starts[i + 1]]` (empty
    /// for a hair whose seams were not kept); empty when the chunk keeps
    /// none.
    starts: Vec<u32>,
    /// Each seam vertex's key, which point of its hair it is
    /// ([`crate::shade::place_unshaded`]), in increasing order for each hair.
    vertex: Vec<u64>,
    /// Its radiance, once a tile has shaded it.
    colour: Vec<OnceLock<DVec3>>,
    /// Hairs the chunk keeps seams for, and the bytes it may take.
    hairs: usize,
    capacity: u64,
}

impl SeamChunk {
    /// A chunk of `hairs` hairs that keeps their seams until `capacity`
    /// bytes are used; hairs are added in order with [`SeamChunk::add`].
    pub fn with_capacity(hairs: usize, capacity: u64) -> Self {
        let mut chunk = SeamChunk {
            capacity,
            ..SeamChunk::default()
        };
        if capacity >= (hairs as u64 + 1) * BYTES_PER_HAIR {
            chunk.starts.reserve(hairs + 1);
            chunk.starts.push(0);
            chunk.hairs = hairs;
        }
        chunk
    }

    /// Adds the chunk's next hair: the seam vertices of `verts` (placed
    /// over the whole raster of `grid`), or none. Once a hair's do not fit,
    /// the chunk keeps no more: its later hairs have none.
    pub fn add(&mut self, verts: Option<(&[ShadedVertex], &[u64])>, grid: &TileGrid) {
        if self.starts.is_empty() || self.starts.len() > self.hairs {
            return;
        }
        if let Some((verts, keys)) = verts {
            let before = self.vertex.len();
            self.vertex
                .extend(seams(verts, grid).map(|i| keys[i]).filter(|&k| k != u64::MAX));
            self.vertex[before..].sort_unstable();
            let bytes = (self.hairs as u64 + 1) * BYTES_PER_HAIR + self.vertex.len() as u64 * BYTES_PER_SEAM;
            if bytes > self.capacity {
                self.vertex.truncate(before);
                self.hairs = 0; // stop: lookups past `starts` find nothing
                return;
            }
        }
        self.starts.push(self.vertex.len() as u32);
        self.colour.resize_with(self.vertex.len(), OnceLock::new);
    }
}

/// The indices of the vertices of `verts` that more than one tile of
/// `grid` may draw: those of a segment that may reach two tiles or more,
/// or of two segments that may reach different tiles. "May reach" is a
/// segment's bounds widened as the tiles widen them to choose the
/// vertices they shade ([`crate::shade::may_reach`]), so that a vertex two
/// tiles shade is found; one found that only one tile shades costs a
/// cell and nothing else.
fn seams<'v>(verts: &'v [ShadedVertex], grid: &'v TileGrid) -> impl Iterator<Item = usize> + 'v {
    let tiles = |i: usize| -> Option<([i32; 2], [i32; 2])> {
        let (a, b) = (verts.get(i)?, verts.get(i + 1)?);
        let (lo, hi) = crate::shade::may_reach_bounds(a, b)?;
        grid.touched(lo, hi)
    };
    (0..verts.len()).filter(move |&i| {
        let before = i.checked_sub(1).and_then(tiles);
        let after = tiles(i);
        match (before, after) {
            (Some(a), Some(b)) => several_tiles(a) || several_tiles(b) || a != b,
            (Some(t), None) | (None, Some(t)) => several_tiles(t),
            (None, None) => false,
        }
    })
}

/// Whether tile ranges `touched` ([`TileGrid::touched`]) hold more than
/// one tile.
pub(crate) fn several_tiles(([x0, x1], [y0, y1]): ([i32; 2], [i32; 2])) -> bool {
    x0 != x1 || y0 != y1
}

impl SeamColours {
    /// No seams kept: every tile shades what it draws.
    pub fn none() -> Self {
        SeamColours::default()
    }

    /// The chunks of hairs `c·CHUNK..`, in order of c.
    pub fn from_chunks(chunks: Vec<SeamChunk>) -> Self {
        SeamColours { chunks }
    }

    /// Seam vertices kept.
    pub fn seams(&self) -> u64 {
        self.chunks.iter().map(|c| c.vertex.len() as u64).sum()
    }

    /// The cell of the point `key` names on hair `hair` (global number),
    /// where it is a kept seam vertex.
    #[inline]
    pub fn cell(&self, hair: u64, key: u64) -> Option<&OnceLock<DVec3>> {
        let c = self.chunks.get((hair / CHUNK) as usize)?;
        let i = (hair % CHUNK) as usize;
        let (a, b) = (*c.starts.get(i)? as usize, *c.starts.get(i + 1)? as usize);
        let j = c.vertex[a..b].binary_search(&key).ok()?;
        Some(&c.colour[a + j])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    fn at(x: f64, y: f64) -> ShadedVertex {
        ShadedVertex {
            xy: DVec2::new(x, y),
            depth: 1.0,
            width: 0.1,
            opacity: 1.0,
            color: DVec3::ZERO,
            motion: DVec2::ZERO,
        }
    }

    /// A hair along y = 8 across tiles of 16: vertices every 4 px.
    fn hair() -> Vec<ShadedVertex> {
        (0..12).map(|i| at(2.0 + 4.0 * i as f64, 8.0)).collect()
    }

    #[test]
    fn seams_are_the_vertices_of_segments_that_may_reach_two_tiles() {
        let grid = TileGrid::new(64, 16, 16);
        let found: Vec<usize> = seams(&hair(), &grid).collect();
        // A segment's bounds are widened by 2 px and its half width, so
        // that one ending within 2.05 px of x = 16, 32 or 48 may reach the
        // tiles on both sides. Only the first two vertices (x = 2 and 6)
        // have segments in tile 0 alone: x = 10's next one (10 to 14)
        // reaches 16.05.
        assert_eq!(found, [2, 3, 4, 5, 6, 7, 8, 9, 10, 11]);
        // All in one tile: none.
        let one = TileGrid::new(64, 16, 64);
        assert_eq!(seams(&hair(), &one).count(), 0);
        // A run break parts the segments beside it.
        let mut broken = hair();
        broken[4] = crate::shade::RUN_BREAK;
        let found: Vec<usize> = seams(&broken, &grid).collect();
        assert!(!found.contains(&4), "{found:?}");
    }

    #[test]
    fn a_chunk_keeps_seams_while_its_share_lasts_and_its_cells_are_found() {
        let grid = TileGrid::new(64, 16, 16);
        let h = hair();
        let per_hair = seams(&h, &grid).count() as u64;
        // Four hairs; room for two hairs' seams.
        let capacity = 5 * BYTES_PER_HAIR + 2 * per_hair * BYTES_PER_SEAM;
        // Keys in reverse order of the vertices: kept sorted.
        let keys: Vec<u64> = (0..h.len() as u64).rev().map(|i| i << 16).collect();
        let mut chunk = SeamChunk::with_capacity(4, capacity);
        chunk.add(Some((&h, &keys)), &grid);
        chunk.add(None, &grid);
        chunk.add(Some((&h, &keys)), &grid);
        chunk.add(Some((&h, &keys)), &grid); // does not fit: kept without seams
        let cells = SeamColours::from_chunks(vec![chunk]);
        assert_eq!(cells.seams(), 2 * per_hair);
        // Vertex i's key is (11 − i) << 16: vertices 2..=11 are seams.
        let key = |i: u64| (11 - i) << 16;
        assert!(cells.cell(0, key(2)).is_some() && cells.cell(0, key(1)).is_none());
        assert!(cells.cell(0, key(2) + 1).is_none(), "a key no vertex has");
        assert!(cells.cell(1, key(2)).is_none(), "a hair added without vertices");
        assert!(cells.cell(2, key(11)).is_some());
        assert!(cells.cell(3, key(2)).is_none() && cells.cell(4, key(2)).is_none());
        assert!(cells.cell(CHUNK, key(2)).is_none());
        // A cell holds the first radiance put in it.
        let c = cells.cell(2, key(5)).unwrap();
        assert_eq!(*c.get_or_init(|| DVec3::ONE), DVec3::ONE);
        assert_eq!(*c.get_or_init(|| DVec3::ZERO), DVec3::ONE);
        assert_eq!(cells.cell(0, key(5)).unwrap().get(), None, "cells are the hair's own");
        // No room for the starts: no seams at all.
        let mut none = SeamChunk::with_capacity(4, 4);
        none.add(Some((&h, &keys)), &grid);
        assert_eq!(SeamColours::from_chunks(vec![none]).seams(), 0);
    }
}
