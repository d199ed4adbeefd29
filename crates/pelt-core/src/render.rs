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

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use crate::assumptions::{homogeneity, independence, Check, PairAccumulator, TileMean};
use crate::composite::HairPixel;
use crate::coverage::{HairFragment, PixelRect, StrandRasterizer};
use crate::fits::{fit_gaussian, fit_lognormal, fit_poisson, Fits};
use crate::groom::Strand;
use crate::hide::{composite_extrapolated, composite_pixel, Fragment};
use crate::layers::{FragmentLayer, Layers};
use crate::renormalize::Model;
use crate::scene::{Compensation, Hiding};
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
    /// Overrides the scene's estimator of T when set.
    pub model: Option<Model>,
    /// Overrides the scene's compensation when set.
    pub compensation: Option<Compensation>,
    /// Called with (work done, total work) as the render proceeds.
    pub progress: Option<&'a (dyn Fn(u64, u64) + Sync)>,
}

impl Default for RenderOptions<'_> {
    fn default() -> Self {
        RenderOptions {
            density: 1.0,
            renormalization_factor: None,
            model: None,
            compensation: None,
            progress: None,
        }
    }
}

/// What a render measures besides its image.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct RenderStats {
    pub width: u32,
    pub height: u32,
    pub hairs: u64,
    pub density: f64,
    pub renormalization_factor: f64,
    pub renormalization_model: Model,
    pub hiding: Hiding,
    /// Geometric compensation, when one replaced image renormalization.
    pub compensation: Option<CompensationStats>,
    /// δα over all visible fragments (the paper's figure 1).
    pub dalpha: DalphaStats,
    /// n over pixels with n > 0 (the paper's figure 2).
    pub n: HairCountStats,
    /// n inside the surface and at its silhouette.
    pub regions: RegionStats,
    /// Fits of the δα and n distributions.
    pub fits: Fits,
    /// The paper's assumptions, checked: homogeneity, independence, depth
    /// order, and (when a denser render was made to compare) ensemble.
    pub assumptions: Vec<Check>,
    /// Mean δα of each tile, for the homogeneity check and its map.
    pub tiles: Vec<TileMean>,
}

/// What a geometric compensation measured and applied, per hair source.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CompensationStats {
    pub method: Compensation,
    /// Mean visible coverage per hair per pixel, r, measured on a sample
    /// of hairs at their own width.
    pub coverage_per_hair: Vec<f64>,
    /// Area scale s = (1 − (1 − r)^RF) / r (Cook et al. 2007, eq. 6).
    pub area_scale: Vec<f64>,
    /// Colour pulled toward the mean by this factor, √(1/RF), or 1.
    pub contrast: f64,
}

/// How a compensation changes each shaded vertex of a hair source.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Adjust {
    width_scale: f64,
    /// Ribbons narrower than this (pixels) are widened to it and made
    /// transparent in proportion; 0 for none.
    min_width: f64,
    /// (mean radiance, factor): colour = mean + (colour − mean)·factor.
    contrast: Option<(DVec3, f64)>,
}

impl Adjust {
    const NONE: Adjust = Adjust {
        width_scale: 1.0,
        min_width: 0.0,
        contrast: None,
    };

