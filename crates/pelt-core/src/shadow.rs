//! Deep opacity maps (Kim & Neumann 2001; Yuksel & Keyser 2008) and deep
//! shadow maps (Lokovic & Veach 2000): hair's shadow, from each light,
//! built with pelt's own exact coverage.
//!
//! A distant light gets an orthographic view fitted to the scene's
//! bounds, a point light a perspective frustum around them. The
//! hair is rasterized through that view with the same tile pass the
//! camera uses (coverage only), hidden by a depth map of the opaque
//! surfaces seen from the light. Each texel keeps the depth z₀ of its
//! first hair and either ([`ShadowDepth`]) the optical depth
//! `τ = Σ −ln(1 − δα)` its fragments add in layers of `spacing` beyond z₀,
//! summed front to back, or its fragments themselves in depth order, each
//! with the hair it came from. A point's transmittance toward the light is
//! `e^(−τ(d))`, interpolated linearly across layers (or exact between
//! fragments, its own hair's left out) and bilinearly across texels, and
//! zero behind an opaque surface. With renormalization each fragment stands for RF hairs, as in
//! the image: its coverage becomes RF·δα (the dense pelt's expected
//! transmittance for Poisson-placed hairs, [`StandIn::Expected`]), so a
//! sparse groom casts the dense pelt's shadow.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use glam::DVec3;
use rayon::prelude::*;

use crate::camera::{Camera, Lens};
use crate::coverage::{HairFragment, Outline, PixelRect};
use crate::hide::StandIn;
use crate::render::binning::{self, HairIndex};
use crate::render::strand_cache::StrandCache;
use crate::render::tile_pass::{FragmentSink, Radiance, TilePass};
use crate::render::view::View;
use crate::shade::{Adjust, Light, Seen};
use crate::strand::Contrast;
use crate::world::World;
use crate::zbuffer;

/// How a light's map is made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowSpec {
    /// Texels across (and down).
    pub resolution: u32,
    /// What each texel keeps along the light.
    pub depth: ShadowDepth,
}

/// What a texel of a map keeps along the light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShadowDepth {
    /// A deep opacity map (Kim & Neumann 2001): optical depth in `layers`
    /// layers of `spacing` beyond the texel's first hair. Its memory is
    /// bounded by resolution² × layers; a hair reads it half a layer nearer
    /// the light, so that its own coverage does not shadow it.
    Layers {
        /// Opacity layers along the light.
        layers: u32,
        /// Depth of one layer, world units; `None`: the scene's extent
        /// along the light over four times the layer count.
        spacing: Option<f64>,
    },
    /// A deep shadow map (Lokovic & Veach 2000), uncompressed: the texel's
    /// first `kept` fragments in depth order, each with its optical depth
    /// and the hair it came from, and the rest merged into the last. A
    /// hair is shadowed exactly by the fragments nearer the light than it,
    /// its own left out, and averages the map over the piece of itself that
    /// its shading vertex stands for. Made for hair near a texel wide,
    /// where layers blur one hair's shadow on the next.
    Fragments {
        /// Fragments kept apart per texel.
        kept: u32,
    },
}

impl ShadowSpec {
    /// A deep opacity map's layers unless a scene says otherwise.
    pub const DEFAULT_LAYERS: u32 = 64;

    /// The fragments a deep shadow map's texel keeps apart unless a scene
    /// says otherwise.
    pub const DEFAULT_KEPT: u32 = 16;

    /// 512 texels, 64 layers, spacing from the scene.
    pub const DEFAULT: ShadowSpec = ShadowSpec {
        resolution: 512,
        depth: ShadowDepth::Layers {
            layers: Self::DEFAULT_LAYERS,
            spacing: None,
        },
    };

    /// A deep shadow map's defaults: 2048 texels, 16 fragments kept apart.
    pub const DEEP: ShadowSpec = ShadowSpec {
        resolution: 2048,
        depth: ShadowDepth::Fragments {
            kept: Self::DEFAULT_KEPT,
        },
    };

    /// The most memory its texels' depths may take: 4 bytes a layer, 12 a
    /// kept fragment.
    pub fn max_bytes(&self) -> u64 {
        let per_texel = match self.depth {
            ShadowDepth::Layers { layers, .. } => 4 * layers as u64,
            ShadowDepth::Fragments { kept } => std::mem::size_of::<Entry>() as u64 * kept as u64,
        };
        (self.resolution as u64).pow(2) * per_texel
    }
}

