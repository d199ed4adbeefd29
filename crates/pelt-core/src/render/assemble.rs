//! Assembly: composited tiles into the render's layers and measurements,
//! in tile order, so the result does not depend on the thread count.

use crate::hide::StandIn;
use crate::layers::{FragmentLayer, Layers};
use crate::measure::{DalphaAccumulator, PairAccumulator, TileMean};
use crate::zbuffer::OpaqueLayer;

use super::camera_composite::TileOutput;
use super::view::TileGrid;

/// The tiles merged: layers (before composing `beauty`) and the sums.
pub struct Assembled {
    /// All layers; `beauty` is still empty.
    pub layers: Layers,
    /// δα of every visible hair fragment.
    pub dalpha: DalphaAccumulator,
    /// δα of every visible particle fragment.
    pub particle_dalpha: DalphaAccumulator,
    /// Same-pixel pair sums.
    pub pairs: PairAccumulator,
    /// Mean δα per tile, in tile order.
    pub tiles: Vec<TileMean>,
    /// Mean particle δα per tile, in tile order.
    pub particle_tiles: Vec<TileMean>,
}

/// Merges `outputs` (in tile order) over the opaque layer.
pub fn assemble(
    grid: &TileGrid,
    outputs: &[TileOutput],
    opaque: OpaqueLayer,
    background: [f32; 4],
    stand_in: Option<(StandIn, f64)>,
) -> Assembled {
    let w = grid.width;
    let npix = (grid.width * grid.height) as usize;
    let mut layers = Layers {
        width: grid.width as u32,
        height: grid.height as u32,
        hair: vec![[0.0; 4]; npix],
        hair_n: vec![0.0; npix],
        hair_dalpha: vec![0.0; npix],
        surface: opaque.rgba,
        z: opaque.z,
        background,
        renormalization_factor: 1.0,
        renormalization_model: Default::default(),
        beauty: Vec::new(),
        fragment: stand_in.map(|(stand_in, factor)| FragmentLayer {
            factor,
            stand_in,
            rgba: vec![[0.0; 4]; npix],
            excess: if stand_in == StandIn::Expected {
                vec![0.0; npix]
            } else {
                Vec::new()
            },
        }),
    };
    let mut dalpha = DalphaAccumulator::default();
    let mut particle_dalpha = DalphaAccumulator::default();
    let mut pairs = PairAccumulator::default();
    let mut tiles = Vec::with_capacity(outputs.len());
    let mut particle_tiles = Vec::with_capacity(outputs.len());
    for tile in outputs {
        dalpha.merge(&tile.dalpha);
        particle_dalpha.merge(&tile.particle_dalpha);
        pairs.merge(&tile.pairs);
        tiles.push(TileMean {
            x: tile.rect.x0 as u32,
            y: tile.rect.y0 as u32,
            fragments: tile.dalpha.count,
            mean: tile.dalpha.mean(),
        });
        particle_tiles.push(TileMean {
            x: tile.rect.x0 as u32,
            y: tile.rect.y0 as u32,
            fragments: tile.particle_dalpha.count,
            mean: tile.particle_dalpha.mean(),
        });
        let r = tile.rect;
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                let p = &tile.pixels[r.index(x, y) as usize];
                let i = (y * w + x) as usize;
                layers.hair[i] = [p.color.x as f32, p.color.y as f32, p.color.z as f32, p.alpha as f32];
                layers.hair_n[i] = p.n as f32;
                layers.hair_dalpha[i] = p.mean_dalpha() as f32;
                if let (Some(e), Some(f)) = (&tile.extrapolated, layers.fragment.as_mut()) {
                    let q = &e[r.index(x, y) as usize];
                    f.rgba[i] = [q.color.x as f32, q.color.y as f32, q.color.z as f32, q.alpha as f32];
                    if let (Some(x), Some(&t)) = (f.excess.get_mut(i), tile.excess.get(r.index(x, y) as usize)) {
                        *x = t;
                    }
                }
            }
        }
    }
    Assembled {
        layers,
        dalpha,
        particle_dalpha,
        pairs,
        tiles,
        particle_tiles,
    }
}
