//! The render driver: a view, its bins, tile passes and their consumer,
//! and assembly.
//!
//! 1. **Hide, opaque part**: surfaces go into the z-buffer ([`zbuffer`]).
//! 2. **Compensate** (optional): a geometric baseline measures a sample of
//!    hairs and plans per-source adjustments ([`crate::compensation`]).
//! 3. **Bin** ([`binning`]): every hair is grown and projected once to find
//!    the tiles of the [`view::View`] its screen bounds touch.
//! 4. **Tile passes, in parallel** ([`tile_pass`]): each tile grows, shades
//!    and rasterizes its hairs again and hands the visible fragments to a
//!    consumer, here [`camera_composite::CameraComposite`], which orders and
//!    composites them. Fragments live only while their tile does.
//! 5. **Assemble** ([`assemble`]) the tiles in tile order, and compose the
//!    final image ([`Layers::compose`]).
//!
//! Tiles are independent and their results are merged in tile order, so the
//! output is bit-identical whatever the number of threads.
//!
//! [`zbuffer`]: crate::zbuffer

pub mod assemble;
pub mod binning;
pub mod camera_composite;
pub mod pixel_lists;
pub mod seam_colours;
pub mod strand_cache;
pub mod tile_pass;
pub mod view;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use rayon::prelude::*;

use crate::compensation::{self, Compensation};
use crate::error::Error;
use crate::hide::{Hiding, StandIn};
use crate::layers::Layers;
use crate::limits;
use crate::measure::Measurements;
use crate::renormalize::Model;
use crate::shade::Adjust;
use crate::strand::Contrast;
use crate::world::{HairSource, World};
use crate::zbuffer;

use binning::{Bins, HairIndex};
use camera_composite::{CameraComposite, TileOutput, TilePools};
use strand_cache::StrandCache;
use tile_pass::{Radiance, TilePass};
use view::View;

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
    /// Overrides the scene's hiding when set.
    pub hiding: Option<Hiding>,
    /// The most memory the render may plan to use, bytes; default
    /// [`limits::default_memory_budget`].
    pub max_memory: Option<u64>,
    /// Called with (work done, total work) as the render proceeds.
    pub progress: Option<&'a (dyn Fn(u64, u64) + Sync)>,
    /// When set to true, the render stops at the next tile and returns
    /// [`Error::Interrupted`] (Ctrl-C in the Python API).
    pub cancel: Option<&'a AtomicBool>,
    /// Composite only these tiles (indices in the camera's tile grid, in
    /// raster order); the others keep the background and no hair. Tiles
    /// are independent, so renders of disjoint tile sets pasted together
    /// ([`Layers::paste`]) are the whole render, bit for bit: how a frame
    /// is spread over machines.
    pub tiles: Option<&'a [usize]>,
    /// How many hairs each light-view fragment of a shadow map stands for;
    /// default the renormalization factor. 1 gives the rendered groom's
    /// own shadows, to measure what renormalizing them does.
    pub shadow_factor: Option<f64>,
}

impl Default for RenderOptions<'_> {
    fn default() -> Self {
        RenderOptions {
            density: 1.0,
            renormalization_factor: None,
            model: None,
            compensation: None,
            hiding: None,
            max_memory: None,
            progress: None,
            cancel: None,
            tiles: None,
            shadow_factor: None,
        }
    }
}