/// One light's deep opacity map (or deep shadow map: [`ShadowDepth`]).
#[derive(Debug)]
pub struct DeepOpacityMap {
    camera: Camera,
    res: usize,
    layers: usize,
    spacing: f64,
    /// 1 / spacing: a lookup multiplies, the division's latency would
    /// stall it.
    per_layer: f64,
    /// Per texel, what a lookup reads first, in one place.
    texels: Vec<Texel>,
    /// What the texels keep along the light.
    depths: Depths,
    /// Depth bias for surfaces against their own depth map.
    bias: f64,
    /// How deep the map reaches along the light: a hot spot's read
    /// ([`Self::seen_transmittance`]) goes no nearer than that.
    reach: f64,
    /// How many hairs each fragment stood for.
    factor: f64,
}

/// The texels' depths, texel i's at `[start..start + len]` of its [`Texel`].
#[derive(Debug)]
enum Depths {
    /// Optical depth up to the end of each layer, for each texel only as
    /// far as its last layer with hair (beyond it the depth stays at that
    /// layer's).
    Layers(Vec<f32>),
    /// Each texel's fragments, nearest the light first.
    Fragments(Vec<Entry>),
}

/// One fragment of a deep shadow map.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Entry {
    /// Along the light.
    depth: f32,
    /// −ln(1 − δα) (or what the texel's fragments beyond the kept ones add).
    tau: f32,
    /// The hair (or particle) it came from; [`MERGED`] for the merged rest.
    hair: u32,
}

/// The hair of a texel's merged fragments: none.
const MERGED: u32 = u32::MAX;

/// The fragments of a texel's `entries` nearer the light than `d`, those of
/// hair `own` left out.
#[inline]
fn nearer(entries: &[Entry], d: f64, own: Option<u32>) -> impl Iterator<Item = &Entry> {
    entries
        .iter()
        .take_while(move |e| (e.depth as f64) < d)
        .filter(move |e| Some(e.hair) != own)
}

/// A transmittance and a per-channel one, averaged together along a span
/// ([`DeepOpacityMap::span_mean`]).
#[derive(Clone, Copy, Default)]
struct Both(f64, DVec3);

impl std::ops::Add for Both {
    type Output = Both;
    fn add(self, o: Both) -> Both {
        Both(self.0 + o.0, self.1 + o.1)
    }
}

impl std::ops::Mul<f64> for Both {
    type Output = Both;
    fn mul(self, k: f64) -> Both {
        Both(self.0 * k, self.1 * k)
    }
}

impl std::ops::Div<f64> for Both {
    type Output = Both;
    fn div(self, k: f64) -> Both {
        Both(self.0 / k, self.1 / k)
    }
}

/// A tile of a map as its pass leaves it: its rectangle, each texel's first
/// depth and count of layers (or fragments), and what they keep, texel
/// after texel.
type CompactTile<D> = (PixelRect, Vec<f32>, Vec<u16>, Vec<D>);

/// One texel of a map.
#[derive(Clone, Copy, Debug)]
struct Texel {
    /// Depth of its first hair; +inf where there is none.
    z0: f32,
    /// Nearest opaque depth; +inf where none.
    opaque: f32,
    /// Where its layers start in the map's optical depths, and how many.
    start: u32,
    len: u32,
}

/// Where a light's map looks from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightView {
    /// A distant light travelling along this direction: an orthographic
    /// view fitted to the scene.
    Distant(DVec3),
    /// A point light here: a perspective frustum fitted to the scene's
    /// bounding sphere. A light inside that sphere gets no map (it would
    /// need a cube of them).
    Point(DVec3),
}

impl LightView {
    /// The view a light's map is made from.
    pub fn of(light: &Light) -> LightView {
        match light {
            Light::Distant { direction, .. } => LightView::Distant(*direction),
            Light::Point { position, .. } => LightView::Point(*position),
        }
    }
}

/// The view of a light, fitted to the world, and the scene's extent.
fn light_camera(world: &World, light: LightView, res: u32) -> Option<(Camera, f64)> {
    let (lo, hi) = world.bounds();
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let centre = 0.5 * (lo + hi);
    let radius = 0.5 * (hi - lo).length() * 1.01 + 1e-9;
    let (position, lens) = match light {
        LightView::Distant(direction) => {
            let dir = direction.try_normalize()?;
            (
                centre - dir * (2.0 * radius + 1.0),
                Lens::Orthographic { width: 2.0 * radius },
            )
        }
        LightView::Point(position) => {
            let dist = (centre - position).length();
            if dist <= radius {
                return None;
            }
            let fov_y = (2.0 * (radius / dist).asin()).min(170f64.to_radians());
            (position, Lens::Perspective { fov_y })
        }
    };
    let up = (centre - position).try_normalize()?.any_orthonormal_vector();
    let cam = Camera::look_at(position, centre, up, lens, res, res).ok()?;
    Some((cam, 2.0 * radius))
}