    fn apply(&self, verts: &mut [ShadedVertex]) {
        if *self == Adjust::NONE {
            return;
        }
        for v in verts {
            let w = v.width * self.width_scale;
            if w > 0.0 && w < self.min_width {
                v.opacity *= w / self.min_width;
                v.width = self.min_width;
            } else {
                v.width = w;
            }
            if let Some((mean, k)) = self.contrast {
                v.color = mean + (v.color - mean) * k;
            }
        }
    }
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
    pairs: PairAccumulator,
    pixels: Vec<HairPixel>,
    /// Per-fragment renormalization (the `fragment` model), when asked.
    extrapolated: Option<Vec<HairPixel>>,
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
    let model = options.model.unwrap_or(settings.renormalization_model);
    let compensation = options.compensation.unwrap_or(settings.compensation);
    // A geometric compensation replaces image-space renormalization.
    let (adjust, compensation_stats) = if compensation != Compensation::None && rf != 1.0 {
        let (a, st) = plan_compensation(world, &index, &opaque.zbuffer, compensation, rf);
        (a, Some(st))
    } else {
        (vec![Adjust::NONE; world.hairs.len()], None)
    };
    let image_rf = if compensation_stats.is_some() { 1.0 } else { rf };
    let fragment_rf = (model == Model::Fragment && image_rf != 1.0).then_some(image_rf);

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
    let job = TileJob {
        world,
        index: &index,
        zbuf: &opaque.zbuffer,
        hiding: settings.hiding,
        adjust: &adjust,
        fragment_rf,
    };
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
            let out = render_tile(&job, &per_tile[t], rect);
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
        renormalization_model: model,
        beauty: Vec::new(),
        fragment: fragment_rf.map(|factor| FragmentLayer {
            factor,
            rgba: vec![[0.0; 4]; npix],
        }),
    };
    let mut dalpha = DalphaAccumulator::default();
    let mut pairs = PairAccumulator::default();
    let mut tile_means = Vec::with_capacity(outputs.len());
    for (_, out) in &outputs {
        dalpha.merge(&out.dalpha);
        pairs.merge(&out.pairs);
        tile_means.push(TileMean {
            x: out.rect.x0 as u32,
            y: out.rect.y0 as u32,
            fragments: out.dalpha.count,
            mean: out.dalpha.mean(),
        });
        let r = out.rect;
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                let p = &out.pixels[r.index(x, y) as usize];
                let i = (y * w + x) as usize;
                layers.hair[i] = [p.color.x as f32, p.color.y as f32, p.color.z as f32, p.alpha as f32];
                layers.hair_n[i] = p.n as f32;
                layers.hair_dalpha[i] = p.mean_dalpha() as f32;
                if let (Some(e), Some(f)) = (&out.extrapolated, layers.fragment.as_mut()) {
                    let q = &e[r.index(x, y) as usize];
                    f.rgba[i] = [q.color.x as f32, q.color.y as f32, q.color.z as f32, q.alpha as f32];
                }
            }
        }
    }
    layers
        .compose(image_rf, model)
        .expect("the fragment layer is made for this factor");

    let surface_alpha: Vec<f32> = layers.surface.iter().map(|p| p[3]).collect();
    let histogram = dalpha.histogram(100);
    let n = HairCountStats::of(&layers.hair_n);
    let fits = Fits {
        dalpha_gaussian: fit_gaussian(&histogram, dalpha.mean(), dalpha.std()),
        n_poisson: fit_poisson(&n.histogram, n.summary.mean),
        n_lognormal: fit_lognormal(&n.histogram),
    };
    let (indep, depth_order) = independence(&pairs);
    let assumptions = vec![homogeneity(&tile_means, dalpha.std()), indep, depth_order];
    let stats = RenderStats {
        width: cam.width,
        height: cam.height,
        hairs: total_hairs,
        density: options.density,
        renormalization_factor: rf,
        renormalization_model: model,
        hiding: settings.hiding,
        compensation: compensation_stats,
        dalpha: DalphaStats {
            fragments: dalpha.count,
            mean: dalpha.mean(),
            std: dalpha.std(),
            min: if dalpha.count > 0 { dalpha.quantile(0.0) } else { 0.0 },
            max: dalpha.quantile(1.0),
            histogram,
        },
        n,
        regions: RegionStats::of(&layers.hair_n, &surface_alpha, cam.width as usize, cam.height as usize),
        fits,
        assumptions,
        tiles: tile_means,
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

/// Scratch space that takes one hair through groom, shade and coverage.
#[derive(Default)]
struct HairPass {
    strand: Strand,
    verts: Vec<ShadedVertex>,
    raster: StrandRasterizer,
    frags: Vec<HairFragment>,
}

impl HairPass {
    /// Hair `k` of source `g`, shaded, adjusted and rasterized into `rect`:
    /// its fragments, each δα scaled by the fraction of the pixel where the
    /// hair is in front of the opaque surfaces; wholly hidden ones dropped.
    fn visible<'a>(
        &'a mut self,
        world: &World,
        g: usize,
        k: u64,
        adjust: &Adjust,
        rect: PixelRect,
        zbuf: &'a ZBuffer,
    ) -> impl Iterator<Item = HairFragment> + 'a {
        let cam = &world.camera;
        let source = &world.hairs[g];
        source.grow(&world.surfaces, k, &mut self.strand);
        shade_strand(&self.strand, cam, &world.lighting, source.shading(), &mut self.verts);
        adjust.apply(&mut self.verts);
        self.frags.clear();
        self.raster.rasterize(
            &self.verts,
            world.settings.max_segment_length,
            rect,
            cam.is_perspective(),
            &mut self.frags,
        );
        let width = rect.width() as u32;
        self.frags.iter().filter_map(move |f| {
            let x = rect.x0 as u32 + f.pixel % width;
            let y = rect.y0 as u32 + f.pixel / width;
            let visible = zbuf.visible_fraction(x, y, f.depth);
            (visible > 0.0).then_some(HairFragment {
                dalpha: f.dalpha * visible,
                ..*f
            })
        })
    }
}

/// What every tile of one render shares.
struct TileJob<'a> {
    world: &'a World,
    index: &'a HairIndex,
    zbuf: &'a ZBuffer,
    hiding: Hiding,
    /// Per hair source.
    adjust: &'a [Adjust],
    /// The factor of the `fragment` model, when it is used.
    fragment_rf: Option<f64>,
}