/// A finished render: its layers, and what it measured.
pub struct Render {
    /// Every layer, the final image composed.
    pub layers: Layers,
    /// The sums the analysis works from.
    pub measurements: Measurements,
    /// The deep opacity map of each light, in the lights' order, where it
    /// cast shadows.
    pub shadow_maps: crate::shadow::Maps,
    /// Wall-clock seconds of each phase, in the order they ran.
    pub phases: Vec<(&'static str, f64)>,
}

/// How many objects each source gets at `density`: the hair sources,
/// then the particle sources, in the order [`HairIndex`] numbers them.
pub fn hair_counts(world: &World, density: f64) -> Vec<u64> {
    let scaled = |c: u64| (c as f64 * density).round() as u64;
    world
        .hairs
        .iter()
        .map(|h| scaled(h.count()))
        .chain(world.particles.iter().map(|p| scaled(p.count())))
        .collect()
}

/// What one render does, resolved from the world's settings and the options.
struct Plan {
    rf: f64,
    model: Model,
    compensation: Compensation,
    /// The render-time layer the model needs: how each fragment stands
    /// in, and for what factor.
    stand_in: Option<(StandIn, f64)>,
    /// What of each hair's and particle's brightness variation is kept:
    /// √(1/RF) of it when the image is renormalized by RF > 1 with
    /// `render.renormalization_contrast`, all of it otherwise.
    contrast: Contrast,
}

impl Plan {
    fn new(world: &World, options: &RenderOptions) -> Self {
        let settings = &world.settings;
        let rf = options
            .renormalization_factor
            .unwrap_or(settings.renormalization_factor);
        let model = options.model.unwrap_or(settings.renormalization_model);
        let compensation = options.compensation.unwrap_or(settings.compensation);
        // Both per-fragment models need the fragments, so a layer made now.
        let kind = match model {
            Model::Fragment => Some(StandIn::Copies),
            Model::Pooled => Some(StandIn::Expected),
            Model::Paper | Model::Repeat => None,
        };
        let mut plan = Plan {
            rf,
            model,
            compensation,
            stand_in: None,
            contrast: Contrast::NONE,
        };
        // What follows is for renormalizing the image, which a
        // compensation replaces.
        let image_rf = plan.image_rf();
        plan.stand_in = kind.filter(|_| image_rf != 1.0).map(|k| (k, image_rf));
        // A hair stands for RF of the dense pelt's, whose brightness
        // varies hair to hair: RF of them average that variation down by
        // √RF where one alone does not (docs/renormalization.md).
        if settings.renormalization_contrast && image_rf > 1.0 {
            plan.contrast = Contrast::keep(image_rf.sqrt().recip());
        }
        plan
    }

    /// A geometric compensation replaces image-space renormalization.
    fn compensates(compensation: Compensation, rf: f64) -> bool {
        compensation != Compensation::None && rf != 1.0
    }

    /// The factor the image is composed with.
    fn image_rf(&self) -> f64 {
        if Plan::compensates(self.compensation, self.rf) {
            1.0
        } else {
            self.rf
        }
    }
}

/// A (tile, hair) pair of the tile pass costs about this many binned hairs
/// (grow, shade and rasterize against grow and project): progress weighs
/// them so, and its estimate of the time left holds from the start.
const TILE_PAIR_WORK: u64 = 8;

/// Progress in work units: one per hair binned, [`TILE_PAIR_WORK`] per
/// (tile, hair) pair.
struct Progress<'a> {
    report: Option<&'a (dyn Fn(u64, u64) + Sync)>,
    done: AtomicU64,
    expected: AtomicU64,
}

impl Progress<'_> {
    fn add(&self, k: u64) {
        if let Some(p) = self.report {
            let d = self.done.fetch_add(k, Ordering::Relaxed) + k;
            p(d, self.expected.load(Ordering::Relaxed).max(d));
        }
    }
}

/// Whether the render's cancel flag, where it has one, is raised: each
/// stage that can stop early asks between pieces of its work.
pub(crate) fn cancelled(cancel: Option<&AtomicBool>) -> bool {
    cancel.is_some_and(|c| c.load(Ordering::Relaxed))
}