/// One tile's fragments from the light: texel and entry.
struct Collect {
    frags: Vec<(u32, Entry)>,
    /// The hairs each fragment stands for.
    rf: f64,
}

impl FragmentSink for Collect {
    fn fragment(&mut self, hair: u32, f: &HairFragment, _outline: &[Outline]) {
        // Each fragment stands in with coverage RF·δα, as in the image
        // (`StandIn::Expected`): the Poisson-placed dense pelt's expected
        // transmittance, where the power (1 − δα)^RF would be too light.
        let dalpha = StandIn::Expected.dalpha(f.dalpha, self.rf);
        let tau = -(-dalpha.min(1.0 - 1e-12)).ln_1p();
        let entry = Entry {
            depth: f.depth as f32,
            tau: tau as f32,
            hair,
        };
        self.frags.push((f.pixel, entry));
    }
}

/// Builds the map of a light over the hairs of `index` (the render's,
/// density included); each fragment stands in with coverage `rf`·δα.
/// `None` for a point light inside the scene's bounds, and when `cancel`
/// turns true before the map is done (its tiles not yet begun are
/// skipped: a map of many hairs takes seconds).
pub fn build(
    world: &World,
    light: LightView,
    spec: &ShadowSpec,
    index: &HairIndex,
    strands: &StrandCache,
    rf: f64,
    cancel: Option<&AtomicBool>,
) -> Option<DeepOpacityMap> {
    let (camera, extent) = light_camera(world, light, spec.resolution.max(1))?;
    let res = camera.width as usize;
    let (layers, spacing, reach) = match spec.depth {
        ShadowDepth::Layers { layers, spacing } => {
            let layers = layers.max(1) as usize;
            let spacing = spacing.unwrap_or(extent / (4.0 * layers as f64)).max(1e-12);
            (layers, spacing, 4.0 * layers as f64 * spacing)
        }
        // A spacing as thin as f32 depths resolve at the scene's extent:
        // what separates a fragment from the point it shadows.
        ShadowDepth::Fragments { kept } => (kept.max(1) as usize, (extent * 1e-6).max(1e-12), extent),
    };
    let tile = world.settings.tile_size;
    let view = View::new(&camera, tile);
    let opaque = zbuffer::rasterize(&world.surfaces, &camera, &world.lighting, 1, tile);
    let adjust = vec![Adjust::NONE; world.hairs.len()];
    let (bins, seams) = binning::bin(world, &view, index, strands, &adjust, None, &|_| {}, cancel);
    let pass = TilePass {
        world,
        view,
        index,
        zbuffer: &opaque.zbuffer,
        adjust: &adjust,
        radiance: Radiance::CoverageOnly,
        lighting: &world.lighting,
        strands,
        seams: &seams,
        // A light's view takes coverage alone.
        contrast: Contrast::NONE,
    };
    let grid = view.grid;
    let collect = |t: usize| {
        let rect = grid.rect(t);
        let mut sink = Collect { frags: Vec::new(), rf };
        if !crate::render::cancelled(cancel) {
            pass.run(&bins.per_tile[t], rect, &mut sink);
        }
        (rect, sink.frags)
    };
    let texels: Vec<Texel> = opaque
        .z
        .iter()
        .map(|&o| Texel {
            z0: f32::INFINITY,
            opaque: o,
            start: 0,
            len: 0,
        })
        .collect();
    let (texels, depths) = match spec.depth {
        ShadowDepth::Layers { .. } => {
            let tiles: Vec<_> = (0..grid.len())
                .into_par_iter()
                .map(|t| {
                    let (rect, frags) = collect(t);
                    layered_tile(rect, &frags, layers, spacing)
                })
                .collect();
            let (texels, tau) = assemble(texels, res, tiles);
            (texels, Depths::Layers(tau))
        }
        ShadowDepth::Fragments { kept } => {
            let tiles: Vec<_> = (0..grid.len())
                .into_par_iter()
                .map(|t| {
                    let (rect, frags) = collect(t);
                    listed_tile(rect, frags, kept.max(1) as usize)
                })
                .collect();
            let (texels, entries) = assemble(texels, res, tiles);
            (texels, Depths::Fragments(entries))
        }
    };
    if crate::render::cancelled(cancel) {
        return None;
    }
    Some(DeepOpacityMap {
        bias: 2.0 * extent / res as f64,
        camera,
        res,
        layers,
        spacing,
        per_layer: 1.0 / spacing,
        reach,
        texels,
        depths,
        factor: rf,
    })
}