fn render_tile(job: &TileJob, hairs: &[u32], rect: PixelRect) -> TileOutput {
    let TileJob {
        world,
        index,
        zbuf,
        hiding,
        adjust,
        fragment_rf,
    } = *job;
    let mut pass = HairPass::default();
    let mut kept: Vec<Fragment> = Vec::new();
    for &hair in hairs {
        let (g, k) = index.locate(hair as u64);
        for f in pass.visible(world, g, k, &adjust[g], rect, zbuf) {
            kept.push(Fragment {
                pixel: f.pixel,
                hair,
                depth: f.depth as f32,
                dalpha: f.dalpha as f32,
                color: [f.color.x as f32, f.color.y as f32, f.color.z as f32],
            });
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
    let mut extrapolated = fragment_rf.map(|_| vec![HairPixel::default(); npix]);
    let mut pairs = PairAccumulator::default();
    let mut by_depth: Vec<(f32, f64)> = Vec::new();
    let mut far_to_near: Vec<f64> = Vec::new();
    let mut dalpha = DalphaAccumulator::default();
    for (i, px) in pixels.iter_mut().enumerate() {
        let group = &mut grouped[start[i]..start[i + 1]];
        if !group.is_empty() {
            *px = composite_pixel(group, hiding);
            if let (Some(rf), Some(e)) = (fragment_rf, extrapolated.as_mut()) {
                e[i] = composite_extrapolated(group, rf);
            }
            for f in group.iter() {
                dalpha.add(f.dalpha as f64);
            }
            // The independence checks want δα in depth order, far first.
            by_depth.clear();
            by_depth.extend(group.iter().map(|f| (f.depth, f.dalpha as f64)));
            if hiding == Hiding::Unordered {
                by_depth.sort_by(|a, b| b.0.total_cmp(&a.0));
            }
            far_to_near.clear();
            far_to_near.extend(by_depth.iter().map(|p| p.1));
            pairs.add_pixel(&far_to_near);
        }
    }
    TileOutput {
        rect,
        pairs,
        pixels,
        extrapolated,
        dalpha,
    }
}

/// Measures each hair source's mean visible coverage per hair per pixel, r,
/// and mean radiance on a sample of its hairs (at most 20,000, evenly
/// strided), and derives the compensation (Cook et al. 2007, eq. 6):
/// area scale s = (1 − (1 − r)^RF) / r, and optionally a contrast pull by
/// √(1/RF) toward the mean colour.
fn plan_compensation(
    world: &World,
    index: &HairIndex,
    zbuf: &ZBuffer,
    method: Compensation,
    rf: f64,
) -> (Vec<Adjust>, CompensationStats) {
    let cam = &world.camera;
    let full = PixelRect {
        x0: 0,
        y0: 0,
        x1: cam.width as i32,
        y1: cam.height as i32,
    };
    let settings = &world.settings;
    let k = if settings.compensation_contrast {
        (1.0 / rf).sqrt()
    } else {
        1.0
    };
    let mut adjust = Vec::new();
    let mut stats = CompensationStats {
        method,
        coverage_per_hair: Vec::new(),
        area_scale: Vec::new(),
        contrast: k,
    };
    for g in 0..world.hairs.len() {
        let n = index.starts[g + 1] - index.starts[g];
        let stride = (n / 20_000).max(1);
        let sample: Vec<u64> = (0..n).step_by(stride as usize).collect();
        // (Σ δα, fragments, Σ δα·δi), per chunk, merged in chunk order.
        let parts: Vec<(f64, u64, DVec3)> = sample
            .par_chunks(512)
            .map(|chunk| {
                let mut pass = HairPass::default();
                let mut acc = (0.0, 0u64, DVec3::ZERO);
                for &h in chunk {
                    for f in pass.visible(world, g, h, &Adjust::NONE, full, zbuf) {
                        acc.0 += f.dalpha;
                        acc.1 += 1;
                        acc.2 += f.color * f.dalpha;
                    }
                }
                acc
            })
            .collect();
        let (sum, count, color) = parts
            .iter()
            .fold((0.0, 0u64, DVec3::ZERO), |a, p| (a.0 + p.0, a.1 + p.1, a.2 + p.2));
        let r = if count > 0 { (sum / count as f64).min(1.0) } else { 0.0 };
        let s = if r > 0.0 {
            crate::renormalize::mean_alpha(r, rf) / r
        } else {
            rf
        };
        let mean = if sum > 0.0 { color / sum } else { DVec3::ZERO };
        stats.coverage_per_hair.push(r);
        stats.area_scale.push(s);
        adjust.push(Adjust {
            width_scale: s,
            min_width: if method == Compensation::Opacity {
                settings.min_pixel_width
            } else {
                0.0
            },
            contrast: (k != 1.0).then_some((mean, k)),
        });
    }
    (adjust, stats)
}
