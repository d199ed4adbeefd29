//! The tile pass: one tile's hairs through groom, shade and coverage, with
//! their visible fragments handed to a consumer.
//!
//! This is the seam between rasterizing a view and using what it yields.
//! The camera's consumer composites fragments into the hair layer
//! ([`super::camera_composite`]); a light's consumer would accumulate them
//! into an opacity map; a compensation sums their coverage. None of them
//! needs to know how fragments are made.

use crate::coverage::{HairFragment, Outline, PixelRect, StrandRasterizer};
use crate::shade::{project_strand, shade_particle, shade_strand, Adjust, Reach};
use crate::strand::{Contrast, Profile, ShadedVertex, Strand};
use crate::world::World;
use crate::zbuffer::ZBuffer;

use super::binning::HairIndex;
use super::seam_colours::{shaded_once, SeamColours};
use super::strand_cache::StrandCache;
use super::view::View;

/// What the fragments of a view are for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Radiance {
    /// Shade every vertex (Kajiya-Kay toward the view): a camera.
    Shaded,
    /// Coverage only, radiance zero: a light's opacity map.
    CoverageOnly,
}

/// What every tile of one pass shares.
#[derive(Clone, Copy)]
pub struct TilePass<'a> {
    /// Where the hairs come from.
    pub world: &'a World,
    /// The view they are rasterized in.
    pub view: View<'a>,
    /// Global hair numbering.
    pub index: &'a HairIndex,
    /// Opaque depths of this view: fragments keep the fraction of the
    /// pixel where they are in front.
    pub zbuffer: &'a ZBuffer,
    /// Per hair source.
    pub adjust: &'a [Adjust],
    /// Whether fragments carry radiance.
    pub radiance: Radiance,
    /// The lights that shade them (the world's, with the render's shadow
    /// maps).
    pub lighting: &'a crate::shade::Lighting,
    /// Hairs grown once for the lights' views (the camera's pass gets an
    /// empty one); those it lacks are grown here.
    pub strands: &'a StrandCache,
    /// Cells for the radiance of the vertices that more than one tile
    /// draws, each shaded once (by binning, in a lit camera view).
    pub seams: &'a SeamColours,
    /// What of each hair's and particle's brightness variation is kept:
    /// √(1/RF) of it in a camera's pass renormalized by RF
    /// (`render.renormalization_contrast`), all of it otherwise.
    pub contrast: Contrast,
}

/// Receives the visible fragments of a tile pass, hair by hair.
pub trait FragmentSink {
    /// One fragment of global hair `hair`; `fragment.dalpha` is already
    /// scaled by the fraction of the pixel where the hair is visible.
    /// `outline` holds its pieces' outlines when [`Self::wants_outlines`],
    /// and is empty otherwise.
    fn fragment(&mut self, hair: u32, fragment: &HairFragment, outline: &[Outline]);

    /// Whether fragments should come with their outlines (exact overlap
    /// needs them; they cost time and memory).
    fn wants_outlines(&self) -> bool {
        false
    }
}

impl TilePass<'_> {
    /// Rasterizes `hairs` (global numbers, in order) into `rect` and hands
    /// each visible fragment to `sink`.
    pub fn run(&self, hairs: &[u32], rect: PixelRect, sink: &mut impl FragmentSink) {
        let mut pass = HairPass::default();
        pass.raster.record_outlines = sink.wants_outlines();
        // A tile with no surface in it reads no depth per fragment.
        pass.clear = self.zbuffer.clear_in(rect);
        for &hair in hairs {
            let (g, k) = self.index.locate(hair as u64);
            let adjust = self.adjust.get(g).unwrap_or(&Adjust::NONE);
            let (frags, raster) = pass.visible(self, g, k, adjust, rect);
            for (i, f) in frags {
                sink.fragment(hair, &f, raster.outlines(i));
            }
        }
    }
}

/// Scratch space that takes one hair through groom, shade and coverage.
#[derive(Default)]
pub struct HairPass {
    strand: Strand,
    verts: Vec<ShadedVertex>,
    raster: StrandRasterizer,
    frags: Vec<HairFragment>,
    /// Whether the rectangle rasterized into has no opaque surface.
    clear: bool,
}

