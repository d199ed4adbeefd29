//! Deep opacity maps (Kim & Neumann 2001; Yuksel & Keyser 2008): hair's
//! shadow, from each distant light, built with pelt's own exact coverage.
//!
//! A distant light gets an orthographic view fitted to the scene's
//! bounds, a point light a perspective frustum around them. The
//! hair is rasterized through that view with the same tile pass the
//! camera uses (coverage only), hidden by a depth map of the opaque
//! surfaces seen from the light. Each texel keeps the depth z₀ of its
//! first hair and the optical depth `τ = Σ −ln(1 − δα)` its fragments add
//! in layers of `spacing` beyond z₀, summed front to back. A point's
//! transmittance toward the light is `e^(−τ(d))`, interpolated linearly
//! across layers and bilinearly across texels, and zero behind an opaque
//! surface. With renormalization each fragment stands for RF hairs, as in
//! the image: its coverage becomes RF·δα (the dense pelt's expected
//! transmittance for Poisson-placed hairs, [`StandIn::Expected`]), so a
//! sparse groom casts the dense pelt's shadow.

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
use crate::world::World;
use crate::zbuffer;

/// How a light's map is made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowSpec {
    /// Texels across (and down).
    pub resolution: u32,
    /// Opacity layers along the light.
    pub layers: u32,
    /// Depth of one layer, world units; `None`: the scene's extent along
    /// the light over four times the layer count.
    pub spacing: Option<f64>,
}

impl ShadowSpec {
    /// 512 texels, 64 layers, spacing from the scene.
    pub const DEFAULT: ShadowSpec = ShadowSpec {
        resolution: 512,
        layers: 64,
        spacing: None,
    };
}

/// One light's deep opacity map.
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
    /// Optical depth up to the end of each layer, for each texel only as
    /// far as its last layer with hair (beyond it the depth stays at that
    /// layer's): texel i's layers are `tau[start..start + len]` of its
    /// [`Texel`].
    tau: Vec<f32>,
    /// Depth bias for surfaces against their own depth map.
    bias: f64,
    /// How many hairs each fragment stood for.
    factor: f64,
}

/// A tile of a map as its pass leaves it: its rectangle, each texel's first
/// depth and layer count, and the kept optical depths, texel after texel.
type CompactTile = (PixelRect, Vec<f32>, Vec<u16>, Vec<f32>);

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

/// One tile's fragments from the light: texel, depth, optical depth.
struct Collect {
    frags: Vec<(u32, f32, f32)>,
    /// The hairs each fragment stands for.
    rf: f64,
}

impl FragmentSink for Collect {
    fn fragment(&mut self, _hair: u32, f: &HairFragment, _outline: &[Outline]) {
        // Each fragment stands in with coverage RF·δα, as in the image
        // (`StandIn::Expected`): the Poisson-placed dense pelt's expected
        // transmittance, where the power (1 − δα)^RF would be too light.
        let dalpha = StandIn::Expected.dalpha(f.dalpha, self.rf);
        let tau = -(-dalpha.min(1.0 - 1e-12)).ln_1p();
        self.frags.push((f.pixel, f.depth as f32, tau as f32));
    }
}

