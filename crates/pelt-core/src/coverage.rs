//! Coverage: the exact fraction δα of each pixel that a hair covers.
//!
//! Each segment of a shaded strand is a ribbon, the trapezoid swept by its
//! interpolated width across its screen direction. δα of a ribbon in a
//! pixel is the area of the trapezoid clipped to the pixel square, then
//! the shoelace formula: a box filter, evaluated analytically, with no
//! sampling noise at any width. A still, thin segment is scanned whole,
//! by the chords the pixel boundaries cut across it, each pixel's part a
//! closed form (`ribbon_scan.rs`; where that cannot serve, cut along
//! the pixel rows and columns it crosses, [`scan_quad`]); a moving or wide
//! one is diced into pieces at most `max_len` pixels long,
//! each swept over the shutter or clipped to its pixels
//! (Sutherland–Hodgman).
//!
//! The pieces of one hair that land in one pixel merge into one
//! [`HairFragment`]: δα the sum of their areas (capped at 1), colour and
//! depth their area-weighted means. Straight runs of pieces tile the ribbon
//! exactly, so a straight hair's δα summed over all pixels is its screen
//! width times its screen length.

use glam::{DVec2, DVec3};

use crate::ribbon_scan::scan_ribbon;
use crate::shade::ShadedParticle;
use crate::strand::ShadedVertex;

/// A rectangle of pixels, `[x0, x1) × [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    /// Left edge (inclusive).
    pub x0: i32,
    /// Top edge (inclusive).
    pub y0: i32,
    /// Right edge (exclusive).
    pub x1: i32,
    /// Bottom edge (exclusive).
    pub y1: i32,
}

impl PixelRect {
    /// Width, pixels.
    pub fn width(&self) -> usize {
        (self.x1 - self.x0) as usize
    }
    /// Height, pixels.
    pub fn height(&self) -> usize {
        (self.y1 - self.y0) as usize
    }
    /// Index of pixel (x, y) inside the rectangle, row-major.
    #[inline]
    pub fn index(&self, x: i32, y: i32) -> u32 {
        ((y - self.y0) as usize * self.width() + (x - self.x0) as usize) as u32
    }
    /// Whether pixel (x, y) lies inside the rectangle.
    #[inline]
    pub fn contains(&self, x: i32, y: i32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }
    /// The raster position (x, y) of the pixel at `index`: the inverse of
    /// [`PixelRect::index`].
    #[inline]
    pub fn position(&self, index: u32) -> (u32, u32) {
        let width = self.width() as u32;
        (self.x0 as u32 + index % width, self.y0 as u32 + index / width)
    }
}

/// One hair's contribution to one pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HairFragment {
    /// Pixel index inside the rectangle the strand was rasterized into.
    pub pixel: u32,
    /// Covered fraction of the pixel, in (0, 1].
    pub dalpha: f64,
    /// Linear radiance δi, the coverage-weighted mean over the hair's pieces.
    pub color: DVec3,
    /// Coverage-weighted mean depth.
    pub depth: f64,
    /// The fraction of the pixel where the hair is in front of the opaque
    /// surfaces, by which `dalpha` is already scaled: 1 from the
    /// rasterizer, set by the tile pass.
    pub in_front: f64,
}

/// The outline of one ribbon piece (or round tip) that lands in a pixel:
/// a convex quadrilateral in coordinates relative to the pixel's corner,
/// unclipped. `hiding = "exact"` intersects outlines to find how the hairs
/// in a pixel overlap; the other modes never ask for them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outline {
    /// Corners, in order around the quadrilateral (either orientation).
    pub corners: [[f32; 2]; 4],
    /// The piece's opacity: the fraction of light it stops where it lies.
    pub opacity: f32,
}

impl Outline {
    /// No outline: a placeholder of no area that stops nothing, for a
    /// place written before it is read.
    pub(crate) const NONE: Outline = Outline {
        corners: [[0.0; 2]; 4],
        opacity: 0.0,
    };

    /// `quad` (absolute raster coordinates) relative to pixel (px, py).
    fn new(quad: &[DVec2; 4], px: i32, py: i32, opacity: f64) -> Self {
        let o = DVec2::new(px as f64, py as f64);
        Outline {
            corners: quad.map(|p| {
                let q = p - o;
                [q.x as f32, q.y as f32]
            }),
            opacity: opacity.clamp(0.0, 1.0) as f32,
        }
    }

    /// The outline reflected in the pixel's diagonal (x and y swapped): its
    /// area and its overlaps are the same.
    pub(crate) fn transposed(&self) -> Outline {
        Outline {
            corners: self.corners.map(|[x, y]| [y, x]),
            opacity: self.opacity,
        }
    }

    /// The corners in f64, relative to the pixel's corner.
    pub fn points(&self) -> [DVec2; 4] {
        self.corners.map(|[x, y]| DVec2::new(x as f64, y as f64))
    }

    /// `self` and `next` as one outline, when `next` continues `self`
    /// along the same straight ribbon: the pieces a→b and b→c of a segment,
    /// corners `[a+, b+, b−, a−]` and `[b+, c+, c−, b−]`, are together
    /// `[a+, c+, c−, a−]` when the shared end matches and b± lie on the
    /// sides a+→c+ and a−→c− (to `TOL` of a pixel, about what f32 corners
    /// resolve): true along a segment, whose width is linear, and false at
    /// a bend. Opacity must match too.
    fn continued_by(&self, next: &Outline) -> Option<Outline> {
        const TOL: f64 = 1e-5;
        if self.opacity != next.opacity {
            return None;
        }
        let (p, q) = (self.points(), next.points());
        if p[1].distance_squared(q[0]) > TOL * TOL || p[2].distance_squared(q[3]) > TOL * TOL {
            return None;
        }
        // Distance of `m` from the line through `a` and `b`.
        let off_line = |a: DVec2, b: DVec2, m: DVec2| {
            let d = b - a;
            let len = d.length();
            len.is_nan() || len <= 0.0 || (d.perp_dot(m - a) / len).abs() > TOL
        };
        // b± must lie between a± and c± too: the pieces run the same way.
        let forward = (q[1] - p[1]).dot(p[1] - p[0]) > 0.0 && (q[2] - p[2]).dot(p[2] - p[3]) > 0.0;
        if !forward || off_line(p[0], q[1], p[1]) || off_line(p[3], q[2], p[2]) {
            return None;
        }
        Some(Outline {
            corners: [self.corners[0], next.corners[1], next.corners[2], self.corners[3]],
            opacity: self.opacity,
        })
    }
}

#[derive(Clone, Copy, Debug)]
struct Piece {
    pixel: u32,
    area: f64,
    color_area: DVec3,
    depth_area: f64,
}

impl Piece {
    /// One more piece of the hair in this pixel: its sums grow by it.
    #[inline]
    fn add(&mut self, area: f64, color: DVec3, depth: f64) {
        self.area += area;
        self.color_area += color * area;
        self.depth_area += depth * area;
    }
}

/// Reusable scratch space for rasterizing strands.
#[derive(Default)]
pub struct StrandRasterizer {
    /// One merged entry per pixel, in order of first appearance.
    pieces: Vec<Piece>,
    /// Entry + 1 of each pixel of the rectangle (0: none yet), when the
    /// rectangle has at most [`DIRECT_PIXELS`] pixels (a tile): no hashing.
    by_pixel: Vec<u32>,
    /// Whether `by_pixel` indexes this call's rectangle.
    direct: bool,
    /// Otherwise, an open-addressing index from pixel to entry (entry + 1;
    /// 0 is empty).
    slots: Vec<u32>,
    /// The slots in use, to clear them cheaply.
    used: Vec<usize>,
    /// Ribbon pieces clipped so far: the work, for tests that bound it.
    pub pieces_diced: u64,
    /// Whether to record each fragment's [`Outline`]s (`hiding = "exact"`).
    pub record_outlines: bool,
    /// (entry, outline) as pieces are pushed, while a strand is rasterized.
    pending: Vec<(u32, Outline)>,
    /// The last strand's outlines, grouped by fragment: fragment `i` of the
    /// last call owns `outlines[outline_start[i]..outline_start[i + 1]]`.
    outlines: Vec<Outline>,
    outline_start: Vec<u32>,
    /// Scratch for grouping: each entry's count of outlines, then where
    /// its next one goes.
    outline_place: Vec<u32>,
}