impl HairPass {
    /// Object `k` of source `g` (a hair source, or particle source
    /// `g − world.hairs.len()`), shaded, adjusted and rasterized into
    /// `rect`: its fragments, each δα scaled by the fraction of the pixel
    /// where it is in front of the opaque surfaces (wholly hidden ones
    /// dropped), each with its index among the object's fragments; and the
    /// rasterizer, which holds their outlines when asked to record them.
    pub fn visible<'a>(
        &'a mut self,
        pass: &TilePass<'a>,
        g: usize,
        k: u64,
        adjust: &Adjust,
        rect: PixelRect,
    ) -> (impl Iterator<Item = (usize, HairFragment)> + 'a, &'a StrandRasterizer) {
        self.frags.clear();
        match g.checked_sub(pass.world.hairs.len()) {
            None => self.hair(pass, g, k, adjust, rect),
            Some(s) => self.particle(pass, s, k, rect),
        }
        (in_front(&self.frags, rect, pass.zbuffer, self.clear), &self.raster)
    }

    /// Rasterizes hair `k` of hair source `g` into `self.frags`.
    fn hair(&mut self, pass: &TilePass, g: usize, k: u64, adjust: &Adjust, rect: PixelRect) {
        let world = pass.world;
        let cam = pass.view.camera;
        let source = &world.hairs[g];
        let hair = pass.index.start(g) + k;
        let strand = pass
            .strands
            .strand(world, (hair, g, k), pass.contrast, &mut self.strand);
        let profile = source.profile();
        let tip = match pass.radiance {
            Radiance::Shaded => {
                // Where seams are shaded once, the hair is placed in view
                // of the whole raster, so that a vertex's piece of hair,
                // and so its radiance, is the same in every tile.
                let once = shaded_once(pass.lighting, source.shading());
                let reach = Reach {
                    raster: if once { pass.view.grid.full() } else { rect },
                    tile: rect,
                };
                let seams = pass.seams;
                let memo = |key: u64, shade: &dyn Fn() -> glam::DVec3| match seams.cell(hair, key) {
                    Some(cell) => *cell.get_or_init(shade),
                    None => shade(),
                };
                let memo: Option<crate::shade::Memo> = if once { Some(&memo) } else { None };
                shade_strand(
                    strand,
                    hair as u32,
                    cam,
                    pass.lighting,
                    source.shading(),
                    profile,
                    world.settings.shading_rate,
                    Some(reach),
                    &mut self.verts,
                    memo,
                )
            }
            Radiance::CoverageOnly => project_strand(strand, cam, profile, &mut self.verts),
        };
        adjust.apply(&mut self.verts);
        self.raster.rasterize_with_tip(
            &self.verts,
            world.settings.max_segment_length,
            rect,
            cam.is_perspective(),
            tip && profile == Profile::Round,
            &mut self.frags,
        );
    }

    /// Rasterizes particle `k` of particle source `s` into `self.frags`.
    fn particle(&mut self, pass: &TilePass, s: usize, k: u64, rect: PixelRect) {
        let world = pass.world;
        let source = &world.particles[s];
        let p = source.particle_with(&world.surfaces, k, pass.contrast);
        let object = (pass.index.start(world.hairs.len() + s) + k) as u32;
        let lit = (pass.radiance == Radiance::Shaded).then_some((pass.lighting, object));
        if let Some(sp) = shade_particle(&p, pass.view.camera, lit, source.emission) {
            self.raster.rasterize_particle(&sp, rect, &mut self.frags);
        }
    }
}

/// `frags` (of `rect`) with each δα scaled by the fraction of its pixel
/// where it is in front of the opaque surfaces; wholly hidden ones dropped.
/// `clear`: no surface is in `rect` (no pixel need be read).
fn in_front<'a>(
    frags: &'a [HairFragment],
    rect: PixelRect,
    zbuf: &'a ZBuffer,
    clear: bool,
) -> impl Iterator<Item = (usize, HairFragment)> + 'a {
    frags.iter().enumerate().filter_map(move |(i, f)| {
        let visible = if clear {
            ZBuffer::clear_visible(f.depth)
        } else {
            let (x, y) = rect.position(f.pixel);
            zbuf.visible_fraction(x, y, f.depth)
        };
        (visible > 0.0).then_some((
            i,
            HairFragment {
                dalpha: f.dalpha * visible,
                in_front: visible,
                ..*f
            },
        ))
    })
}
