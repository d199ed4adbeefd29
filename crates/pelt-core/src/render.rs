//! The render driver: runs the pipeline stages over tiles.
//!
//! 1. **Hide, opaque part**: surfaces go into the z-buffer ([`zbuffer`]).
//! 2. **Bin**: every hair is grown and projected once to find the tiles its
//!    screen bounds touch. Only `(tile, hair)` pairs are kept, so memory
//!    grows with the hair count, not with the fragments.
//! 3. **Tiles, in parallel**: each tile grows, shades and rasterizes its
//!    hairs again ([`groom`], [`shade`], [`coverage`]), keeps the fragments
//!    in front of the opaque surfaces, orders them and composites them
//!    ([`composite`]). Fragments live only while their tile does.
//! 4. **Renormalize** and compose the layers ([`Layers::compose`]).
//!
//! Tiles are independent and their results are merged in tile order, so the
//! output is bit-identical whatever the number of threads.
//!
//! [`zbuffer`]: crate::zbuffer
//! [`groom`]: crate::groom
//! [`shade`]: crate::shade
//! [`coverage`]: crate::coverage
//! [`composite`]: crate::composite

use std::sync::atomic::{AtomicU64, Ordering};

use glam::DVec2;
use rayon::prelude::*;

use crate::composite::HairPixel;
use crate::coverage::{HairFragment, PixelRect, StrandRasterizer};
use crate::groom::Strand;
use crate::hide::{composite_pixel, Fragment};
use crate::layers::Layers;
use crate::scene::Hiding;
use crate::shade::{project_strand, shade_strand, ShadedVertex};
use crate::stats::{DalphaAccumulator, DalphaStats, HairCountStats, RegionStats};
use crate::world::World;
use crate::zbuffer::{self, ZBuffer};

/// Per-render choices that the command line may override.
#[derive(Clone, Copy)]
pub struct RenderOptions<'a> {
    /// Multiplies every groom's hair count: the brute-force reference.
    pub density: f64,
    /// Overrides the scene's factor when set.
    pub renormalization_factor: Option<f64>,
    /// Called with (work done, total work) as the render proceeds.
    pub progress: Option<&'a (dyn Fn(u64, u64) + Sync)>,
}

impl Default for RenderOptions<'_> {
    fn default() -> Self {
        RenderOptions {
            density: 1.0,
            renormalization_factor: None,
            progress: None,
        }
    }
}

/// What a render measures besides its image.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RenderStats {
    pub width: u32,
    pub height: u32,
    pub hairs: u64,
    pub density: f64,
    pub renormalization_factor: f64,
    pub hiding: Hiding,
    /// δα over all visible fragments (the paper's figure 1).
    pub dalpha: DalphaStats,
    /// n over pixels with n > 0 (the paper's figure 2).
    pub n: HairCountStats,
    /// n inside the surface and at its silhouette.
    pub regions: RegionStats,
}

/// A finished render.
pub struct Render {
    pub layers: Layers,
    pub stats: RenderStats,
    pub dalpha: DalphaAccumulator,
}

/// How many hairs each hair source gets at `density`.
pub fn hair_counts(world: &World, density: f64) -> Vec<u64> {
    world
        .hairs
        .iter()
        .map(|h| (h.count() as f64 * density).round() as u64)
        .collect()
}

struct TileOutput {
    rect: PixelRect,
    pixels: Vec<HairPixel>,
    dalpha: DalphaAccumulator,
}

/// Global hair numbering: hair sources in order, hairs by index.
struct HairIndex {
    starts: Vec<u64>,
}

impl HairIndex {
    fn new(counts: &[u64]) -> Self {
        let mut starts = vec![0];
        for c in counts {
            starts.push(starts.last().unwrap() + c);
        }
        HairIndex { starts }
    }
    fn total(&self) -> u64 {
        *self.starts.last().unwrap()
    }
    /// (groom, hair within groom) of global hair `h`.
    fn locate(&self, h: u64) -> (usize, u64) {
        let g = self.starts.partition_point(|&s| s <= h) - 1;
        (g, h - self.starts[g])
    }
}