/// Renders `world`, after checking it against the [`limits`].
pub fn render(world: &World, options: &RenderOptions) -> Result<Render, Error> {
    let cam = &world.camera;
    let settings = &world.settings;
    let plan = Plan::new(world, options);
    let counts = hair_counts(world, options.density);
    let index = HairIndex::new(&counts);
    let budget = options.max_memory.unwrap_or_else(limits::default_memory_budget);
    let estimate = limits::check(
        cam.width,
        cam.height,
        settings.samples,
        index.total(),
        options.density,
        plan.stand_in.is_some(),
        budget,
    )?;
    let view = View::new(cam, settings.tile_size);
    let mut clock = Phases::start();
    // Hairs grown once for every view that reads them (a view bins each
    // hair and rasterizes it in every tile it touches): where lights cast
    // shadows, every hair, for their maps; then, for the camera, the
    // procedural ones (the hairs before the first strand file), whose
    // growing costs more than reading the cache, where a strand file's hair
    // is placed from points already in memory as fast as the cache is read.
    // At most half the memory the camera's pass is planned to take, and
    // half of what the budget leaves beside it.
    let shadowed = world.shadow_specs.iter().any(Option::is_some);
    let procedural = world
        .hairs
        .iter()
        .position(|h| !matches!(h, HairSource::Groom(_)))
        .map_or(index.start(world.hairs.len()), |g| index.start(g));
    let capacity = strand_cache::MAX_CAPACITY
        .min(estimate.total() / 2)
        .min(budget.saturating_sub(estimate.total()) / 2);
    let mut strands = StrandCache::build(
        world,
        &index,
        if shadowed { u64::MAX } else { procedural },
        capacity,
        options.cancel,
    );
    clock.lap("strands");
    // Shadows first: every light that casts them gets its deep opacity
    // map of the render's hairs, each fragment standing for the factor
    // the image is renormalized with.
    let lighting = shadowed_lighting(
        world,
        &index,
        &strands,
        options.shadow_factor.unwrap_or(plan.rf),
        options.cancel,
    );
    strands.keep_first(procedural);
    clock.lap("shadow maps");
    // Growing the hairs and the lights' maps stop early when cancelled;
    // what they made is then not used.
    if cancelled(options.cancel) {
        return Err(Error::Interrupted);
    }
    let opaque = zbuffer::rasterize(&world.surfaces, cam, &lighting, settings.samples, settings.tile_size);
    clock.lap("surfaces");
    let (adjust, compensation_stats) = if Plan::compensates(plan.compensation, plan.rf) {
        let methods = (plan.compensation, plan.rf);
        let (a, st) = compensation::plan(world, view, &index, &opaque.zbuffer, methods, options.cancel);
        (a, Some(st))
    } else {
        (vec![Adjust::NONE; world.hairs.len()], None)
    };
    clock.lap("compensation");
    if cancelled(options.cancel) {
        return Err(Error::Interrupted);
    }

    let progress = Progress {
        report: options.progress,
        done: AtomicU64::new(0),
        expected: AtomicU64::new(index.total() * (1 + 2 * TILE_PAIR_WORK)),
    };
    // Cells for the radiance of vertices several tiles draw, up to half of
    // what the budget leaves beside the pass's plan and the strand cache.
    let seams = binning::Seams {
        lighting: &lighting,
        capacity: seam_colours::MAX_CAPACITY.min(budget.saturating_sub(estimate.total() + strands.bytes()) / 2),
    };
    let (bins, seams) = binning::bin(
        world,
        &view,
        &index,
        &strands,
        &adjust,
        Some(seams),
        &|k| progress.add(k),
        options.cancel,
    );
    clock.lap("binning");
    if cancelled(options.cancel) {
        return Err(Error::Interrupted);
    }
    progress
        .expected
        .store(index.total() + TILE_PAIR_WORK * bins.pairs, Ordering::Relaxed);

    let pass = TilePass {
        world,
        view,
        index: &index,
        zbuffer: &opaque.zbuffer,
        adjust: &adjust,
        radiance: Radiance::Shaded,
        lighting: &lighting,
        strands: &strands,
        seams: &seams,
        contrast: plan.contrast,
    };
    let hiding = options.hiding.unwrap_or(settings.hiding);
    let first_particle = index.start(world.hairs.len());
    let outputs = composite_tiles(
        &pass,
        &bins,
        TileJob {
            hiding,
            stand_in: plan.stand_in,
            first_particle: first_particle as u32,
            only: options.tiles,
        },
        &progress,
        options.cancel,
    )?;
    clock.lap("tiles");
    let mut assembled = assemble::assemble(&view.grid, &outputs, opaque, settings.background, plan.stand_in);
    drop(outputs);
    assembled.layers.compose(plan.image_rf(), plan.model)?;
    clock.lap("assemble");
    Ok(Render {
        layers: assembled.layers,
        measurements: Measurements {
            hairs: first_particle,
            particles: index.total() - first_particle,
            density: options.density,
            renormalization_factor: plan.rf,
            renormalization_model: plan.model,
            variation_contrast: plan.contrast.kept(),
            hiding,
            compensation: compensation_stats,
            dalpha: assembled.dalpha,
            particle_dalpha: assembled.particle_dalpha,
            pairs: assembled.pairs,
            tiles: assembled.tiles,
            particle_tiles: assembled.particle_tiles,
        },
        shadow_maps: lighting.shadows.clone(),
        phases: clock.laps,
    })
}