impl StrandRasterizer {
    /// Appends to `out` one fragment per pixel of `rect` that the strand
    /// covers. `perspective` selects 1/z interpolation of depth.
    pub fn rasterize(
        &mut self,
        verts: &[ShadedVertex],
        max_len: f64,
        rect: PixelRect,
        perspective: bool,
        out: &mut Vec<HairFragment>,
    ) {
        self.rasterize_with_tip(verts, max_len, rect, perspective, false, out);
    }

    /// [`StrandRasterizer::rasterize`], and with `round_tip` a half-disc of
    /// the last vertex's width beyond it (a round hair's hemispherical
    /// tip, in closed form: [`crate::disc`]). The cap's coverage joins the
    /// strand's own in each pixel, so a hair still makes one fragment per
    /// pixel.
    pub fn rasterize_with_tip(
        &mut self,
        verts: &[ShadedVertex],
        max_len: f64,
        rect: PixelRect,
        perspective: bool,
        round_tip: bool,
        out: &mut Vec<HairFragment>,
    ) {
        self.pieces.clear();
        self.pending.clear();
        self.index_pixels(rect);
        if round_tip && verts.len() >= 2 {
            self.tip_cap(&verts[verts.len() - 2], &verts[verts.len() - 1], rect);
        }
        for pair in verts.windows(2) {
            let (v0, v1) = (&pair[0], &pair[1]);
            let len = (v1.xy - v0.xy).length();
            if !(len.is_finite() && v0.width.is_finite() && v1.width.is_finite()) {
                continue; // a run break, or a degenerate vertex
            }
            // Only the part of the segment whose ribbon can reach `rect` is
            // diced: the work is bounded by the tile, not by how far the
            // segment runs off screen (a hair through the near plane).
            // A moving ribbon reaches half its motion further either way.
            let (ra, rb) = (v0.reach(), v1.reach());
            let Some((ta, tb)) = clip_to_reach(v0.xy, v1.xy, ra, rb, rect) else {
                continue;
            };
            let at = |t: f64| -> (DVec2, f64) { (v0.xy.lerp(v1.xy, t), v0.width + (v1.width - v0.width) * t) };
            let depth = |t: f64| -> f64 {
                if perspective {
                    1.0 / ((1.0 - t) / v0.depth + t / v1.depth)
                } else {
                    v0.depth + (v1.depth - v0.depth) * t
                }
            };
            let still = v0.is_still() && v1.is_still();
            let mut piece = |t0: f64, t1: f64| {
                let (a, wa) = at(t0);
                let (b, wb) = at(t1);
                let opacity = v0.opacity + (v1.opacity - v0.opacity) * 0.5 * (t0 + t1);
                let motion = v0.motion.lerp(v1.motion, 0.5 * (t0 + t1));
                self.piece(a, b, wa, wb, opacity, motion, rect, |t| {
                    let tt = t0 + (t1 - t0) * t;
                    (v0.color.lerp(v1.color, tt), depth(tt))
                });
            };
            if still && v0.width.max(v1.width) <= WIDE * max_len {
                // A still, thin ribbon: its visible part scanned whole,
                // pixel by pixel, each pixel's part cut from it once. Colour,
                // opacity and 1/depth are linear along the segment, so the
                // value at each pixel's covered centroid is the covered
                // part's mean, as the pieces' area-weighted means are.
                // The same depth as `depth`, with the inverses taken once.
                let (i0, i1) = (1.0 / v0.depth, 1.0 / v1.depth);
                let scan_depth = |t: f64| -> f64 {
                    if perspective {
                        1.0 / ((1.0 - t) * i0 + t * i1)
                    } else {
                        v0.depth + (v1.depth - v0.depth) * t
                    }
                };
                // Whole, so that the tiles it crosses agree bit for bit;
                // only a segment running far off screen (through the
                // near plane) is cut to the part that reaches the tile.
                let (t0, t1) = if len <= SCAN_WHOLE { (0.0, 1.0) } else { (ta, tb) };
                self.scan_segment(v0, v1, t0, t1, rect, &scan_depth);
            } else if v0.width.max(v1.width) <= WIDE * max_len {
                // Thin ribbon: pieces of one fixed length, k of them over the
                // whole segment, of which only those in [ta, tb] are visited.
                let k = (len / max_len).ceil().max(1.0);
                let (s0, s1) = ((ta * k).floor().max(0.0), (tb * k).ceil().min(k));
                let mut s = s0;
                while s < s1 {
                    piece(s / k, (s + 1.0) / k);
                    s += 1.0;
                }
            } else {
                // Wide ribbon (a hair at the eye): pieces about a quarter as
                // long as they are wide, so their count stays bounded
                // however wide it gets; coverage is exact at any length.
                let mut t = ta;
                while t < tb {
                    let w = v0.width + (v1.width - v0.width) * t;
                    let step = (max_len.max(0.25 * w) / len).max(1e-9);
                    let t1 = (t + step).min(tb);
                    piece(t, t1);
                    t = t1;
                }
            }
        }
        self.flush(out);
    }

    /// Appends to `out` one fragment per pixel of `rect` that particle `p`
    /// covers: a disc's exact area in each pixel, averaged over the shutter
    /// when it moves ([`crate::motion::disc_streak`]), times its opacity.
    /// Its outline, for `hiding = "exact"`, is the square of the disc's
    /// area at mid-shutter, or a rectangle as long as the streak, whose
    /// opacity spreads the disc over it: the particle's opacity times
    /// side / (side + streak length), which a still particle keeps.
    pub fn rasterize_particle(&mut self, p: &ShadedParticle, rect: PixelRect, out: &mut Vec<HairFragment>) {
        self.pieces.clear();
        self.pending.clear();
        self.index_pixels(rect);
        let r = p.radius;
        let side = r * std::f64::consts::PI.sqrt();
        let (along, across) = match p.motion.try_normalize() {
            Some(u) => (u * (0.5 * (side + p.motion.length())), u.perp() * (0.5 * side)),
            None => (DVec2::new(0.5 * side, 0.0), DVec2::new(0.0, 0.5 * side)),
        };
        let mid = p.open + 0.5 * p.motion;
        let outline = [
            mid - along - across,
            mid + along - across,
            mid + along + across,
            mid - along + across,
        ];
        // Over the shutter the disc covers, on average, its area: spread
        // over the streak's rectangle, that is side / (side + length) of it.
        let spread = p.opacity * side / (side + p.motion.length());
        crate::motion::disc_streak(p.open, p.motion, r, rect, |px, py, area, t| {
            let depth = p.depth[0] + (p.depth[1] - p.depth[0]) * t;
            let e = self.push(rect.index(px, py), area * p.opacity, (p.color, depth));
            self.outline(e, &outline, px, py, spread);
        });
        self.flush(out);
    }