/// Renders `world`.
pub fn render(world: &World, options: &RenderOptions) -> Render {
    let cam = &world.camera;
    let settings = &world.settings;
    let rf = options
        .renormalization_factor
        .unwrap_or(settings.renormalization_factor);
    let (w, h) = (cam.width as i32, cam.height as i32);
    let tile = settings.tile_size as i32;
    let (tiles_x, tiles_y) = ((w + tile - 1) / tile, (h + tile - 1) / tile);
    let counts = hair_counts(world, options.density);
    let index = HairIndex::new(&counts);
    let total_hairs = index.total();

    let opaque = zbuffer::rasterize(
        &world.surfaces,
        cam,
        &world.lighting,
        settings.samples,
        settings.tile_size,
    );

    // Work units for progress: one per hair binned, one per (tile, hair).
    let done = AtomicU64::new(0);
    let expected = AtomicU64::new(total_hairs * 3);
    let report = |k: u64| {
        if let Some(p) = options.progress {
            let d = done.fetch_add(k, Ordering::Relaxed) + k;
            p(d, expected.load(Ordering::Relaxed).max(d));
        }
    };

    // Bin: hair ids per tile, in increasing order.
    const CHUNK: u64 = 4096;
    let chunks: Vec<Vec<(u32, u32)>> = (0..total_hairs.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut strand = Strand::default();
            let mut verts = Vec::new();
            let mut pairs = Vec::new();
            let (lo, hi) = (c * CHUNK, ((c + 1) * CHUNK).min(total_hairs));
            for hair in lo..hi {
                let (g, k) = index.locate(hair);
                world.hairs[g].grow(&world.surfaces, k, &mut strand);
                project_strand(&strand, cam, &mut verts);
                if let Some((a, b)) = screen_bounds(&verts) {
                    let tx0 = ((a.x.floor() as i32).max(0) / tile).max(0);
                    let ty0 = ((a.y.floor() as i32).max(0) / tile).max(0);
                    let tx1 = ((b.x.floor() as i32).min(w - 1) / tile).min(tiles_x - 1);
                    let ty1 = ((b.y.floor() as i32).min(h - 1) / tile).min(tiles_y - 1);
                    if b.x >= 0.0 && b.y >= 0.0 && a.x < w as f64 && a.y < h as f64 {
                        for ty in ty0..=ty1 {
                            for tx in tx0..=tx1 {
                                pairs.push(((ty * tiles_x + tx) as u32, hair as u32));
                            }
                        }
                    }
                }
            }
            report(hi - lo);
            pairs
        })
        .collect();
    let n_tiles = (tiles_x * tiles_y) as usize;
    let mut per_tile: Vec<Vec<u32>> = vec![Vec::new(); n_tiles];
    let mut pair_count = 0u64;
    for chunk in &chunks {
        for &(t, hair) in chunk {
            per_tile[t as usize].push(hair);
        }
        pair_count += chunk.len() as u64;
    }
    drop(chunks);
    expected.store(total_hairs + pair_count, Ordering::Relaxed);

    // Tiles, heaviest first for load balance; results keep their index.
    let mut order: Vec<usize> = (0..n_tiles).collect();
    order.sort_by_key(|&t| std::cmp::Reverse(per_tile[t].len()));
    let mut outputs: Vec<(usize, TileOutput)> = order
        .par_iter()
        .map(|&t| {
            let rect = PixelRect {
                x0: (t as i32 % tiles_x) * tile,
                y0: (t as i32 / tiles_x) * tile,
                x1: ((t as i32 % tiles_x + 1) * tile).min(w),
                y1: ((t as i32 / tiles_x + 1) * tile).min(h),
            };
            let out = render_tile(world, &index, &per_tile[t], rect, &opaque.zbuffer, settings.hiding);
            report(per_tile[t].len() as u64);
            (t, out)
        })
        .collect();
    outputs.sort_by_key(|(t, _)| *t);

    // Assemble layers; merge statistics in tile order.
    let npix = (w * h) as usize;
    let mut layers = Layers {
        width: cam.width,
        height: cam.height,
        hair: vec![[0.0; 4]; npix],
        hair_n: vec![0.0; npix],
        hair_dalpha: vec![0.0; npix],
        surface: opaque.rgba,
        z: opaque.z,
        background: settings.background,
        renormalization_factor: rf,
        beauty: Vec::new(),
    };
    let mut dalpha = DalphaAccumulator::default();
    for (_, out) in &outputs {
        dalpha.merge(&out.dalpha);
        let r = out.rect;
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                let p = &out.pixels[r.index(x, y) as usize];
                let i = (y * w + x) as usize;
                layers.hair[i] = [p.color.x as f32, p.color.y as f32, p.color.z as f32, p.alpha as f32];
                layers.hair_n[i] = p.n as f32;
                layers.hair_dalpha[i] = p.mean_dalpha() as f32;
            }
        }
    }
    layers.compose(rf);

    let surface_alpha: Vec<f32> = layers.surface.iter().map(|p| p[3]).collect();
    let stats = RenderStats {
        width: cam.width,
        height: cam.height,
        hairs: total_hairs,
        density: options.density,
        renormalization_factor: rf,
        hiding: settings.hiding,
        dalpha: DalphaStats {
            fragments: dalpha.count,
            mean: dalpha.mean(),
            std: dalpha.std(),
            min: if dalpha.count > 0 { dalpha.quantile(0.0) } else { 0.0 },
            max: dalpha.quantile(1.0),
            histogram: dalpha.histogram(100),
        },
        n: HairCountStats::of(&layers.hair_n),
        regions: RegionStats::of(&layers.hair_n, &surface_alpha, cam.width as usize, cam.height as usize),
    };
    Render { layers, stats, dalpha }
}