/// One tile's texels as layers: each texel's first hair's depth, and the
/// optical depths up to each of its layers, kept up to the last layer with
/// hair.
fn layered_tile(rect: PixelRect, frags: &[(u32, Entry)], layers: usize, spacing: f64) -> CompactTile<f32> {
    let n = rect.width() * rect.height();
    let mut z0 = vec![f32::INFINITY; n];
    for (px, e) in frags {
        let z = &mut z0[*px as usize];
        *z = z.min(e.depth);
    }
    let mut tau = vec![0.0f32; n * layers];
    // Each texel's layers in use: up to the last that adds any.
    let mut lens = vec![0u16; n];
    for (px, e) in frags {
        let px = *px as usize;
        let u = ((e.depth - z0[px]) as f64 / spacing).max(0.0);
        let k = (u as usize).min(layers - 1);
        tau[px * layers + k] += e.tau;
        if e.tau > 0.0 {
            let used = &mut lens[px];
            *used = (*used).max(k as u16 + 1);
        }
    }
    // Prefix sums: optical depth up to the end of each layer, kept up to
    // the last layer that adds any.
    let mut kept = Vec::new();
    for px in 0..n {
        let row = &mut tau[px * layers..(px + 1) * layers];
        let used = lens[px] as usize;
        for k in 1..used {
            row[k] += row[k - 1];
        }
        kept.extend_from_slice(&row[..used]);
    }
    (rect, z0, lens, kept)
}

/// One tile's texels as fragment lists: each texel's fragments nearest the
/// light first (ties in the order the pass made them, hair by hair), the
/// first `kept` apart and the rest merged into the last kept.
fn listed_tile(rect: PixelRect, mut frags: Vec<(u32, Entry)>, kept: usize) -> CompactTile<Entry> {
    let n = rect.width() * rect.height();
    // Stable: equal depths keep the pass's order, whatever the threads.
    frags.sort_by(|(pa, a), (pb, b)| pa.cmp(pb).then(a.depth.total_cmp(&b.depth)));
    let mut z0 = vec![f32::INFINITY; n];
    let mut lens = vec![0u16; n];
    let mut out: Vec<Entry> = Vec::with_capacity(frags.len().min(n * kept));
    for (px, e) in frags {
        let px = px as usize;
        if lens[px] == 0 {
            z0[px] = e.depth;
        }
        if (lens[px] as usize) < kept {
            out.push(e);
            lens[px] += 1;
        } else {
            // `out`'s last entry is this texel's last kept: texels come in
            // order.
            let last = out.last_mut().expect("a texel at its limit has entries");
            (last.tau, last.hair) = (last.tau + e.tau, MERGED);
        }
    }
    (rect, z0, lens, out)
}

/// The map's texels with each tile's first depths and depths put in place,
/// texel after texel.
fn assemble<D: Copy>(mut texels: Vec<Texel>, res: usize, tiles: Vec<CompactTile<D>>) -> (Vec<Texel>, Vec<D>) {
    let mut depths = Vec::with_capacity(tiles.iter().map(|t| t.3.len()).sum());
    for (rect, tz, lens, kept) in tiles {
        let w = rect.width();
        let mut from = 0usize;
        for y in rect.y0..rect.y1 {
            for x in rect.x0..rect.x1 {
                let local = (y - rect.y0) as usize * w + (x - rect.x0) as usize;
                let global = y as usize * res + x as usize;
                let l = lens[local] as usize;
                let t = &mut texels[global];
                (t.z0, t.start, t.len) = (tz[local], depths.len() as u32, l as u32);
                depths.extend_from_slice(&kept[from..from + l]);
                from += l;
            }
        }
    }
    (texels, depths)
}

impl DeepOpacityMap {
    /// The light's view.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// How many hairs each of its fragments stands for: the render's
    /// renormalization factor, or `--shadow-factor`.
    pub fn factor(&self) -> f64 {
        self.factor
    }