    /// Turns the merged entries into fragments and clears them.
    fn flush(&mut self, out: &mut Vec<HairFragment>) {
        for p in &self.pieces {
            if p.area > 0.0 {
                let area = p.area;
                out.push(HairFragment {
                    pixel: p.pixel,
                    dalpha: area.min(1.0),
                    color: p.color_area / area,
                    depth: p.depth_area / area,
                    in_front: 1.0,
                });
            }
        }
        if self.record_outlines {
            self.group_outlines();
        }
        if self.direct {
            for p in &self.pieces {
                self.by_pixel[p.pixel as usize] = 0;
            }
        }
        self.pieces.clear();
        for h in self.used.drain(..) {
            self.slots[h] = 0;
        }
    }

    /// Readies the pixel index for `rect`: a table of its pixels when it is
    /// small enough, else the hash.
    fn index_pixels(&mut self, rect: PixelRect) {
        let pixels = rect.width() * rect.height();
        self.direct = pixels <= DIRECT_PIXELS;
        if self.direct && self.by_pixel.len() < pixels {
            self.by_pixel.resize(pixels, 0);
        }
    }

    /// The outlines of fragment `i` of the last rasterized strand (in the
    /// order its fragments were appended), when `record_outlines` is set.
    pub fn outlines(&self, i: usize) -> &[Outline] {
        match (self.outline_start.get(i), self.outline_start.get(i + 1)) {
            (Some(&a), Some(&b)) => &self.outlines[a as usize..b as usize],
            _ => &[],
        }
    }

    /// Groups the pending outlines by fragment: the entries of positive
    /// area, in order, each with its outlines in push order. A counting
    /// sort by entry (the entries are numbered from 0), which keeps the
    /// push order within each, and allocates nothing once warm.
    fn group_outlines(&mut self) {
        let place = &mut self.outline_place;
        place.clear();
        place.resize(self.pieces.len(), 0);
        for &(entry, _) in &self.pending {
            place[entry as usize] += 1;
        }
        // Each kept entry's first place; an entry of no area keeps none.
        self.outline_start.clear();
        let mut total = 0u32;
        for (p, count) in self.pieces.iter().zip(place.iter_mut()) {
            let n = std::mem::replace(count, total);
            if p.area > 0.0 {
                self.outline_start.push(total);
                total += n;
            } else {
                *count = u32::MAX;
            }
        }
        self.outline_start.push(total);
        self.outlines.clear();
        self.outlines.resize(total as usize, Outline::NONE);
        for &(entry, o) in &self.pending {
            let at = &mut place[entry as usize];
            if *at != u32::MAX {
                self.outlines[*at as usize] = o;
                *at += 1;
            }
        }
        self.pending.clear();
    }

    /// The half-disc beyond `tip`, continuing the segment from `before`.
    fn tip_cap(&mut self, before: &ShadedVertex, tip: &ShadedVertex, rect: PixelRect) {
        let r = 0.5 * tip.width;
        let Some(toward) = (tip.xy - before.xy).try_normalize() else {
            return;
        };
        if !(r > 0.0 && r.is_finite() && tip.xy.is_finite()) {
            return;
        }
        // As an outline the cap is half a regular hexagon: 83 % of the
        // half-disc's area, which is all overlap needs (coverage stays the
        // disc's own).
        let side = DVec2::new(-toward.y, toward.x) * r;
        let ahead = toward * (r * 0.75f64.sqrt());
        let cap = [
            tip.xy + side,
            tip.xy + ahead + 0.5 * side,
            tip.xy + ahead - 0.5 * side,
            tip.xy - side,
        ];
        if tip.motion.length() >= crate::motion::STILL {
            // Moving, the cap is swept as a polygon: the half hexagon
            // scaled to the half-disc's area (π/2 r² against (3√3/4) r²).
            let k = (std::f64::consts::FRAC_PI_2 / (0.75 * 3f64.sqrt())).sqrt();
            let scaled = cap.map(|p| tip.xy + (p - tip.xy) * k);
            self.swept(&scaled, tip.motion, tip.opacity, rect, |_| (tip.color, tip.depth));
            return;
        }
        let (lo, hi) = (tip.xy - DVec2::splat(r), tip.xy + DVec2::splat(r));
        let (px, py) = (lo.x.floor() as i32, lo.y.floor() as i32);
        if (px, py) == (hi.x.floor() as i32, hi.y.floor() as i32) {
            // The whole disc in one pixel (a thin hair's tip, nearly
            // always): the half-disc's area in closed form, which clipping
            // it to the pixel gives but for rounding, without clipping's
            // arc tangents (about a thousand instructions a tip).
            if rect.contains(px, py) {
                let area = crate::disc::half_disc_area(r);
                let e = self.push(rect.index(px, py), area * tip.opacity, (tip.color, tip.depth));
                self.outline(e, &cap, px, py, tip.opacity);
            }
            return;
        }
        let (x0, y0) = (px.max(rect.x0), py.max(rect.y0));
        let (x1, y1) = (
            (hi.x.floor() as i32).min(rect.x1 - 1),
            (hi.y.floor() as i32).min(rect.y1 - 1),
        );
        for py in y0..=y1 {
            for px in x0..=x1 {
                let area = crate::disc::half_disc_in_pixel(tip.xy, r, toward, px, py);
                if area > 0.0 {
                    let e = self.push(rect.index(px, py), area * tip.opacity, (tip.color, tip.depth));
                    self.outline(e, &cap, px, py, tip.opacity);
                }
            }
        }
    }

    /// The ribbon of segment v0→v1 over parameters [t0, t1], still, in
    /// every pixel of `rect` it touches ([`scan_ribbon`]); `depth(t)` along
    /// the segment.
    fn scan_segment(
        &mut self,
        v0: &ShadedVertex,
        v1: &ShadedVertex,
        t0: f64,
        t1: f64,
        rect: PixelRect,
        depth: &impl Fn(f64) -> f64,
    ) {
        self.pieces_diced += 1;
        let (a, b) = (v0.xy.lerp(v1.xy, t0), v0.xy.lerp(v1.xy, t1));
        let (wa, wb) = (
            v0.width + (v1.width - v0.width) * t0,
            v0.width + (v1.width - v0.width) * t1,
        );
        let Some((d, _, quad)) = ribbon(a, b, wa, wb) else {
            return;
        };
        // Its outline, for exact hiding: the quad, with the mean opacity.
        let mean_opacity = v0.opacity + (v1.opacity - v0.opacity) * 0.5 * (t0 + t1);
        scan_ribbon(a, d, (wa, wb), &quad, rect, |px, py, area, s| {
            let t = t0 + (t1 - t0) * s;
            let opacity = v0.opacity + (v1.opacity - v0.opacity) * t;
            let e = self.push(
                rect.index(px, py),
                area * opacity,
                (v0.color.lerp(v1.color, t), depth(t)),
            );
            self.outline(e, &quad, px, py, mean_opacity);
        });
    }