/// Raster bounds of a projected strand, padded by its half width.
fn screen_bounds(verts: &[ShadedVertex]) -> Option<(DVec2, DVec2)> {
    if verts.len() < 2 {
        return None;
    }
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for v in verts {
        let r = DVec2::splat(0.5 * v.width + 1e-6);
        lo = lo.min(v.xy - r);
        hi = hi.max(v.xy + r);
    }
    (lo.is_finite() && hi.is_finite()).then_some((lo, hi))
}

fn render_tile(
    world: &World,
    index: &HairIndex,
    hairs: &[u32],
    rect: PixelRect,
    zbuf: &ZBuffer,
    hiding: Hiding,
) -> TileOutput {
    let cam = &world.camera;
    let mut strand = Strand::default();
    let mut verts = Vec::new();
    let mut raster = StrandRasterizer::default();
    let mut frags: Vec<HairFragment> = Vec::new();
    let mut kept: Vec<Fragment> = Vec::new();
    for &hair in hairs {
        let (g, k) = index.locate(hair as u64);
        let source = &world.hairs[g];
        source.grow(&world.surfaces, k, &mut strand);
        shade_strand(&strand, cam, &world.lighting, source.shading(), &mut verts);
        frags.clear();
        raster.rasterize(
            &verts,
            world.settings.max_segment_length,
            rect,
            cam.is_perspective(),
            &mut frags,
        );
        for f in &frags {
            let x = rect.x0 as u32 + f.pixel % rect.width() as u32;
            let y = rect.y0 as u32 + f.pixel / rect.width() as u32;
            // Hidden where the opaque surface is nearer: keep the fraction
            // of the pixel where the hair is in front.
            let visible = zbuf.visible_fraction(x, y, f.depth);
            if visible > 0.0 {
                kept.push(Fragment {
                    pixel: f.pixel,
                    hair,
                    depth: f.depth as f32,
                    dalpha: (f.dalpha * visible) as f32,
                    color: [f.color.x as f32, f.color.y as f32, f.color.z as f32],
                });
            }
        }
    }
    // Group by pixel with a counting sort: linear, and stable, so each group
    // reaches `composite_pixel` in generation order.
    let npix = rect.width() * rect.height();
    let mut start = vec![0usize; npix + 1];
    for f in &kept {
        start[f.pixel as usize + 1] += 1;
    }
    for i in 0..npix {
        start[i + 1] += start[i];
    }
    let mut grouped = kept.clone();
    let mut next = start.clone();
    for f in &kept {
        let slot = &mut next[f.pixel as usize];
        grouped[*slot] = *f;
        *slot += 1;
    }
    drop(kept);
    let mut pixels = vec![HairPixel::default(); npix];
    let mut dalpha = DalphaAccumulator::default();
    for (i, px) in pixels.iter_mut().enumerate() {
        let group = &mut grouped[start[i]..start[i + 1]];
        if !group.is_empty() {
            *px = composite_pixel(group, hiding);
            for f in group.iter() {
                dalpha.add(f.dalpha as f64);
            }
        }
    }
    TileOutput { rect, pixels, dalpha }
}