    /// Texels across (and down).
    pub fn resolution(&self) -> usize {
        self.res
    }

    /// Opacity layers along the light; for a deep shadow map, the
    /// fragments each texel keeps apart.
    pub fn layers(&self) -> usize {
        self.layers
    }

    /// Whether it is a deep shadow map, which keeps fragments
    /// ([`ShadowDepth::Fragments`]), rather than layers.
    pub fn keeps_fragments(&self) -> bool {
        matches!(self.depths, Depths::Fragments(_))
    }

    /// What [`Self::layers`] counts, in words for a caption: "layers", or
    /// "kept fragments" for a deep shadow map.
    pub fn layers_named(&self) -> &'static str {
        if self.keeps_fragments() {
            "kept fragments"
        } else {
            "layers"
        }
    }

    /// The opacity `1 − e^(−τ)` of the hair within the first `layers`
    /// layers (or kept fragments) of each texel (all of them when `layers`
    /// is the count or more), row-major from the top: how much of the light
    /// the hair nearer than that takes. 0 where a texel has no hair.
    pub fn opacity(&self, layers: usize) -> Vec<f64> {
        let k = layers.clamp(1, self.layers) - 1;
        (0..self.res * self.res)
            .map(|i| -(-self.texel_layer(&self.texels[i], k)).exp_m1())
            .collect()
    }

    /// Optical depth of texel `t` up to the end of layer (or kept fragment)
    /// `k`: its last one's beyond it, 0 where it has none.
    #[inline]
    fn texel_layer(&self, t: &Texel, k: usize) -> f64 {
        let (start, len) = (t.start as usize, t.len as usize);
        if len == 0 {
            return 0.0;
        }
        match &self.depths {
            Depths::Layers(tau) => tau[start + k.min(len - 1)] as f64,
            Depths::Fragments(e) => e[start..start + (k + 1).min(len)].iter().map(|e| e.tau as f64).sum(),
        }
    }

    /// Optical depth of texel `t` at depth `d`: between layers linear, or
    /// the fragments nearer than `d`, those of hair `own` left out.
    #[inline]
    fn tau_at(&self, t: &Texel, d: f64, own: Option<u32>) -> f64 {
        let z0 = t.z0 as f64;
        if d.is_nan() || d <= z0 || t.len == 0 {
            return 0.0;
        }
        let (start, len) = (t.start as usize, t.len as usize);
        match &self.depths {
            Depths::Layers(tau) => {
                let layer = |k: usize| tau[start + k.min(len - 1)] as f64;
                let u = (d - z0) * self.per_layer;
                let k = u as usize;
                if k >= self.layers {
                    return layer(self.layers - 1);
                }
                let before = if k == 0 { 0.0 } else { layer(k - 1) };
                before + (layer(k) - before) * (u - k as f64)
            }
            Depths::Fragments(entries) => {
                nearer(&entries[start..start + len], d, own).fold(0.0, |a, e| a + e.tau as f64)
            }
        }
    }

    /// Whether texel `t` lets light through to depth `opaque`: no opaque
    /// surface lies nearer (by more than the bias).
    #[inline(always)]
    fn clear_to(&self, t: &Texel, opaque: f64) -> bool {
        opaque <= t.opaque as f64 + self.bias
    }

    /// Optical depth of texel `i` at depth `d`, or `None` behind an opaque
    /// surface (by more than the bias).
    #[inline(always)]
    fn texel_tau(&self, i: usize, d: f64) -> Option<f64> {
        self.texel_tau_apart(i, d, d, None)
    }

    /// As [`Self::texel_tau`], with the opaque surfaces tested at depth
    /// `opaque` and the hair's optical depth read at `d`, hair `own`'s
    /// fragments left out.
    #[inline(always)]
    fn texel_tau_apart(&self, i: usize, opaque: f64, d: f64, own: Option<u32>) -> Option<f64> {
        let t = &self.texels[i];
        self.clear_to(t, opaque).then(|| self.tau_at(t, d, own))
    }

    /// The transmittance an optical depth (or an opaque surface) leaves.
    #[inline]
    fn transmit(tau: Option<f64>) -> f64 {
        match tau {
            None => 0.0,
            Some(0.0) => 1.0,
            Some(tau) => (-tau).exp(),
        }
    }

    /// Transmittance of texel `i` at depth `d`: the hair's, and zero behind
    /// an opaque surface (by more than the bias).
    fn texel(&self, i: usize, d: f64) -> f64 {
        Self::transmit(self.texel_tau(i, d))
    }

    /// Transmittance of texel (x, y) at depth `depth` along the light,
    /// without interpolation across texels.
    pub fn texel_transmittance(&self, x: usize, y: usize, depth: f64) -> f64 {
        self.texel(y.min(self.res - 1) * self.res + x.min(self.res - 1), depth)
    }

    /// Transmittance toward the light at world point `p`.
    pub fn transmittance(&self, p: DVec3) -> f64 {
        self.transmittance_apart(p, 0.0, 0.0, None)
    }

    /// How much nearer the light than its own depth a hair reads the map,
    /// so that its own coverage does not shadow it: half a layer (a layer
    /// spreads its optical depth evenly over its depth, so read at its own
    /// depth a hair would be shadowed by part of its own coverage, which
    /// lies in the same texels at the same depth: by half of it on average,
    /// and more as texels shrink toward the hair's width); in a deep shadow
    /// map, where its own fragments are left out by name, the thinnest
    /// depth the map resolves.
    fn own_bias(&self) -> f64 {
        match self.depths {
            Depths::Layers(_) => SELF_BIAS_LAYERS * self.spacing,
            Depths::Fragments(_) => self.spacing,
        }
    }

    /// Transmittance toward the light at a point `p` of a hair (or a
    /// particle), from the other hairs and particles, read [`Self::own_bias`]
    /// nearer the light. Read half a layer nearer, a layered map leaves on
    /// average an eighth of the hair's own coverage in and half a layer's
    /// worth of the others out; against Mitsuba's ray-traced shadows on
    /// dense fur this is within 3 % at the default 64 layers, and 9 % dark
    /// without it (BENCHMARKS.md, "Hair against Mitsuba 3").
    pub fn fibre_transmittance(&self, p: DVec3) -> f64 {
        let own = self.own_bias();
        self.transmittance_apart(p, own, own, None)
    }

    /// As [`Self::fibre_transmittance`], at a point `p` of a hair or a
    /// particle that the camera sees as `seen`, with `to_light` the unit
    /// vector toward the light. The camera's compositing has already
    /// weighed the point by how much of its pixel is clear in front of it;
    /// where the light comes from near the camera, its ray runs through
    /// that same clear space for a while, and what lies there must not
    /// shadow the point a second time (the hot spot of fur and foliage: lit
    /// from the eye, whatever the eye sees is lit). The light's ray stays
    /// within a pixel's width `w` of the camera's for a distance of about
    /// `w·cot φ`, φ the angle between them, so the map is read
    /// [`HOT_SPOT_PIXELS`]`·w·cot φ` nearer the light when that is more
    /// than [`Self::own_bias`] (for the hair in the map only: opaque
    /// surfaces are tested at the own bias, as for any hair). With the
    /// light along the view on dense fur this takes the error against
    /// Mitsuba's ray-traced shadows from −9 % to within 1 %, and leaves a
    /// light 50° off the view, or behind the fur, as it was (BENCHMARKS.md,
    /// "Hair against Mitsuba 3").
    ///
    /// A deep shadow map leaves out the fragments of `seen.hair`, and
    /// averages itself over `seen.span`, the piece of the hair the point
    /// stands for: a hair's shadow on its neighbour is a texel or two wide
    /// there, and one point would catch it or miss it whole.
    pub fn seen_transmittance(&self, p: DVec3, to_light: DVec3, seen: Seen) -> f64 {
        let (own, hair) = self.seen_biases(to_light, seen);
        match (&self.depths, seen.span) {
            (Depths::Fragments(_), Some(span)) => {
                self.span_mean(p, span, |q| self.transmittance_apart(q, own, hair, seen.object))
            }
            (Depths::Fragments(_), None) => self.transmittance_apart(p, own, hair, seen.object),
            (Depths::Layers(_), _) => self.transmittance_apart(p, own, hair, None),
        }
    }

    /// For a deep shadow map, [`Self::seen_transmittance`] and, in the same
    /// pass over the fragments, what it would be if each hair crossed on
    /// the way passed on the share `1 − loss` of the light it meets (per
    /// channel) instead of none: `Π (1 − loss·δα)` over the fragments nearer
    /// the light, with `δα = 1 − e^(−τ)` each. Dual scattering's forward
    /// light ([`crate::dual_scattering`]) is the difference. A layered map,
    /// whose layers merge many thin fragments, answers `None`, and its
    /// `e^(−τ·loss)` serves (the same for fragments of small δα, and far
    /// lighter for one hair that covers its texel: counted as infinitely
    /// many crossings, it would pass nothing on).
    pub fn seen_forward(&self, p: DVec3, to_light: DVec3, seen: Seen, loss: DVec3) -> Option<(f64, DVec3)> {
        let Depths::Fragments(entries) = &self.depths else {
            return None;
        };
        let (own, hair) = self.seen_biases(to_light, seen);
        // The arithmetic of `transmittance_apart`, term for term, so that
        // the first is `seen_transmittance`'s to the bit.
        let at = |q: DVec3| {
            let Some((depth, texels, weights)) = self.footprint(q) else {
                return Both(1.0, DVec3::ONE);
            };
            let (opaque, d) = (depth - own, depth - hair);
            let (mut t, mut through) = (0.0, DVec3::ZERO);
            for (&i, w) in texels.iter().zip(weights) {
                let texel = &self.texels[i];
                if !self.clear_to(texel, opaque) {
                    continue;
                }
                // The product itself, not through logarithms (three
                // `ln_1p` a fragment and three `exp` a texel, a third of a
                // render lit through a deep map): its factors lie in
                // [0, 1], and a product of them loses no more than a few
                // ulps however many there are.
                let (mut tau, mut passed) = (0.0, DVec3::ONE);
                let (start, len) = (texel.start as usize, texel.len as usize);
                for e in nearer(&entries[start..start + len], d, seen.object) {
                    tau += e.tau as f64;
                    let dalpha = -(-(e.tau as f64)).exp_m1();
                    passed *= DVec3::ONE - (loss * dalpha).min(DVec3::ONE);
                }
                t += w * Self::transmit(Some(tau));
                through += passed * w;
            }
            Both(t, through)
        };
        let Both(t, through) = match seen.span {
            Some(span) => self.span_mean(p, span, at),
            None => at(p),
        };
        Some((t, through))
    }

    /// The depths nearer the light than its own at which a point the camera
    /// sees as `seen` tests the opaque surfaces and reads the hair: its own
    /// bias, and that or the hot spot's, whichever is more. Only hair is
    /// read nearer: a surface is no cloud of gaps, and the camera seeing a
    /// point near it says nothing of what the surface hides from the light
    /// (reading it nearer would draw its shadow's edge as a seam across the
    /// hair at its roots).
    fn seen_biases(&self, to_light: DVec3, seen: Seen) -> (f64, f64) {
        let own = self.own_bias();
        (own, own.max(self.hot_spot(to_light, seen)))
    }

    /// How much nearer the light than [`Self::own_bias`] a point the camera
    /// sees as `seen` reads the hair of the map ([`Self::seen_transmittance`]).
    fn hot_spot(&self, to_light: DVec3, seen: Seen) -> f64 {
        let c = to_light.dot(seen.to_eye);
        if c > 0.0 && seen.pixel > 0.0 {
            // cot φ, capped where the light is on the view ray: read from in
            // front of the whole map.
            let cot = c / (1.0 - c * c).max(1e-12).sqrt();
            (HOT_SPOT_PIXELS * seen.pixel * cot).min(self.reach)
        } else {
            0.0
        }
    }

    /// The mean of `f` along the piece of a hair from `span[0]` through `p`
    /// to `span[1]`, by the midpoint rule on each half, about a texel apart
    /// (at most [`SPAN_TAPS`] a half); `f(p)` where the piece has no length.
    fn span_mean<T>(&self, p: DVec3, span: [DVec3; 2], f: impl Fn(DVec3) -> T) -> T
    where
        T: Default + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T> + std::ops::Div<f64, Output = T>,
    {
        let at = |q: DVec3| self.camera.project(q).map(|r| r.xy);
        let Some(centre) = at(p) else {
            return f(p);
        };
        let (mut sum, mut length) = (T::default(), 0.0);
        for end in span {
            let l = (end - p).length();
            if !(l > 0.0 && l.is_finite()) {
                continue;
            }
            let texels = at(end).map_or(1.0, |e| (e - centre).length());
            let n = (texels.ceil() as usize).clamp(1, SPAN_TAPS);
            for j in 0..n {
                sum = sum + f(p.lerp(end, (j as f64 + 0.5) / n as f64)) * (l / n as f64);
            }
            length += l;
        }
        if length > 0.0 {
            sum / length
        } else {
            f(p)
        }
    }

    /// How much hair lies behind `p` as seen from the light, more than a
    /// layer beyond it (its own coverage lies in its own layer; in a deep
    /// shadow map, `own`'s fragments are left out by name): the coverage
    /// `1 − e^(−τ)` of what is farther from the light, bilinear across
    /// texels. Backscattered light comes from there
    /// ([`crate::dual_scattering`]): a lone hair has none.
    pub fn behind(&self, p: DVec3, own: Option<u32>) -> f64 {
        let Some((depth, texels, weights)) = self.footprint(p) else {
            return 0.0;
        };
        let d = depth + self.spacing;
        let cover = |i: usize| {
            let t = &self.texels[i];
            if t.len == 0 {
                return 0.0;
            }
            let all = match own {
                Some(_) if self.keeps_fragments() => self.tau_at(t, f64::INFINITY, own),
                _ => self.texel_layer(t, self.layers - 1),
            };
            let beyond = all - self.tau_at(t, d, own);
            -(-beyond.max(0.0)).exp_m1()
        };
        texels
            .iter()
            .zip(weights)
            .map(|(&i, w)| w * cover(i))
            .fold(0.0, |a, b| a + b)
    }

    /// Transmittance at `p` from the opaque surfaces more than `opaque_bias`
    /// nearer the light than it and the hair more than `hair_bias` nearer,
    /// hair `own`'s fragments left out.
    fn transmittance_apart(&self, p: DVec3, opaque_bias: f64, hair_bias: f64, own: Option<u32>) -> f64 {
        // Outside the map nothing casts a shadow.
        let Some((depth, texels, weights)) = self.footprint(p) else {
            return 1.0;
        };
        let (opaque, depth) = (depth - opaque_bias, depth - hair_bias);
        // All four texels' optical depths first, then the exponentials:
        // their memory reads overlap instead of waiting on each other.
        let taus = texels.map(|i| self.texel_tau_apart(i, opaque, depth, own));
        taus.into_iter()
            .zip(weights)
            .map(|(tau, w)| w * Self::transmit(tau))
            .fold(0.0, |a, b| a + b)
    }

    /// The four texels around `p`'s place in the map (clamped at its
    /// edges) and their bilinear weights, with `p`'s depth along the light;
    /// `None` where `p` projects outside the map.
    #[inline]
    fn footprint(&self, p: DVec3) -> Option<(f64, [usize; 4], [f64; 4])> {
        let r = self.camera.project(p)?;
        let n = self.res as f64;
        let (fx, fy) = (r.xy.x - 0.5, r.xy.y - 0.5);
        if !(fx > -1.0 && fy > -1.0 && fx < n && fy < n) {
            return None;
        }
        let (x0, y0) = (fx.floor(), fy.floor());
        let (wx, wy) = (fx - x0, fy - y0);
        let clamp = |v: f64| (v.max(0.0) as usize).min(self.res - 1);
        let (row0, row1) = (clamp(y0) * self.res, clamp(y0 + 1.0) * self.res);
        let (col0, col1) = (clamp(x0), clamp(x0 + 1.0));
        Some((
            r.depth,
            [row0 + col0, row0 + col1, row1 + col0, row1 + col1],
            [(1.0 - wx) * (1.0 - wy), wx * (1.0 - wy), (1.0 - wx) * wy, wx * wy],
        ))
    }
}

/// How much nearer the light a hair reads a layered map, in layers: see
/// [`DeepOpacityMap::fibre_transmittance`].
pub const SELF_BIAS_LAYERS: f64 = 0.5;

/// The most points a deep shadow map is read at along each half of the
/// piece of hair a shading vertex stands for
/// ([`DeepOpacityMap::seen_transmittance`]).
pub const SPAN_TAPS: usize = 4;

/// How many pixel widths times cot φ (φ between the light and the view)
/// a point the camera sees reads the map nearer the light: see
/// [`DeepOpacityMap::seen_transmittance`]. Measured on dense fur against
/// Mitsuba with the light along the view: 0.5 leaves it 3.4 % dark, 1 makes
/// it 3.4 % bright, 0.7 is within 1 % for brown and blond hair and keeps a
/// light 50° off the view within 3 %.
pub const HOT_SPOT_PIXELS: f64 = 0.7;

/// The maps of every light that asks for one, in the lights' order.
pub type Maps = Vec<Option<Arc<DeepOpacityMap>>>;