    /// Clips the ribbon piece a→b (widths wa, wb) to every pixel it touches
    /// inside `rect`; coverage is the clipped area times `opacity`.
    /// `value(t)` gives colour and depth at parameter t. A piece with
    /// `motion` is swept over the shutter ([`crate::motion`]): a piece is
    /// at most a pixel long, so it moves as one, by its middle's motion.
    #[allow(clippy::too_many_arguments)]
    fn piece(
        &mut self,
        a: DVec2,
        b: DVec2,
        wa: f64,
        wb: f64,
        opacity: f64,
        motion: DVec2,
        rect: PixelRect,
        value: impl Fn(f64) -> (DVec3, f64),
    ) {
        self.pieces_diced += 1;
        let Some((d, len2, quad)) = ribbon(a, b, wa, wb) else {
            return;
        };
        if motion.length() >= crate::motion::STILL {
            self.swept(&quad, motion, opacity, rect, |c| {
                value(((c - a).dot(d) / len2).clamp(0.0, 1.0))
            });
            return;
        }
        let (lo, hi) = bounds(&quad);
        let (px0, py0) = (lo.x.floor() as i32, lo.y.floor() as i32);
        let (px1, py1) = (hi.x.floor() as i32, hi.y.floor() as i32);
        if px1 < rect.x0 || py1 < rect.y0 || px0 >= rect.x1 || py0 >= rect.y1 {
            return;
        }
        if px0 == px1 && py0 == py1 {
            // Wholly inside one pixel: the trapezoid's area and centroid.
            let area = len2.sqrt() * 0.5 * (wa + wb);
            let t = (wa + 2.0 * wb) / (3.0 * (wa + wb));
            let e = self.push(rect.index(px0, py0), area * opacity, value(t));
            self.outline(e, &quad, px0, py0, opacity);
            return;
        }
        if (px1 - px0) + (py1 - py0) == 1 {
            // Two pixels, the common case for a thin piece: clip to the
            // first, and the second holds the rest of the trapezoid.
            let total = len2.sqrt() * 0.5 * (wa + wb);
            let t_all = (wa + 2.0 * wb) / (3.0 * (wa + wb));
            // The bounds span two pixels, so only the boundary between
            // them cuts the quad: the other half-planes of the first pixel
            // hold it whole, and clip_to_pixel would skip them.
            let (a0, c0) = if px1 > px0 {
                clip_to_boundary::<0>(&quad, px0, py0)
            } else {
                clip_to_boundary::<1>(&quad, px0, py0)
            };
            let t0 = ((c0 - a).dot(d) / len2).clamp(0.0, 1.0);
            // Rounding can leave a sliver where the true rest is empty.
            let rest = total - a0;
            let a1 = if rest > 1e-12 * total { rest } else { 0.0 };
            if a0 > 0.0 && rect.contains(px0, py0) {
                let e = self.push(rect.index(px0, py0), a0 * opacity, value(t0));
                self.outline(e, &quad, px0, py0, opacity);
            }
            if a1 > 0.0 && rect.contains(px1, py1) {
                // The rest's centroid parameter, from the whole's and the first part's.
                let t1 = ((total * t_all - a0 * t0) / a1).clamp(0.0, 1.0);
                let e = self.push(rect.index(px1, py1), a1 * opacity, value(t1));
                self.outline(e, &quad, px1, py1, opacity);
            }
            return;
        }
        for py in py0.max(rect.y0)..=py1.min(rect.y1 - 1) {
            for px in px0.max(rect.x0)..=px1.min(rect.x1 - 1) {
                let (area, centroid) = clip_to_pixel(&quad, px, py);
                if area > 0.0 {
                    let t = ((centroid - a).dot(d) / len2).clamp(0.0, 1.0);
                    let e = self.push(rect.index(px, py), area * opacity, value(t));
                    self.outline(e, &quad, px, py, opacity);
                }
            }
        }
    }

    /// `quad` (where it is at the middle of the shutter) swept by `motion`:
    /// its time-averaged coverage of each pixel, with `value` read at the
    /// covered part's mean position; the outline is the quad at mid-shutter.
    fn swept(
        &mut self,
        quad: &[DVec2; 4],
        motion: DVec2,
        opacity: f64,
        rect: PixelRect,
        value: impl Fn(DVec2) -> (DVec3, f64),
    ) {
        let half = 0.5 * motion;
        let open = quad.map(|p| p - half);
        crate::motion::polygon_sweep(&open, motion, rect, |px, py, area, centroid| {
            let e = self.push(rect.index(px, py), area * opacity, value(centroid + half));
            self.outline(e, quad, px, py, opacity);
        });
    }

    /// Adds a piece to its pixel's entry. Sums run in generation order,
    /// so they are the same on every run.
    #[inline(always)]
    fn push(&mut self, pixel: u32, area: f64, (color, depth): (DVec3, f64)) -> u32 {
        // Consecutive pieces of a hair mostly land in the pixel before.
        if let Some(p) = self.pieces.last_mut().filter(|p| p.pixel == pixel) {
            p.add(area, color, depth);
            return self.pieces.len() as u32 - 1;
        }
        // The pixel's entry + 1 (0: none yet), from the table or the hash.
        let e = if self.direct {
            &mut self.by_pixel[pixel as usize]
        } else {
            if self.pieces.len() * 2 >= self.slots.len() {
                self.grow_slots();
            }
            let mask = self.slots.len() - 1;
            let mut h = (pixel.wrapping_mul(0x9e37_79b9) >> 7) as usize & mask;
            while self.slots[h] != 0 && self.pieces[self.slots[h] as usize - 1].pixel != pixel {
                h = (h + 1) & mask;
            }
            if self.slots[h] == 0 {
                self.used.push(h);
            }
            &mut self.slots[h]
        };
        if *e != 0 {
            self.pieces[*e as usize - 1].add(area, color, depth);
            return *e - 1;
        }
        self.pieces.push(Piece {
            pixel,
            area,
            color_area: color * area,
            depth_area: depth * area,
        });
        *e = self.pieces.len() as u32;
        *e - 1
    }

    /// Records `quad`, pushed to entry `entry` at pixel (px, py), when
    /// outlines are asked for.
    ///
    /// A piece that continues the entry's last outline along the same
    /// straight ribbon is merged into it: the two trapezoids are one, and
    /// the exact overlap scans each outline into its sample rows, so a
    /// fragment of one outline instead of two or three is one scan.
    #[inline(always)]
    fn outline(&mut self, entry: u32, quad: &[DVec2; 4], px: i32, py: i32, opacity: f64) {
        // Tested here, where it inlines: the other modes, which never ask
        // for outlines, then pay no call a piece.
        if self.record_outlines {
            self.record_outline(entry, quad, px, py, opacity);
        }
    }

    /// [`Self::outline`]'s work, when outlines are recorded.
    fn record_outline(&mut self, entry: u32, quad: &[DVec2; 4], px: i32, py: i32, opacity: f64) {
        let o = Outline::new(quad, px, py, opacity);
        // A piece over two or more pixels records itself in each, so the
        // entry's last outline may lie a few records back.
        let back = self.pending.len().saturating_sub(4);
        if let Some((_, last)) = self.pending[back..].iter_mut().rev().find(|(e, _)| *e == entry) {
            if let Some(merged) = last.continued_by(&o) {
                *last = merged;
                return;
            }
        }
        self.pending.push((entry, o));
    }

    fn grow_slots(&mut self) {
        let size = (self.slots.len() * 2).max(256);
        self.slots = vec![0; size];
        let mask = size - 1;
        self.used.clear();
        for (i, p) in self.pieces.iter().enumerate() {
            let mut h = (p.pixel.wrapping_mul(0x9e37_79b9) >> 7) as usize & mask;
            while self.slots[h] != 0 {
                h = (h + 1) & mask;
            }
            self.slots[h] = i as u32 + 1;
            self.used.push(h);
        }
    }
}

/// Rectangles of at most this many pixels (a 512² one; tiles are 64²)
/// index their pixels by a table of entries, larger ones by a hash.
const DIRECT_PIXELS: usize = 1 << 18;

/// The ribbon a→b of widths wa, wb: its direction b − a, that squared, and
/// its four corners; `None` seen end-on, where it has no area.
#[inline]
pub(crate) fn ribbon(a: DVec2, b: DVec2, wa: f64, wb: f64) -> Option<(DVec2, f64, [DVec2; 4])> {
    let d = b - a;
    let len2 = d.length_squared();
    if len2 < 1e-24 || wa + wb <= 0.0 {
        return None;
    }
    let n = DVec2::new(-d.y, d.x) / len2.sqrt();
    let quad = [
        a + n * (0.5 * wa),
        b + n * (0.5 * wb),
        b - n * (0.5 * wb),
        a - n * (0.5 * wa),
    ];
    Some((d, len2, quad))
}