/// Wall-clock time of each phase of a render, for `--stats` and the
/// benchmarks; phases that did nothing take no time and are still listed.
struct Phases {
    at: std::time::Instant,
    laps: Vec<(&'static str, f64)>,
}

impl Phases {
    fn start() -> Self {
        Phases {
            at: std::time::Instant::now(),
            laps: Vec::new(),
        }
    }

    /// Ends the phase called `name`.
    fn lap(&mut self, name: &'static str) {
        let now = std::time::Instant::now();
        self.laps.push((name, (now - self.at).as_secs_f64()));
        self.at = now;
    }
}

/// The world's lighting with a deep opacity map for each light whose
/// spec asks for one; optical depths scaled by `rf`.
fn shadowed_lighting(
    world: &World,
    index: &HairIndex,
    strands: &StrandCache,
    rf: f64,
    cancel: Option<&AtomicBool>,
) -> crate::shade::Lighting {
    let mut lighting = world.lighting.clone();
    if world.shadow_specs.iter().all(|s| s.is_none()) {
        return lighting;
    }
    lighting.shadows = world
        .lighting
        .lights
        .iter()
        .enumerate()
        .map(
            |(i, light)| match (world.shadow_specs.get(i).copied().flatten(), light) {
                (Some(spec), light) => crate::shadow::build(
                    world,
                    crate::shadow::LightView::of(light),
                    &spec,
                    index,
                    strands,
                    rf,
                    cancel,
                )
                .map(std::sync::Arc::new),
                (None, _) => None,
            },
        )
        .collect();
    lighting
}

/// How each tile is composited, and which tiles are.
struct TileJob<'a> {
    hiding: Hiding,
    stand_in: Option<(StandIn, f64)>,
    first_particle: u32,
    /// Only these tiles get their hair; `None`: all.
    only: Option<&'a [usize]>,
}

/// Runs the camera's tile passes, heaviest tiles first for load balance;
/// the outputs come back in tile order. A tile left out of `job.only` is
/// composited from no hair.
fn composite_tiles(
    pass: &TilePass,
    bins: &Bins,
    job: TileJob,
    progress: &Progress,
    cancel: Option<&AtomicBool>,
) -> Result<Vec<TileOutput>, Error> {
    let grid = &pass.view.grid;
    let TileJob {
        hiding,
        stand_in,
        first_particle,
        only,
    } = job;
    let mut wanted = vec![only.is_none(); grid.len()];
    for &t in only.unwrap_or(&[]) {
        if let Some(w) = wanted.get_mut(t) {
            *w = true;
        }
    }
    let none: Vec<u32> = Vec::new();
    let pools = TilePools::default();
    let mut order: Vec<usize> = (0..grid.len()).collect();
    order.sort_by_key(|&t| std::cmp::Reverse(if wanted[t] { bins.per_tile[t].len() } else { 0 }));
    let mut outputs: Vec<(usize, TileOutput)> = order
        .par_iter()
        .map(|&t| {
            if cancelled(cancel) {
                return Err(Error::Interrupted);
            }
            let hairs = if wanted[t] { &bins.per_tile[t] } else { &none };
            let mut sink = CameraComposite::new(grid.rect(t), hiding, stand_in, &pools)
                .with_particles_from(first_particle)
                .with_zbuffer(pass.zbuffer);
            pass.run(hairs, grid.rect(t), &mut sink);
            progress.add(TILE_PAIR_WORK * hairs.len() as u64);
            Ok((t, sink.finish()?))
        })
        .collect::<Result<_, Error>>()?;
    outputs.sort_by_key(|(t, _)| *t);
    Ok(outputs.into_iter().map(|(_, o)| o).collect())
}