/// Builds the map of a light over the hairs of `index` (the render's,
/// density included); each fragment stands in with coverage `rf`·δα.
/// `None` for a point light inside the scene's bounds.
pub fn build(
    world: &World,
    light: LightView,
    spec: &ShadowSpec,
    index: &HairIndex,
    strands: &StrandCache,
    rf: f64,
) -> Option<DeepOpacityMap> {
    let (camera, extent) = light_camera(world, light, spec.resolution.max(1))?;
    let res = camera.width as usize;
    let layers = spec.layers.max(1) as usize;
    let spacing = spec.spacing.unwrap_or(extent / (4.0 * layers as f64)).max(1e-12);
    let tile = world.settings.tile_size;
    let view = View::new(&camera, tile);
    let opaque = zbuffer::rasterize(&world.surfaces, &camera, &world.lighting, 1, tile);
    let bins = binning::bin(world, &view, index, strands, &|_| {}, None);
    let adjust = vec![Adjust::NONE; world.hairs.len()];
    let pass = TilePass {
        world,
        view,
        index,
        zbuffer: &opaque.zbuffer,
        adjust: &adjust,
        radiance: Radiance::CoverageOnly,
        lighting: &world.lighting,
        strands,
    };
    let grid = view.grid;
    // Each tile's texels, compacted: the first hair's depth, and the
    // optical depths up to each texel's last layer with hair.
    let tiles: Vec<CompactTile> = (0..grid.len())
        .into_par_iter()
        .map(|t| {
            let rect = grid.rect(t);
            let mut sink = Collect { frags: Vec::new(), rf };
            pass.run(&bins.per_tile[t], rect, &mut sink);
            let n = rect.width() * rect.height();
            let mut z0 = vec![f32::INFINITY; n];
            for &(px, d, _) in &sink.frags {
                let z = &mut z0[px as usize];
                *z = z.min(d);
            }
            let mut tau = vec![0.0f32; n * layers];
            // Each texel's layers in use: up to the last that adds any.
            let mut lens = vec![0u16; n];
            for &(px, d, a) in &sink.frags {
                let u = ((d - z0[px as usize]) as f64 / spacing).max(0.0);
                let k = (u as usize).min(layers - 1);
                tau[px as usize * layers + k] += a;
                if a > 0.0 {
                    let used = &mut lens[px as usize];
                    *used = (*used).max(k as u16 + 1);
                }
            }
            // Prefix sums: optical depth up to the end of each layer, kept
            // up to the last layer that adds any.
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
        })
        .collect();
    let mut texels: Vec<Texel> = opaque
        .z
        .iter()
        .map(|&o| Texel {
            z0: f32::INFINITY,
            opaque: o,
            start: 0,
            len: 0,
        })
        .collect();
    let mut tau = Vec::with_capacity(tiles.iter().map(|t| t.3.len()).sum());
    for (rect, tz, lens, kept) in tiles {
        let w = rect.width();
        let mut from = 0usize;
        for y in rect.y0..rect.y1 {
            for x in rect.x0..rect.x1 {
                let local = (y - rect.y0) as usize * w + (x - rect.x0) as usize;
                let global = y as usize * res + x as usize;
                let l = lens[local] as usize;
                let t = &mut texels[global];
                (t.z0, t.start, t.len) = (tz[local], tau.len() as u32, l as u32);
                tau.extend_from_slice(&kept[from..from + l]);
                from += l;
            }
        }
    }
    Some(DeepOpacityMap {
        bias: 2.0 * extent / res as f64,
        camera,
        res,
        layers,
        spacing,
        per_layer: 1.0 / spacing,
        texels,
        tau,
        factor: rf,
    })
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

    /// Opacity layers along the light.
    pub fn layers(&self) -> usize {
        self.layers
    }

    /// The opacity `1 − e^(−τ)` of the hair within the first `layers`
    /// layers of each texel (all of them when `layers` is the count or
    /// more), row-major from the top: how much of the light the hair nearer
    /// than that takes. 0 where a texel has no hair.
    pub fn opacity(&self, layers: usize) -> Vec<f64> {
        let k = layers.clamp(1, self.layers) - 1;
        (0..self.res * self.res)
            .map(|i| -(-self.layer_tau(i, k)).exp_m1())
            .collect()
    }

    /// Optical depth of texel `i` up to the end of layer `k`.
    #[inline]
    fn layer_tau(&self, i: usize, k: usize) -> f64 {
        self.texel_layer(&self.texels[i], k)
    }

    /// Optical depth of texel `t` up to the end of layer `k`: its last
    /// kept layer's beyond it, 0 where it has none.
    #[inline]
    fn texel_layer(&self, t: &Texel, k: usize) -> f64 {
        match t.len as usize {
            0 => 0.0,
            l => self.tau[t.start as usize + k.min(l - 1)] as f64,
        }
    }

    /// Optical depth of texel `t` (with its layers) at depth `d`.
    #[inline]
    fn tau_at(&self, t: &Texel, d: f64) -> f64 {
        let z0 = t.z0 as f64;
        if d.is_nan() || d <= z0 || t.len == 0 {
            return 0.0;
        }
        let layer = |k: usize| self.texel_layer(t, k);
        let u = (d - z0) * self.per_layer;
        let k = u as usize;
        if k >= self.layers {
            return layer(self.layers - 1);
        }
        let before = if k == 0 { 0.0 } else { layer(k - 1) };
        before + (layer(k) - before) * (u - k as f64)
    }

    /// Optical depth of texel `i` at depth `d`, or `None` behind an opaque
    /// surface (by more than the bias).
    #[inline(always)]
    fn texel_tau(&self, i: usize, d: f64) -> Option<f64> {
        self.texel_tau_apart(i, d, d)
    }

    /// As [`Self::texel_tau`], with the opaque surfaces tested at depth
    /// `opaque` and the hair's optical depth read at `d`.
    #[inline(always)]
    fn texel_tau_apart(&self, i: usize, opaque: f64, d: f64) -> Option<f64> {
        let t = &self.texels[i];
        (opaque <= t.opaque as f64 + self.bias).then(|| self.tau_at(t, d))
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
        self.transmittance_before(p, 0.0)
    }

    /// Transmittance toward the light at a point `p` of a hair (or a
    /// particle), from the other hairs and particles. Within a layer the
    /// map spreads its optical depth evenly, so a hair read at its own
    /// depth would be shadowed by part of its own coverage, which lies in the same texels at the same depth: by half
    /// of it on average, and more as texels shrink toward the hair's width.
    /// It is read half a layer nearer the light, which leaves on average an
    /// eighth of its own coverage in and half a layer's worth of the
    /// others out; against Mitsuba's ray-traced shadows on dense fur this
    /// is within 3 % at the default 64 layers, and 9 % dark without it
    /// (BENCHMARKS.md, "Hair against Mitsuba 3").
    pub fn fibre_transmittance(&self, p: DVec3) -> f64 {
        self.transmittance_before(p, SELF_BIAS_LAYERS * self.spacing)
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
    /// than the half layer (for the hair in the map only: opaque surfaces
    /// are tested half a layer nearer, as for any hair). With the light
    /// along the view on dense fur this takes the error against Mitsuba's
    /// ray-traced shadows from −9 % to within 1 %, and leaves a light 50°
    /// off the view, or behind the fur, as it was (BENCHMARKS.md, "Hair
    /// against Mitsuba 3").
    pub fn seen_transmittance(&self, p: DVec3, to_light: DVec3, seen: Seen) -> f64 {
        let c = to_light.dot(seen.to_eye);
        let hidden = if c > 0.0 && seen.pixel > 0.0 {
            // cot φ, capped where the light is on the view ray: read from in
            // front of the whole map.
            let cot = c / (1.0 - c * c).max(1e-12).sqrt();
            (HOT_SPOT_PIXELS * seen.pixel * cot).min(4.0 * self.layers as f64 * self.spacing)
        } else {
            0.0
        };
        // Only hair: a surface is no cloud of gaps, and the camera seeing a
        // point near it says nothing of what the surface hides from the
        // light (reading it nearer would draw its shadow's edge as a seam
        // across the hair at its roots).
        let own = SELF_BIAS_LAYERS * self.spacing;
        self.transmittance_apart(p, own, own.max(hidden))
    }

    /// How much hair lies behind `p` as seen from the light, more than a
    /// layer beyond it (its own coverage lies in its own layer): the
    /// coverage `1 − e^(−τ)` of what is farther from the light, bilinear
    /// across texels. Backscattered light comes from there
    /// ([`crate::dual_scattering`]): a lone hair has none.
    pub fn behind(&self, p: DVec3) -> f64 {
        let Some((depth, texels, weights)) = self.footprint(p) else {
            return 0.0;
        };
        let d = depth + self.spacing;
        let cover = |i: usize| {
            let t = &self.texels[i];
            if t.len == 0 {
                return 0.0;
            }
            let beyond = self.texel_layer(t, self.layers - 1) - self.tau_at(t, d);
            -(-beyond.max(0.0)).exp_m1()
        };
        texels
            .iter()
            .zip(weights)
            .map(|(&i, w)| w * cover(i))
            .fold(0.0, |a, b| a + b)
    }

    /// Transmittance at `p` from what lies more than `bias` nearer the
    /// light than it.
    fn transmittance_before(&self, p: DVec3, bias: f64) -> f64 {
        self.transmittance_apart(p, bias, bias)
    }

    /// Transmittance at `p` from the opaque surfaces more than `opaque_bias`
    /// nearer the light than it and the hair more than `hair_bias` nearer.
    fn transmittance_apart(&self, p: DVec3, opaque_bias: f64, hair_bias: f64) -> f64 {
        // Outside the map nothing casts a shadow.
        let Some((depth, texels, weights)) = self.footprint(p) else {
            return 1.0;
        };
        let (opaque, depth) = (depth - opaque_bias, depth - hair_bias);
        // All four texels' optical depths first, then the exponentials:
        // their memory reads overlap instead of waiting on each other.
        let taus = texels.map(|i| self.texel_tau_apart(i, opaque, depth));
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

/// How much nearer the light a hair reads the map, in layers: see
/// [`DeepOpacityMap::fibre_transmittance`].
pub const SELF_BIAS_LAYERS: f64 = 0.5;

/// How many pixel widths times cot φ (φ between the light and the view)
/// a point the camera sees reads the map nearer the light: see
/// [`DeepOpacityMap::seen_transmittance`]. Measured on dense fur against
/// Mitsuba with the light along the view: 0.5 leaves it 3.4 % dark, 1 makes
/// it 3.4 % bright, 0.7 is within 1 % for brown and blond hair and keeps a
/// light 50° off the view within 3 %.
pub const HOT_SPOT_PIXELS: f64 = 0.7;

/// The maps of every light that asks for one, in the lights' order.
pub type Maps = Vec<Option<Arc<DeepOpacityMap>>>;