/// The least and greatest corner of `points`, each coordinate apart.
#[inline]
pub(crate) fn bounds(points: &[DVec2]) -> (DVec2, DVec2) {
    points.iter().fold(
        (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    )
}

/// Segments up to this many pixels long are scanned whole.
const SCAN_WHOLE: f64 = 4096.0;

/// Ribbons wider than this many `max_len` are diced by their width.
const WIDE: f64 = 8.0;

/// The parameter range `[ta, tb]` of the segment a→b (widths wa → wb)
/// whose ribbon can reach `rect`: where the point is within its own half
/// width, plus a pixel for rounding, of the rectangle in x and in y. Each
/// of the four conditions is linear in t, so the range is one interval
/// (Liang–Barsky with a pad that grows along the segment); `None` when
/// it is empty.
///
/// The ribbon outside the range cannot touch `rect`: at parameter t it
/// lies within w(t)/2 of the point, which is farther than that from the
/// rectangle. So dicing only the range loses no coverage.
pub(crate) fn clip_to_reach(a: DVec2, b: DVec2, wa: f64, wb: f64, rect: PixelRect) -> Option<(f64, f64)> {
    let d = b - a;
    let half = 0.5 * wa + 1.0;
    let dh = 0.5 * (wb - wa);
    let (x0, x1, y0, y1) = (rect.x0 as f64, rect.x1 as f64, rect.y0 as f64, rect.y1 as f64);
    let (mut ta, mut tb) = (0.0f64, 1.0f64);
    // Each as p·t ≤ q.
    let bounds = [
        (-(d.x + dh), a.x + half - x0), // x(t) + h(t) ≥ x0
        (d.x - dh, x1 - a.x + half),    // x(t) − h(t) ≤ x1
        (-(d.y + dh), a.y + half - y0),
        (d.y - dh, y1 - a.y + half),
    ];
    // Mostly the whole segment reaches the tile: each bound holds at both
    // ends (q ≥ 0 and q ≥ p), so on all of it, and the divisions below
    // would give exactly [0, 1].
    if bounds
        .iter()
        .all(|&(p, q)| p.is_finite() && q.is_finite() && q >= 0.0 && q >= p)
    {
        return Some((0.0, 1.0));
    }
    for (p, q) in bounds {
        if !(p.is_finite() && q.is_finite()) {
            return None;
        }
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else if p > 0.0 {
            tb = tb.min(q / p);
        } else {
            ta = ta.max(q / p);
        }
    }
    (ta <= tb).then_some((ta, tb))
}

/// Where the edge p→q, at signed distances `sp` and `sq` from the line
/// where coordinate `AXIS` is `line`, crosses it: exactly on the line.
#[inline(always)]
fn crossing<const AXIS: usize>(p: DVec2, q: DVec2, sp: f64, sq: f64, line: f64) -> DVec2 {
    let mut x = p + (q - p) * (sp / (sp - sq));
    if AXIS == 0 {
        x.x = line;
    } else {
        x.y = line;
    }
    x
}

/// A convex polygon of at most [`Poly::CAP`] vertices, in coordinates
/// relative to some integer origin.
#[derive(Clone, Copy)]
struct Poly {
    v: [DVec2; Poly::CAP],
    n: usize,
}

impl Poly {
    /// A convex polygon clipped by a half-plane gains at most one vertex:
    /// a quad clipped twice across and twice along stays at eight; two
    /// more spare for rounding.
    const CAP: usize = 10;

    const EMPTY: Poly = Poly {
        v: [DVec2::ZERO; Poly::CAP],
        n: 0,
    };

    #[inline]
    fn push(&mut self, p: DVec2) {
        if self.n < Poly::CAP {
            self.v[self.n] = p;
            self.n += 1;
        }
    }

    /// The part of `self` with coordinate `AXIS` at least `line` (`ABOVE`)
    /// or at most it, into `out`; crossing points land exactly on the line.
    #[inline]
    fn clip_into<const AXIS: usize, const ABOVE: bool>(&self, line: f64, out: &mut Poly) {
        let side = |p: DVec2| {
            let c = if AXIS == 0 { p.x } else { p.y };
            if ABOVE {
                c - line
            } else {
                line - c
            }
        };
        out.n = 0;
        let n = self.n;
        for i in 0..n {
            let (p, q) = (self.v[i], self.v[if i + 1 == n { 0 } else { i + 1 }]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                out.push(crossing::<AXIS>(p, q, sp, sq, line));
            }
        }
    }

    /// `self` cut by the line where coordinate `AXIS` is `line`: the part
    /// at most `line` into `below`, the rest into `above`, in one pass.
    /// Each crossing is computed once, lands exactly on the line and goes
    /// to both parts, so they tile `self` with no gap or overlap.
    #[inline]
    fn split<const AXIS: usize>(&self, line: f64, below: &mut Poly, above: &mut Poly) {
        let side = |p: DVec2| (if AXIS == 0 { p.x } else { p.y }) - line;
        below.n = 0;
        above.n = 0;
        let n = self.n;
        if n == 0 {
            return;
        }
        let mut p = self.v[n - 1];
        let mut sp = side(p);
        for i in 0..n {
            let q = self.v[i];
            let sq = side(q);
            if (sp < 0.0 && sq > 0.0) || (sp > 0.0 && sq < 0.0) {
                let x = crossing::<AXIS>(p, q, sp, sq, line);
                below.push(x);
                above.push(x);
            }
            if sq <= 0.0 {
                below.push(q);
            }
            if sq >= 0.0 {
                above.push(q);
            }
            p = q;
            sp = sq;
        }
    }

    /// The part of `self` with coordinate `AXIS` in `[lo, lo + 1]` (a
    /// pixel's row or column), into `out`; `half` holds the first cut.
    #[inline]
    fn slab_into<const AXIS: usize>(&self, lo: f64, half: &mut Poly, out: &mut Poly) {
        self.clip_into::<AXIS, true>(lo, half);
        half.clip_into::<AXIS, false>(lo + 1.0, out);
    }

    /// Least and greatest coordinate along `AXIS`.
    #[inline]
    fn extent<const AXIS: usize>(&self) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &self.v[..self.n] {
            let c = if AXIS == 0 { p.x } else { p.y };
            lo = lo.min(c);
            hi = hi.max(c);
        }
        (lo, hi)
    }

    /// Area and centroid by the shoelace formula, taken about the local
    /// point `corner` (a pixel's own corner: small numbers); the centroid
    /// comes back absolute, `at` being where `corner` is.
    #[inline]
    fn area_about(&self, corner: DVec2, at: DVec2) -> (f64, DVec2) {
        let n = self.n;
        let (mut twice_area, mut c) = (0.0, DVec2::ZERO);
        for i in 0..n {
            let (p, q) = (self.v[i] - corner, self.v[if i + 1 == n { 0 } else { i + 1 }] - corner);
            let cross = p.x * q.y - q.x * p.y;
            twice_area += cross;
            c += (p + q) * cross;
        }
        if twice_area.abs() < 1e-300 {
            return (0.0, at);
        }
        (0.5 * twice_area.abs(), at + c / (3.0 * twice_area))
    }
}

