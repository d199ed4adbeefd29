//! A view that hair is rasterized from, and its grid of tiles.
//!
//! The camera is one view; a light's shadow map is another (an orthographic
//! or perspective [`Camera`] placed at the light). Everything downstream —
//! binning, the tile pass, the consumers — takes a [`View`], never the
//! world's camera directly.

use crate::camera::Camera;
use crate::coverage::PixelRect;

/// A camera and the tiles its raster is cut into.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// Projection from world to raster space.
    pub camera: &'a Camera,
    /// The raster's tiles.
    pub grid: TileGrid,
}

impl<'a> View<'a> {
    /// `camera`'s raster cut into square tiles of `tile_size` pixels.
    pub fn new(camera: &'a Camera, tile_size: u32) -> Self {
        View {
            camera,
            grid: TileGrid::new(camera.width, camera.height, tile_size),
        }
    }
}

/// Square tiles over a `width × height` raster, row-major; edge tiles are
/// cut to the raster.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileGrid {
    /// Raster width, pixels.
    pub width: i32,
    /// Raster height, pixels.
    pub height: i32,
    /// Tile edge, pixels.
    pub tile: i32,
    /// Tiles across.
    pub tiles_x: i32,
    /// Tiles down.
    pub tiles_y: i32,
}

impl TileGrid {
    /// The grid of `tile`-pixel tiles over a `width × height` raster.
    pub fn new(width: u32, height: u32, tile: u32) -> Self {
        let (w, h, t) = (width as i32, height as i32, tile as i32);
        TileGrid {
            width: w,
            height: h,
            tile: t,
            tiles_x: (w + t - 1) / t,
            tiles_y: (h + t - 1) / t,
        }
    }

    /// Number of tiles.
    pub fn len(&self) -> usize {
        (self.tiles_x * self.tiles_y) as usize
    }

    /// Whether the grid has no tiles (never, for a valid raster).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The whole raster as one rectangle.
    pub fn full(&self) -> PixelRect {
        PixelRect {
            x0: 0,
            y0: 0,
            x1: self.width,
            y1: self.height,
        }
    }

    /// The pixels of tile `t`.
    pub fn rect(&self, t: usize) -> PixelRect {
        let (tx, ty) = (t as i32 % self.tiles_x, t as i32 / self.tiles_x);
        PixelRect {
            x0: tx * self.tile,
            y0: ty * self.tile,
            x1: ((tx + 1) * self.tile).min(self.width),
            y1: ((ty + 1) * self.tile).min(self.height),
        }
    }

    /// The tiles a raster box `[lo, hi]` touches, as index ranges
    /// `(tx0..=tx1, ty0..=ty1)`, or `None` when it lies off the raster.
    pub fn touched(&self, lo: glam::DVec2, hi: glam::DVec2) -> Option<([i32; 2], [i32; 2])> {
        let (w, h, tile) = (self.width, self.height, self.tile);
        if !(hi.x >= 0.0 && hi.y >= 0.0 && lo.x < w as f64 && lo.y < h as f64) {
            return None;
        }
        let tx0 = ((lo.x.floor() as i32).max(0) / tile).max(0);
        let ty0 = ((lo.y.floor() as i32).max(0) / tile).max(0);
        let tx1 = ((hi.x.floor() as i32).min(w - 1) / tile).min(self.tiles_x - 1);
        let ty1 = ((hi.y.floor() as i32).min(h - 1) / tile).min(self.tiles_y - 1);
        Some(([tx0, tx1], [ty0, ty1]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    #[test]
    fn tiles_cover_the_raster_once() {
        let g = TileGrid::new(130, 70, 64);
        assert_eq!((g.tiles_x, g.tiles_y, g.len()), (3, 2, 6));
        let area: usize = (0..g.len()).map(|t| g.rect(t).width() * g.rect(t).height()).sum();
        assert_eq!(area, 130 * 70);
        assert_eq!(
            g.rect(5),
            PixelRect {
                x0: 128,
                y0: 64,
                x1: 130,
                y1: 70
            }
        );
    }

    #[test]
    fn touched_tiles_are_clamped_to_the_raster() {
        let g = TileGrid::new(130, 70, 64);
        assert_eq!(
            g.touched(DVec2::new(-5.0, -5.0), DVec2::new(500.0, 10.0)),
            Some(([0, 2], [0, 0]))
        );
        assert_eq!(
            g.touched(DVec2::new(63.5, 63.5), DVec2::new(64.5, 64.5)),
            Some(([0, 1], [0, 1]))
        );
        assert_eq!(g.touched(DVec2::new(131.0, 0.0), DVec2::new(140.0, 10.0)), None);
        assert_eq!(g.touched(DVec2::new(0.0, -9.0), DVec2::new(10.0, -1.0)), None);
    }
}