/// Exact area and centroid of the convex `quad` (raster coordinates) in
/// every pixel of `rect` it touches, as `visit(px, py, area, centroid)`
/// with area > 0. Every number depends on the quad and the pixel alone,
/// not on `rect`, so tiles agree bit for bit where they meet.
///
/// A quad of at most [`SPLIT_CELLS`] rows and columns (any segment the
/// camera shades) is cut along its rows' boundaries one after another,
/// each cut leaving the row below and the rest, and each row likewise
/// along its columns: one pass over a small polygon per pixel, each
/// boundary crossed once. It starts from the quad's own first row and
/// column, whatever `rect` is, so that the cuts, and the bits, are the
/// same in every tile. A longer quad (a light's segment, drawn vertex to
/// vertex) is clipped band by band instead, each row and each pixel from
/// the quad alone ([`Poly::slab_into`]), so that a tile pays only for its
/// own rows.
pub(crate) fn scan_quad(quad: &[DVec2; 4], rect: PixelRect, mut visit: impl FnMut(i32, i32, f64, DVec2)) {
    let (lo, hi) = bounds(quad);
    if !(lo.is_finite() && hi.is_finite()) {
        return;
    }
    let (ox, oy) = (lo.x.floor() as i32, lo.y.floor() as i32);
    let (qx1, qy1) = (hi.x.floor() as i32, hi.y.floor() as i32);
    let (y0, y1) = (oy.max(rect.y0), qy1.min(rect.y1 - 1));
    let (x0, x1) = (ox.max(rect.x0), qx1.min(rect.x1 - 1));
    if y0 > y1 || x0 > x1 {
        return;
    }
    // Coordinates about the quad's own first pixel: small numbers.
    let origin = DVec2::new(ox as f64, oy as f64);
    let mut local = Poly::EMPTY;
    for &p in quad {
        local.push(p - origin);
    }
    if qx1 - ox < SPLIT_CELLS && qy1 - oy < SPLIT_CELLS {
        split_scan(&local, (ox, oy, qy1), (x0, y0, x1, y1), visit);
        return;
    }
    let (mut half, mut band, mut strip, mut cell) = (Poly::EMPTY, Poly::EMPTY, Poly::EMPTY, Poly::EMPTY);
    for py in y0..=y1 {
        let ly = (py - oy) as f64;
        local.slab_into::<1>(ly, &mut half, &mut band);
        if band.n < 3 {
            continue;
        }
        let (bl, bh) = band.extent::<0>();
        let (cx0, cx1) = (((bl.floor() as i32) + ox).max(x0), ((bh.floor() as i32) + ox).min(x1));
        for px in cx0..=cx1 {
            let lx = (px - ox) as f64;
            band.slab_into::<0>(lx, &mut strip, &mut cell);
            if cell.n < 3 {
                continue;
            }
            let (area, centroid) = cell.area_about(DVec2::new(lx, ly), DVec2::new(px as f64, py as f64));
            if area > 0.0 {
                visit(px, py, area, centroid);
            }
        }
    }
}

/// Quads of fewer rows and columns than this are scanned by cutting
/// ([`split_scan`]); larger ones by clipping each pixel from the quad.
pub(crate) const SPLIT_CELLS: i32 = 64;

/// [`scan_quad`] of `local` (the quad about pixel (ox, oy), its last row
/// qy1) by successive cuts, visiting the pixels of `x0..=x1`, `y0..=y1`.
fn split_scan(
    local: &Poly,
    (ox, oy, qy1): (i32, i32, i32),
    (x0, y0, x1, y1): (i32, i32, i32, i32),
    mut visit: impl FnMut(i32, i32, f64, DVec2),
) {
    // Ping-pong buffers, so that no polygon is copied: what is left above
    // the last row cut, and of the current row right of the last column
    // cut. The quad's last row, and a row's last pixel, are what is left:
    // a cut there would keep every corner, in order, on its near side.
    let (mut band_cut, mut cell_cut) = (Poly::EMPTY, Poly::EMPTY);
    let (mut rest, mut row) = ([Poly::EMPTY; 2], [Poly::EMPTY; 2]);
    for py in oy..=y1 {
        let ly = (py - oy) as f64;
        let (from, to) = ping_pong(local, py - oy, &mut rest);
        let band = cut_near::<1>(from, ly + 1.0, py == qy1, &mut band_cut, to);
        if py < y0 || band.n < 3 {
            continue;
        }
        let (bl, bh) = band.extent::<0>();
        let last = (bh.floor() as i32) + ox;
        let (c0, c1) = ((bl.floor() as i32) + ox, last.min(x1));
        for px in c0..=c1 {
            let lx = (px - ox) as f64;
            let (from, to) = ping_pong(band, px - c0, &mut row);
            let cell = cut_near::<0>(from, lx + 1.0, px == last, &mut cell_cut, to);
            if px < x0 || cell.n < 3 {
                continue;
            }
            let (area, centroid) = cell.area_about(DVec2::new(lx, ly), DVec2::new(px as f64, py as f64));
            if area > 0.0 {
                visit(px, py, area, centroid);
            }
        }
    }
}

/// The polygon to cut at step `step` of a run of cuts, and where to put
/// what the cut leaves beyond the line: `first` at step 0, then each of
/// the two buffers of `pair` in turn, so that nothing is copied.
#[inline(always)]
fn ping_pong<'a>(first: &'a Poly, step: i32, pair: &'a mut [Poly; 2]) -> (&'a Poly, &'a mut Poly) {
    let [a, b] = pair;
    match (step == 0, step & 1) {
        (true, _) => (first, a),
        (false, 1) => (&*a, b),
        _ => (&*b, a),
    }
}

/// The part of `from` on the near side of `line` along `AXIS`, cut into
/// `near` (the rest into `far`); at the `last` step of a run, `from`
/// itself, which lies wholly on the near side.
#[inline(always)]
fn cut_near<'a, const AXIS: usize>(
    from: &'a Poly,
    line: f64,
    last: bool,
    near: &'a mut Poly,
    far: &mut Poly,
) -> &'a Poly {
    if last {
        from
    } else {
        from.split::<AXIS>(line, near, far);
        near
    }
}

/// [`clip_to_pixel`] of a quad that crosses only the far boundary of pixel
/// (px, py) along `AXIS` (x = px + 1 for 0, y = py + 1 for 1): the same
/// arithmetic in the same order, so the same bits, without the passes
/// that clip_to_pixel would skip.
fn clip_to_boundary<const AXIS: usize>(quad: &[DVec2; 4], px: i32, py: i32) -> (f64, DVec2) {
    let origin = DVec2::new(px as f64, py as f64);
    let mut local = Poly::EMPTY;
    for &p in quad {
        local.push(p - origin);
    }
    let mut part = Poly::EMPTY;
    local.clip_into::<AXIS, false>(1.0, &mut part);
    if part.n < 3 {
        return (0.0, origin);
    }
    part.area_about(DVec2::ZERO, origin)
}

/// Area and centroid of a convex polygon (at most 4 vertices) clipped to
/// pixel (px, py).
pub fn clip_to_pixel(poly: &[DVec2], px: i32, py: i32) -> (f64, DVec2) {
    let origin = DVec2::new(px as f64, py as f64);
    // Work in pixel-local coordinates: smaller numbers, less cancellation.
    let mut polys = [Poly::EMPTY; 2];
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for &p in &poly[..poly.len().min(4)] {
        let p = p - origin;
        polys[0].push(p);
        lo = lo.min(p);
        hi = hi.max(p);
    }
    let mut cur = 0;
    // The pixel's four half-planes, (axis, bound, keep the side >= bound?).
    // A half-plane that the polygon lies wholly inside is skipped: a thin
    // ribbon piece usually crosses one pixel boundary, not four.
    for (axis, bound, keep_above) in [(0, 0.0, true), (0, 1.0, false), (1, 0.0, true), (1, 1.0, false)] {
        let (l, h) = if axis == 0 { (lo.x, hi.x) } else { (lo.y, hi.y) };
        if (keep_above && l >= bound) || (!keep_above && h <= bound) {
            continue;
        }
        if (keep_above && h <= bound) || (!keep_above && l >= bound) {
            return (0.0, origin);
        }
        let (a, b) = polys.split_at_mut(1);
        let (src, dst) = if cur == 0 {
            (&a[0], &mut b[0])
        } else {
            (&b[0], &mut a[0])
        };
        match (axis, keep_above) {
            (0, true) => src.clip_into::<0, true>(bound, dst),
            (0, false) => src.clip_into::<0, false>(bound, dst),
            (_, true) => src.clip_into::<1, true>(bound, dst),
            (_, false) => src.clip_into::<1, false>(bound, dst),
        }
        cur ^= 1;
        if polys[cur].n < 3 {
            return (0.0, origin);
        }
    }
    polys[cur].area_about(DVec2::ZERO, origin)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A still, opaque, white vertex at (x, y) of the given width.
    pub(crate) fn vertex(x: f64, y: f64, width: f64) -> ShadedVertex {
        ShadedVertex {
            xy: DVec2::new(x, y),
            depth: 1.0,
            width,
            opacity: 1.0,
            color: DVec3::ONE,
            motion: DVec2::ZERO,
        }
    }

    fn rect(x0: i32, y0: i32, x1: i32, y1: i32) -> PixelRect {
        PixelRect { x0, y0, x1, y1 }
    }

    const BIG: PixelRect = PixelRect {
        x0: -10,
        y0: -10,
        x1: 100,
        y1: 100,
    };

    fn total(frags: &[HairFragment]) -> f64 {
        frags.iter().map(|f| f.dalpha).sum()
    }

    #[test]
    fn clipping_a_square_gives_its_overlap() {
        let sq = [
            DVec2::new(0.5, 0.5),
            DVec2::new(1.5, 0.5),
            DVec2::new(1.5, 1.5),
            DVec2::new(0.5, 1.5),
        ];
        for (px, py) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let (a, c) = clip_to_pixel(&sq, px, py);
            assert!((a - 0.25).abs() < 1e-15);
            let expect = DVec2::new(
                px as f64 + if px == 0 { 0.75 } else { 0.25 },
                py as f64 + if py == 0 { 0.75 } else { 0.25 },
            );
            assert!((c - expect).length() < 1e-12, "{c} {expect}");
        }
        assert_eq!(clip_to_pixel(&sq, 2, 0).0, 0.0);
    }

    #[test]
    fn a_tip_inside_one_pixel_takes_the_area_its_clipping_gives() {
        // Tips wholly inside a pixel, at random places and directions:
        // the closed form and the half-disc clipped to the pixel agree to
        // rounding, and the fragment holds it.
        let mut rng = crate::rng::Rng::keyed(11, 0);
        for _ in 0..500 {
            let r = 0.002 + 0.2 * rng.uniform();
            let c = DVec2::new(
                3.0 + r + (1.0 - 2.0 * r) * rng.uniform(),
                5.0 + r + (1.0 - 2.0 * r) * rng.uniform(),
            );
            let a = 2.0 * std::f64::consts::PI * rng.uniform();
            let toward = DVec2::new(a.cos(), a.sin());
            let clipped = crate::disc::half_disc_in_pixel(c, r, toward, 3, 5);
            assert!(
                (clipped / crate::disc::half_disc_area(r) - 1.0).abs() <= 1e-12,
                "{clipped}"
            );
            let tip = ShadedVertex {
                xy: c,
                ..vertex(0.0, 0.0, 2.0 * r)
            };
            let before = ShadedVertex {
                xy: c - toward * 1e-3,
                ..tip
            };
            let mut rz = StrandRasterizer::default();
            let rect = PixelRect {
                x0: 0,
                y0: 0,
                x1: 8,
                y1: 8,
            };
            rz.index_pixels(rect);
            rz.tip_cap(&before, &tip, rect);
            let mut out = Vec::new();
            rz.flush(&mut out);
            assert_eq!(out.len(), 1);
            assert_eq!(
                (out[0].pixel, out[0].dalpha),
                (rect.index(3, 5), crate::disc::half_disc_area(r))
            );
        }
    }

    #[test]
    fn a_round_tip_adds_half_a_disc() {
        // Width w over length L, and a half-disc of radius w/2 at the tip:
        // w·L + π(w/2)²/2, and the root stays square.
        let mut r = StrandRasterizer::default();
        let big = PixelRect {
            x0: -100,
            y0: -100,
            x1: 200,
            y1: 200,
        };
        for (w, angle) in [(0.003, 0.3), (0.4, 1.1), (0.9, 2.6)] {
            let len = 23.9;
            let (c, s) = (f64::cos(angle), f64::sin(angle));
            let v = [vertex(10.3, 20.6, w), vertex(10.3 + len * c, 20.6 + len * s, w)];
            let mut out = Vec::new();
            r.rasterize_with_tip(&v, 1.0, big, false, true, &mut out);
            let expect = w * len + 0.5 * std::f64::consts::PI * 0.25 * w * w;
            assert!(
                ((total(&out) - expect) / expect).abs() < 1e-9,
                "w {w}: {} vs {expect}",
                total(&out)
            );
            // One fragment per pixel, cap and ribbon merged.
            let mut pixels: Vec<u32> = out.iter().map(|f| f.pixel).collect();
            pixels.sort_unstable();
            pixels.dedup();
            assert_eq!(pixels.len(), out.len());
        }
    }

    #[test]
    fn straight_strand_total_is_width_times_length() {
        let mut r = StrandRasterizer::default();
        for (w, angle) in [(0.003, 0.3), (0.05, 1.1), (0.5, 2.0), (2.5, 0.77)] {
            let len: f64 = 37.3;
            let (c, s) = (f64::cos(angle), f64::sin(angle));
            let a = DVec2::new(20.2, 30.7);
            let v = [
                vertex(a.x, a.y, w),
                vertex(a.x + 0.4 * len * c, a.y + 0.4 * len * s, w),
                vertex(a.x + len * c, a.y + len * s, w),
            ];
            let mut out = Vec::new();
            r.rasterize(
                &v,
                1.0,
                PixelRect {
                    x0: -100,
                    y0: -100,
                    x1: 200,
                    y1: 200,
                },
                false,
                &mut out,
            );
            let sum = total(&out);
            if w < 1.0 {
                // Below a pixel width no fragment saturates.
                assert!(
                    ((sum - w * len) / (w * len)).abs() < 1e-9,
                    "w {w}: {sum} vs {}",
                    w * len
                );
            }
            assert!(out.iter().all(|f| f.dalpha <= 1.0));
        }
    }

    #[test]
    fn pieces_of_one_hair_in_one_pixel_merge() {
        let mut r = StrandRasterizer::default();
        // A short hair wholly inside pixel (3, 3), diced into four pieces.
        let v = [vertex(3.1, 3.5, 0.01), vertex(3.9, 3.5, 0.01)];
        let mut out = Vec::new();
        r.rasterize(&v, 0.2, BIG, false, &mut out);
        assert_eq!(out.len(), 1);
        assert!((out[0].dalpha - 0.008).abs() < 1e-15);
    }

    #[test]
    fn wide_ribbon_tends_to_the_resolved_limit() {
        // A ribbon 5 px wide fully covers the pixels along its middle: δα = 1.
        let mut r = StrandRasterizer::default();
        let v = [vertex(0.0, 10.5, 5.0), vertex(30.0, 10.5, 5.0)];
        let mut out = Vec::new();
        r.rasterize(&v, 1.0, BIG, false, &mut out);
        let rect = BIG;
        let mid = out.iter().find(|f| f.pixel == rect.index(15, 10)).unwrap();
        assert!((mid.dalpha - 1.0).abs() < 1e-12);
        // Rows 8..=12 are fully covered; the ribbon spans y 8.0..13.0.
        let edge = out.iter().find(|f| f.pixel == rect.index(15, 13));
        assert!(edge.is_none());
    }

    #[test]
    fn window_restricts_output_without_changing_it() {
        let mut r = StrandRasterizer::default();
        let v = [vertex(1.3, 1.2, 0.01), vertex(9.7, 6.1, 0.02), vertex(15.2, 2.2, 0.01)];
        let (mut all, mut left, mut right) = (Vec::new(), Vec::new(), Vec::new());
        let full = rect(0, 0, 16, 8);
        r.rasterize(&v, 1.0, full, false, &mut all);
        let lr = rect(0, 0, 8, 8);
        let rr = rect(8, 0, 16, 8);
        r.rasterize(&v, 1.0, lr, false, &mut left);
        r.rasterize(&v, 1.0, rr, false, &mut right);
        assert_eq!(all.len(), left.len() + right.len());
        let s = total(&left) + total(&right);
        assert!((s - total(&all)).abs() < 1e-15);
    }

    #[test]
    fn a_tiles_pixel_table_and_a_large_rectangles_hash_merge_alike() {
        // A curly hair that comes back to its pixels many times, with a
        // round tip: rasterized into a tile (pixels indexed by table) and
        // into a rectangle too large for the table (indexed by hash), it
        // gives the same fragments, in the same order, bit for bit.
        let v: Vec<ShadedVertex> = (0..60)
            .map(|i| {
                let a = i as f64 * 0.7;
                vertex(
                    20.0 + 6.0 * a.cos() + 0.1 * a,
                    20.0 + 5.0 * a.sin(),
                    0.05 + 0.001 * i as f64,
                )
            })
            .collect();
        let tile = rect(0, 0, 64, 64);
        let large = rect(-600, -600, 600, 600);
        assert!(tile.width() * tile.height() <= DIRECT_PIXELS && large.width() * large.height() > DIRECT_PIXELS);
        let mut r = StrandRasterizer::default();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        r.rasterize_with_tip(&v, 1.0, tile, false, true, &mut a);
        r.rasterize_with_tip(&v, 1.0, large, false, true, &mut b);
        assert!(a.len() > 50);
        assert_eq!(a.len(), b.len());
        for (f, g) in a.iter().zip(&b) {
            let (p, q) = (tile.position(f.pixel), large.position(g.pixel));
            assert_eq!((p.0 as i32, p.1 as i32), (q.0 as i32, q.1 as i32));
            assert_eq!((f.dalpha, f.color, f.depth), (g.dalpha, g.color, g.depth));
        }
        // Each pixel once: the pieces of every pass through it merged.
        let mut pixels: Vec<u32> = a.iter().map(|f| f.pixel).collect();
        pixels.sort_unstable();
        pixels.dedup();
        assert_eq!(pixels.len(), a.len());
    }

    /// Point-in-convex-polygon by the sign of every edge's cross product.
    fn inside(poly: &[DVec2], p: DVec2) -> bool {
        let mut sign = 0.0;
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let c = (b - a).perp_dot(p - a);
            if c != 0.0 {
                if sign != 0.0 && c.signum() != sign {
                    return false;
                }
                sign = c.signum();
            }
        }
        true
    }

    /// Brute force: the fraction of an n×n grid of points in the pixel that
    /// fall inside the polygon.
    fn supersampled(poly: &[DVec2], px: i32, py: i32, n: usize) -> f64 {
        crate::disc::supersampled(|p| inside(poly, p), px, py, n)
    }

    #[test]
    fn per_pixel_coverage_matches_supersampling() {
        // A straight, tapered strand diced into many pieces: its ribbon is
        // one trapezoid, which brute force samples directly.
        let mut r = StrandRasterizer::default();
        let n = 1024;
        for (w0, w1) in [(0.004, 0.002), (0.05, 0.03), (0.4, 0.2), (3.0, 1.5)] {
            let (a, b) = (DVec2::new(2.31, 3.17), DVec2::new(9.83, 6.62));
            let v = [
                ShadedVertex {
                    xy: a,
                    depth: 1.0,
                    width: w0,
                    opacity: 1.0,
                    color: DVec3::ONE,
                    motion: DVec2::ZERO,
                },
                ShadedVertex {
                    xy: b,
                    depth: 1.0,
                    width: w1,
                    opacity: 1.0,
                    color: DVec3::ONE,
                    motion: DVec2::ZERO,
                },
            ];
            let mut out = Vec::new();
            r.rasterize(&v, 0.7, BIG, false, &mut out);
            let d = (b - a).normalize();
            let nrm = DVec2::new(-d.y, d.x);
            let poly = [
                a + nrm * (0.5 * w0),
                b + nrm * (0.5 * w1),
                b - nrm * (0.5 * w1),
                a - nrm * (0.5 * w0),
            ];
            let mut compared = 0;
            for f in &out {
                let (px, py) = (
                    BIG.x0 + (f.pixel as usize % BIG.width()) as i32,
                    BIG.y0 + (f.pixel as usize / BIG.width()) as i32,
                );
                let brute = supersampled(&poly, px, py, n);
                // A 1024² grid errs by a few 1e-6 on these slopes (its
                // boundary errors cancel); 2e-5 is 1% of the thinnest δα.
                let tol = 2e-5;
                assert!(
                    (f.dalpha - brute).abs() <= tol,
                    "w {w0}: pixel ({px},{py}) exact {} brute {brute}",
                    f.dalpha
                );
                if f.dalpha > 0.01 * w0 {
                    compared += 1;
                }
            }
            assert!(compared >= 8, "too few pixels compared: {compared}");
        }
    }
}
#[cfg(test)]
mod scan {
    use super::*;

    /// Scanning a quad row by row gives, in every pixel of a rectangle
    /// that cuts it anywhere, the area and centroid that clipping the quad
    /// to that pixel alone gives (an independent computation), to 1e-12:
    /// short quads, which are cut row after row, and quads over 64 pixels
    /// across, which are clipped band by band.
    #[test]
    fn scanning_gives_each_pixel_the_area_clipping_gives() {
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut long = 0;
        for case in 0..20000 {
            let a = DVec2::new(rnd() * 40.0 - 5.0, rnd() * 40.0 - 5.0);
            let reach = if case % 10 == 0 { 200.0 } else { 20.0 };
            let b = a + DVec2::new(rnd() * reach - 0.5 * reach, rnd() * reach - 0.5 * reach);
            let (wa, wb) = (rnd() * 0.5, rnd() * 0.5);
            let Some((_, _, quad)) = ribbon(a, b, wa, wb) else {
                continue;
            };
            long += ((a.x - b.x).abs().max((a.y - b.y).abs()) > 65.0) as u32;
            let rect = PixelRect {
                x0: 3,
                y0: 5,
                x1: 30,
                y1: 28,
            };
            let mut got = std::collections::HashMap::new();
            scan_quad(&quad, rect, |x, y, area, centroid| {
                let e: &mut (f64, DVec2) = got.entry((x, y)).or_insert((0.0, DVec2::ZERO));
                e.0 += area;
                e.1 += centroid * area;
            });
            for y in rect.y0..rect.y1 {
                for x in rect.x0..rect.x1 {
                    let (e, c) = clip_to_pixel(&quad, x, y);
                    let (g, m) = got.get(&(x, y)).copied().unwrap_or((0.0, DVec2::ZERO));
                    assert!(
                        e <= 1e-9 || (m / g - c).length() < 1e-9,
                        "case {case} pixel {x},{y}: centroid {:?} vs {c:?}",
                        m / g
                    );
                    assert!(
                        (e - g).abs() < 1e-12,
                        "case {case} pixel {x},{y}: {g} vs {e}; quad {quad:?}"
                    );
                }
            }
        }
        assert!(long > 1000, "{long} long quads");
    }
}
