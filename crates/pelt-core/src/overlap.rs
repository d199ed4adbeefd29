//! Exact overlap within a pixel: `hiding = "exact"`.
//!
//! The paper composites the hairs of a pixel as if each were placed
//! independently of the others: α = 1 − Π(1 − δα). Real hairs overlap in
//! particular ways: two crossing hairs share a parallelogram of area
//! w₁w₂/sin θ, and parallel hairs side by side share nothing. Here each
//! hair's coverage in the pixel is its outline (the convex pieces the
//! rasterizer clipped, [`Outline`]); going from the nearest hair to the
//! farthest, the part of a hair's outline that lies under nearer outlines is
//! cut away (or, behind a piece of opacity o, kept with weight 1 − o). What
//! is left, as a fraction of the outline's area, scales the hair's exact δα:
//!
//! ```text
//! δα'_k = δα_k · area(outline_k ∖ ∪_{j nearer} outline_j) / area(outline_k)
//! i = Σ δα'_k δi_k,   α = Σ δα'_k
//! ```
//!
//! For opaque hairs α is then the area of the union of their coverage: a
//! hair alone keeps its δα, hairs that tile the pixel give α = 1. The area
//! is measured along lanes of each outline ([`LANES`]); docs/hiding.md
//! derives it and gives its accuracy and cost.

use glam::{DVec2, DVec3};

use crate::composite::HairPixel;
use crate::coverage::Outline;
use crate::hide::Fragment;

/// Lanes per outline: lines along the ribbon at the midpoints of this many
/// equal strips of its width. Along a lane the covered length is exact; a
/// hair crossing another covers every lane alike, so crossings are exact at
/// any lane count. An edge of a nearer hair running along the ribbon
/// (parallel hairs half over one another), and holes narrower than the
/// lanes' spacing among many crossing hairs, are resolved to 1/LANES of
/// the width: on random strips covering 99.97 % of a pixel, 8 lanes err
/// by 2·10⁻⁴ in α, 16 by 3·10⁻⁵.
pub const LANES: usize = 8;

/// The most nearer outlines one hair is tested against. Dense fur reaches
/// about 1,500; the cap is for hostile input (a hundred thousand hairs side
/// by side in one pixel), where it keeps the work per hair bounded: the
/// nearer hairs beyond it cover what the tested ones leave of the hair as
/// independent hairs would, by Π(1 − δα), the paper's compositing.
pub const MAX_TESTS: usize = 8192;

/// Once the hairs composited so far leave less than this of the pixel
/// uncovered, the ones behind are not measured: all of them together could
/// add at most this much.
const COVERED: f64 = 1e-7;

/// An outline ready to test against: its corners counter-clockwise, its box.
#[derive(Clone, Copy)]
struct Cutter {
    corners: [DVec2; 4],
    lo: DVec2,
    hi: DVec2,
    /// ln(1 − opacity), of what passes through it: −∞ when opaque.
    log_transmit: f64,
    /// The cells of an 8×8 grid over the pixel that it may touch: two
    /// outlines without a cell in common cannot overlap.
    cells: u64,
}

impl Cutter {
    /// `None` for an outline of no area (seen end-on).
    fn new(o: &Outline) -> Option<Cutter> {
        let mut corners = o.points();
        let mut twice = 0.0;
        for i in 0..4 {
            twice += corners[i].perp_dot(corners[(i + 1) % 4]);
        }
        if twice.is_nan() || twice.abs() <= 1e-18 {
            return None;
        }
        if twice < 0.0 {
            corners.reverse();
        }
        let (lo, hi) = corners.iter().fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        Some(Cutter {
            corners,
            lo,
            hi,
            log_transmit: (1.0 - o.opacity as f64).ln(),
            cells: cells(&corners),
        })
    }

    /// Whether the two outlines may overlap: false when they share no
    /// cell or their boxes are apart. (A separating-axis test would drop
    /// a few more pairs, but cost more than the lanes it saves: the lanes
    /// of outlines that do not meet come out empty.)
    fn touches(&self, other: &Cutter) -> bool {
        self.cells & other.cells != 0
            && self.lo.x < other.hi.x
            && other.lo.x < self.hi.x
            && self.lo.y < other.hi.y
            && other.lo.y < self.hi.y
    }
}

/// Cells of the pixel's 8×8 grid (bit 8·row + column) that the convex
/// quadrilateral `q` may touch: in each row, the columns between the
/// least and the greatest x it reaches there, slightly widened.
fn cells(q: &[DVec2; 4]) -> u64 {
    const G: f64 = 8.0;
    let mut mask = 0u64;
    for row in 0..8 {
        let (y0, y1) = (row as f64 / G, (row + 1) as f64 / G);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..4 {
            let (p, r) = (q[i], q[(i + 1) % 4]);
            // The part of edge p→r with y in [y0, y1]: its x at both ends.
            let (a, b) = if p.y <= r.y { (p, r) } else { (r, p) };
            if b.y < y0 || a.y > y1 {
                continue;
            }
            let x_at = |y: f64| {
                if b.y > a.y {
                    a.x + (b.x - a.x) * ((y - a.y) / (b.y - a.y))
                } else {
                    a.x
                }
            };
            let (xa, xb) = (x_at(y0.max(a.y)), x_at(y1.min(b.y)));
            if b.y == a.y {
                lo = lo.min(a.x.min(b.x));
                hi = hi.max(a.x.max(b.x));
            }
            lo = lo.min(xa.min(xb));
            hi = hi.max(xa.max(xb));
        }
        if lo > hi {
            continue;
        }
        let c0 = ((lo * G - 1e-6).floor().max(0.0)) as u32;
        let c1 = ((hi * G + 1e-6).floor().min(G - 1.0)) as i64;
        if c1 < 0 || c0 as i64 > c1 || c0 >= 8 {
            continue;
        }
        let bits = ((1u64 << (c1 as u32 - c0 + 1)) - 1) << c0;
        mask |= bits << (8 * row);
    }
    mask
}

/// `[lo, hi]` narrowed to where `q + p·t ≥ 0` (one step of Liang–Barsky);
/// `None` when nothing is left.
#[inline]
fn keep_where(lo: f64, hi: f64, q: f64, p: f64) -> Option<(f64, f64)> {
    let (lo, hi) = if p > 0.0 {
        (lo.max(-q / p), hi)
    } else if p < 0.0 {
        (lo, hi.min(-q / p))
    } else if q < 0.0 {
        return None;
    } else {
        (lo, hi)
    };
    (lo < hi).then_some((lo, hi))
}

/// The parameter interval of `p0 + t·d` inside the unit square (the pixel).
fn clip_to_pixel(p0: DVec2, d: DVec2) -> Option<(f64, f64)> {
    [(p0.x, d.x), (1.0 - p0.x, -d.x), (p0.y, d.y), (1.0 - p0.y, -d.y)]
        .into_iter()
        .try_fold((0.0, 1.0), |(lo, hi), (q, p)| keep_where(lo, hi, q, p))
}

/// Scratch space for [`Overlap::composite_exact`], reused across pixels.
pub struct Overlap {
    /// The most nearer outlines one hair is tested against ([`MAX_TESTS`]).
    max_tests: usize,
    /// Σ ln(1 − δα) over the fragments nearer than each (those wholly
    /// hidden left out): what hairs beyond the cap let through, taken as
    /// independent.
    clear_log: Vec<f64>,
    cutters: Vec<Cutter>,
    /// Each fragment's cutters, `cutters[start[k]..start[k + 1]]`.
    start: Vec<usize>,
    /// Which nearer cutters touch the fragment in hand.
    near: Vec<usize>,
    /// Fragments wholly under nearer opaque ones: no longer occluders.
    hidden: Vec<bool>,
    /// Each lane's covered intervals: (start, end, ln transmission).
    lanes: [Vec<(f64, f64, f64)>; LANES],
}

impl Default for Overlap {
    fn default() -> Self {
        Overlap::with_max_tests(MAX_TESTS)
    }
}

impl Overlap {
    /// Scratch space that tests a hair against at most `max_tests` nearer
    /// outlines (the default is [`MAX_TESTS`]).
    pub fn with_max_tests(max_tests: usize) -> Self {
        Overlap {
            max_tests,
            clear_log: Vec::new(),
            cutters: Vec::new(),
            start: Vec::new(),
            near: Vec::new(),
            hidden: Vec::new(),
            lanes: Default::default(),
        }
    }

    /// Composites one pixel's fragments, ordered near to far, with their
    /// exact overlap; `outlines(k)` are fragment k's outlines. n and the
    /// δα sum (the diagnostics) count every fragment at its own δα.
    pub fn composite_exact<'o>(
        &mut self,
        near_to_far: &[Fragment],
        outlines: impl Fn(usize) -> &'o [Outline],
    ) -> HairPixel {
        // Fragment k's cutters are made when k is reached: those behind
        // the point where the pixel is covered are never needed.
        self.cutters.clear();
        self.start.clear();
        self.start.push(0);
        self.clear_log.clear();
        self.clear_log.push(0.0);
        let mut p = HairPixel::default();
        self.hidden.clear();
        self.hidden.resize(near_to_far.len(), false);
        for (k, f) in near_to_far.iter().enumerate() {
            let dalpha = f.dalpha as f64;
            p.n += 1;
            p.dalpha_sum += dalpha;
            if p.alpha >= 1.0 - COVERED {
                continue; // the pixel is covered: nothing behind it shows
            }
            self.cutters.extend(outlines(k).iter().filter_map(Cutter::new));
            self.start.push(self.cutters.len());
            let untested_from = self.find_nearer(k);
            let fraction = self.visible_fraction(outlines(k));
            // An opaque hair wholly under nearer ones hides nothing they do
            // not: it need not be tested against the hairs behind it.
            self.hidden[k] = fraction == 0.0 && self.opaque(k);
            // Past the cap, the nearer hairs it was not tested against
            // cover what the others leave of it as the paper's compositing
            // has them cover it: independently.
            let fraction = match untested_from {
                Some(from) => fraction * (self.clear_log[k] - self.clear_log[from]).exp(),
                None => fraction,
            };
            let last = self.clear_log[k];
            let clear = if self.hidden[k] {
                0.0
            } else {
                (-dalpha.min(1.0 - 1e-9)).ln_1p()
            };
            self.clear_log.push(last + clear);
            let visible = dalpha * fraction;
            let [r, g, b] = f.color.map(|c| c as f64);
            p.color += DVec3::new(r, g, b) * visible;
            p.alpha = (p.alpha + visible).min(1.0);
        }
        p
    }

    /// Whether all of fragment k's outlines are opaque.
    fn opaque(&self, k: usize) -> bool {
        self.cutters[self.start[k]..self.start[k + 1]]
            .iter()
            .all(|c| c.log_transmit == f64::NEG_INFINITY)
    }

    /// Collects into `near` the cutters of the fragments before k that may
    /// overlap fragment k's, testing at most `max_tests` of them. Returns
    /// where the testing stopped, when it did: the first nearer fragment
    /// none of whose outlines was tested.
    fn find_nearer(&mut self, k: usize) -> Option<usize> {
        let mine = self.start[k]..self.start[k + 1];
        self.near.clear();
        let mut tests = 0;
        for j in 0..k {
            if self.hidden[j] {
                continue;
            }
            for c in self.start[j]..self.start[j + 1] {
                if tests == self.max_tests {
                    return Some(if c == self.start[j] { j } else { j + 1 });
                }
                tests += 1;
                let cutter = &self.cutters[c];
                if self.cutters[mine.clone()].iter().any(|o| o.touches(cutter)) {
                    self.near.push(c);
                }
            }
        }
        None
    }

    /// The fraction of a fragment's outline `own` (in the pixel) not under the
    /// cutters [`Self::find_nearer`] collected, weighted by what those let
    /// through; 1 when none touches it.
    fn visible_fraction(&mut self, own: &[Outline]) -> f64 {
        if self.near.is_empty() {
            return 1.0;
        }
        let (mut total, mut left) = (0.0, 0.0);
        for o in own {
            let [c0, c1, c2, c3] = o.points();
            // Lane f runs from a(f) = c0 + f (c3 − c0) to b(f) = c1 + f (c2 − c1),
            // between the ribbon's two long sides: lanes equally spaced
            // across its width, so their lengths weigh its area.
            let (a0, da) = (c0, c3 - c0);
            let (d0, dd) = (c1 - c0, (c2 - c1) - (c3 - c0));
            let mut span = [(0.0f64, 0.0f64, 0.0f64); LANES];
            for (lane, s) in span.iter_mut().enumerate() {
                let f = (lane as f64 + 0.5) / LANES as f64;
                let (p0, d) = (a0 + da * f, d0 + dd * f);
                if let Some((t0, t1)) = clip_to_pixel(p0, d) {
                    *s = (t0, t1, d.length());
                    total += s.2 * (t1 - t0);
                }
            }
            for lane in &mut self.lanes {
                lane.clear();
            }
            for &c in &self.near {
                let cutter = &self.cutters[c];
                // Each edge's test along lane f, e × (a(f) + t d(f) − e0) ≥ 0,
                // is q(f) + t p(f) ≥ 0 with q and p linear in f.
                let mut qp = [(0.0, 0.0, 0.0, 0.0); 4];
                for (i, e) in qp.iter_mut().enumerate() {
                    let (ea, eb) = (cutter.corners[i], cutter.corners[(i + 1) % 4]);
                    let edge = eb - ea;
                    *e = (
                        edge.perp_dot(a0 - ea),
                        edge.perp_dot(da),
                        edge.perp_dot(d0),
                        edge.perp_dot(dd),
                    );
                }
                for (lane, &(t0, t1, len)) in span.iter().enumerate() {
                    if len == 0.0 {
                        continue;
                    }
                    let f = (lane as f64 + 0.5) / LANES as f64;
                    let inside = qp.iter().try_fold((t0, t1), |(lo, hi), &(q0, dq, p0, dp)| {
                        keep_where(lo, hi, q0 + dq * f, p0 + dp * f)
                    });
                    if let Some((lo, hi)) = inside {
                        self.lanes[lane].push((lo, hi, cutter.log_transmit));
                    }
                }
            }
            for (lane, &(t0, t1, len)) in span.iter().enumerate() {
                if len > 0.0 {
                    left += len * uncovered(&mut self.lanes[lane], t0, t1);
                }
            }
        }
        if total.is_nan() || total <= 0.0 {
            return 1.0;
        }
        (left / total).clamp(0.0, 1.0)
    }
}

/// The measure of `[t0, t1]` not under the covers `events` (start, end,
/// ln transmission), each weighting what it covers by its transmission.
fn uncovered(events: &mut [(f64, f64, f64)], t0: f64, t1: f64) -> f64 {
    if events.is_empty() {
        return t1 - t0;
    }
    events.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    if events.iter().all(|e| e.2 == f64::NEG_INFINITY) {
        // Opaque covers only: the length of their union, subtracted.
        let mut covered = 0.0;
        let (mut s, mut e) = (events[0].0, events[0].1);
        for &(a, b, _) in &events[1..] {
            if a > e {
                covered += e - s;
                (s, e) = (a, b);
            } else {
                e = e.max(b);
            }
        }
        covered += e - s;
        return (t1 - t0 - covered).max(0.0);
    }
    // Partly transparent covers: sweep their ends, weighting each
    // stretch by the product of the transmissions over it.
    let mut ends: Vec<(f64, usize)> = Vec::with_capacity(2 * events.len());
    for (i, e) in events.iter().enumerate() {
        ends.push((e.0, i));
        ends.push((e.1, i));
    }
    ends.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let mut active = vec![false; events.len()];
    let (mut opaque, mut log_t) = (0usize, 0.0f64);
    let (mut at, mut visible) = (t0, 0.0);
    for (t, i) in ends {
        if opaque == 0 {
            visible += (t - at) * log_t.exp();
        }
        at = t;
        let lt = events[i].2;
        let sign = if active[i] { -1.0 } else { 1.0 };
        active[i] = !active[i];
        if lt == f64::NEG_INFINITY {
            opaque = if sign > 0.0 { opaque + 1 } else { opaque - 1 };
        } else {
            log_t += sign * lt;
        }
    }
    visible += t1 - at;
    visible.clamp(0.0, t1 - t0)
}

#[cfg(test)]
mod tests_support {
    use super::*;
    use crate::coverage::{PixelRect, StrandRasterizer};
    use crate::hide::{composite_pixel, Hiding};
    use crate::strand::ShadedVertex;

    pub const PIXEL_00: PixelRect = PixelRect {
        x0: 0,
        y0: 0,
        x1: 1,
        y1: 1,
    };

    /// Pixel (0, 0)'s fragment of a straight ribbon a→b of width `w`, at
    /// `depth`, with its outlines.
    pub fn ribbon(a: DVec2, b: DVec2, w: f64, opacity: f64, hair: u32, depth: f32) -> (Fragment, Vec<Outline>) {
        let v = |xy: DVec2| ShadedVertex {
            xy,
            depth: depth as f64,
            width: w,
            opacity,
            color: DVec3::ONE,
            motion: DVec2::ZERO,
        };
        let mut r = StrandRasterizer::default();
        r.record_outlines = true;
        let mut out = Vec::new();
        r.rasterize(&[v(a), v(b)], 0.37, PIXEL_00, false, &mut out);
        assert_eq!(out.len(), 1);
        let f = Fragment {
            pixel: 0,
            hair,
            depth,
            dalpha: out[0].dalpha as f32,
            color: [1.0; 3],
        };
        (f, r.outlines(0).to_vec())
    }

    pub fn exact(frags: &[(Fragment, Vec<Outline>)]) -> HairPixel {
        let mut sorted: Vec<&(Fragment, Vec<Outline>)> = frags.iter().collect();
        sorted.sort_by(|a, b| a.0.depth.total_cmp(&b.0.depth));
        let near_to_far: Vec<Fragment> = sorted.iter().map(|f| f.0).collect();
        Overlap::default().composite_exact(&near_to_far, |k| &sorted[k].1)
    }

    pub fn independent(frags: &[(Fragment, Vec<Outline>)]) -> HairPixel {
        let mut f: Vec<Fragment> = frags.iter().map(|f| f.0).collect();
        composite_pixel(&mut f, Hiding::Depth)
    }

    pub fn through_centre(angle: f64) -> (DVec2, DVec2) {
        let d = DVec2::new(angle.cos(), angle.sin()) * 2.0;
        (DVec2::splat(0.5) - d, DVec2::splat(0.5) + d)
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::*;
    use super::*;
    use crate::coverage::StrandRasterizer;

    #[test]
    fn crossing_ribbons_cover_their_union() {
        // A short horizontal ribbon and a long one at θ to it, crossing at
        // the centre: they share a parallelogram of area w₁w₂/sin θ.
        // (Were the first as long as the pixel is wide, independence would
        // be exact too: it would cover the fraction w₁ of every vertical.)
        let (w1, w2) = (0.1, 0.08);
        let (a, b) = (DVec2::new(0.25, 0.5), DVec2::new(0.75, 0.5));
        for degrees in [90.0f64, 60.0, 45.0, 30.0] {
            let theta = degrees.to_radians();
            let (c, d) = through_centre(theta);
            let near = ribbon(a, b, w1, 1.0, 0, 1.0);
            let far = ribbon(c, d, w2, 1.0, 1, 2.0);
            let (d1, d2) = (near.0.dalpha as f64, far.0.dalpha as f64);
            let union = d1 + d2 - w1 * w2 / theta.sin();
            let p = exact(&[near.clone(), far.clone()]);
            assert!(
                (p.alpha - union).abs() < 1e-6,
                "θ {degrees}: α {} union {union}",
                p.alpha
            );
            assert_eq!(p.n, 2);
            // Independence errs here by more than the tolerance.
            assert!((independent(&[near, far]).alpha - union).abs() > 1e-3);
            // Whichever is nearer, the union is the same.
            let swapped = exact(&[ribbon(a, b, w1, 1.0, 0, 2.0), ribbon(c, d, w2, 1.0, 1, 1.0)]);
            assert!((swapped.alpha - union).abs() < 1e-6);
        }
    }

    #[test]
    fn abutting_ribbons_tile_the_pixel() {
        // Ten parallel ribbons side by side, each a tenth of the pixel.
        let n = 10;
        let frags: Vec<_> = (0..n)
            .map(|i| {
                let y = (i as f64 + 0.5) / n as f64;
                ribbon(
                    DVec2::new(-0.5, y),
                    DVec2::new(1.5, y),
                    1.0 / n as f64,
                    1.0,
                    i,
                    1.0 + i as f32,
                )
            })
            .collect();
        let p = exact(&frags);
        assert!((p.alpha - 1.0).abs() < 1e-6, "α {}", p.alpha);
        // Compositing them as independent gives 1 − (1 − 1/n)^n, near 1 − 1/e.
        let q = independent(&frags);
        assert!((q.alpha - (1.0 - 0.9f64.powi(10))).abs() < 1e-6, "α {}", q.alpha);
        assert!((p.dalpha_sum - q.dalpha_sum).abs() < 1e-12 && p.n == q.n);
    }

    #[test]
    fn the_pieces_of_a_straight_ribbon_are_one_outline_and_a_bend_keeps_two() {
        // Pieces 0.37 px long: three or four of them in the pixel, recorded
        // as one trapezoid whose area in the pixel is the fragment's δα.
        // Across a bend the sides do not continue, and the two stay apart.
        let v = crate::coverage::tests::vertex;
        let mut r = StrandRasterizer::default();
        r.record_outlines = true;
        let mut out = Vec::new();
        for degrees in [0.0f64, 30.0, 45.0, 80.0] {
            let (a, b) = through_centre(degrees.to_radians());
            out.clear();
            // Tapering, as a hair does: the width is linear along it.
            r.rasterize(&[v(a.x, a.y, 0.12), v(b.x, b.y, 0.04)], 0.37, PIXEL_00, false, &mut out);
            let outlines = r.outlines(0);
            assert_eq!(outlines.len(), 1, "{degrees}°");
            let quad = outlines[0].points();
            let (area, _) = crate::coverage::clip_to_pixel(&quad, 0, 0);
            assert!(
                (area - out[0].dalpha).abs() < 1e-6,
                "{degrees}°: {area} against {}",
                out[0].dalpha
            );
        }
        out.clear();
        r.rasterize(
            &[v(-1.0, 0.5, 0.1), v(0.5, 0.5, 0.1), v(2.0, 1.2, 0.1)],
            0.37,
            PIXEL_00,
            false,
            &mut out,
        );
        assert_eq!(r.outlines(0).len(), 2);
    }

    #[test]
    fn a_lone_hair_keeps_its_coverage() {
        let (a, b) = through_centre(0.7);
        let one = [ribbon(a, b, 0.07, 1.0, 0, 1.0)];
        let (p, q) = (exact(&one), independent(&one));
        assert_eq!(p.alpha, one[0].0.dalpha as f64);
        assert_eq!(
            (p.alpha, p.color, p.n, p.dalpha_sum),
            (q.alpha, q.color, q.n, q.dalpha_sum)
        );
        // And hairs that do not touch do not hide each other.
        let apart = [
            ribbon(DVec2::new(-0.5, 0.2), DVec2::new(1.5, 0.2), 0.1, 1.0, 0, 1.0),
            ribbon(DVec2::new(-0.5, 0.7), DVec2::new(1.5, 0.9), 0.1, 1.0, 1, 2.0),
        ];
        let sum: f64 = apart.iter().map(|f| f.0.dalpha as f64).sum();
        assert!((exact(&apart).alpha - sum).abs() < 1e-7);
    }

    #[test]
    fn a_translucent_hair_lets_through_what_it_does_not_stop() {
        // The near ribbon stops half the light: the far one loses half of
        // the overlap, not all of it.
        let (w1, w2) = (0.2, 0.15);
        let (a, b) = through_centre(0.0);
        let (c, d) = through_centre(1.0);
        let near = ribbon(a, b, w1, 0.5, 0, 1.0);
        let far = ribbon(c, d, w2, 1.0, 1, 2.0);
        let overlap = w1 * w2 / 1.0f64.sin();
        let expect = near.0.dalpha as f64 + far.0.dalpha as f64 - 0.5 * overlap;
        assert!((near.0.dalpha as f64 - 0.5 * w1).abs() < 1e-7);
        let p = exact(&[near, far]);
        assert!((p.alpha - expect).abs() < 1e-6, "α {} expected {expect}", p.alpha);
    }
}

#[cfg(test)]
mod random_strips {
    use super::tests_support::*;
    use super::*;
    use crate::rng::Rng;

    /// `n` strips of width `w` through pixel (0, 0), each placed and
    /// turned at random, nearest first; and the area of their union,
    /// supersampled on a 256² grid.
    fn strips(mut rng: Rng, n: usize, w: f64) -> (Vec<(Fragment, Vec<Outline>)>, f64) {
        let mut frags = Vec::new();
        let mut lines = Vec::new();
        for i in 0..n {
            let c = DVec2::new(rng.uniform(), rng.uniform());
            let angle = rng.uniform() * std::f64::consts::PI;
            let d = DVec2::new(angle.cos(), angle.sin());
            frags.push(ribbon(c - 2.0 * d, c + 2.0 * d, w, 1.0, i as u32, 1.0 + i as f32));
            lines.push((c, d));
        }
        let inside = |p: DVec2| lines.iter().any(|&(c, d)| (p - c).perp_dot(d).abs() <= 0.5 * w);
        (frags, crate::disc::supersampled(inside, 0, 0, 256))
    }

    #[test]
    fn random_strips_cover_their_supersampled_union() {
        // Strips placed independently at random: the exact mode against a
        // 1024² supersampling of their union, pixel by pixel, and its mean
        // over many pixels against the mean truth (no bias), also where
        // the hairs cover nearly all of the pixel.
        for (n, pixels) in [(10usize, 20u64), (40, 20), (192, 20)] {
            let (mut sum_e, mut sum_t, mut sum_i, mut worst) = (0.0, 0.0, 0.0, 0.0f64);
            for seed in 0..pixels {
                let (frags, truth) = strips(Rng::keyed(seed, n as u64), n, 0.05);
                let e = exact(&frags).alpha;
                sum_e += e;
                sum_t += truth;
                sum_i += independent(&frags).alpha;
                worst = worst.max((e - truth).abs());
            }
            let m = pixels as f64;
            eprintln!(
                "n {n}: mean exact {} independent {} truth {}, worst {worst}",
                sum_e / m,
                sum_i / m,
                sum_t / m
            );
            assert!(((sum_e - sum_t) / m).abs() < 1e-3, "n {n}: biased");
        }
    }

    #[test]
    fn past_the_cap_the_untested_hairs_cover_as_if_independent() {
        // 96 random strips tested against at most 8 nearer outlines each:
        // the hairs beyond the cap still cover what the tested ones leave,
        // as independent hairs would, instead of not at all. Uncounted,
        // they would fill the pixel far beyond its true coverage.
        let (n, pixels, w) = (96usize, 12u64, 0.02);
        let (mut capped, mut uncapped, mut truth) = (0.0, 0.0, 0.0);
        for seed in 0..pixels {
            let (frags, t) = strips(Rng::keyed(seed, 7), n, w);
            truth += t;
            let near_to_far: Vec<Fragment> = frags.iter().map(|f| f.0).collect();
            capped += Overlap::with_max_tests(8)
                .composite_exact(&near_to_far, |k| &frags[k].1)
                .alpha;
            uncapped += exact(&frags).alpha;
        }
        let m = pixels as f64;
        let (capped, uncapped, truth) = (capped / m, uncapped / m, truth / m);
        eprintln!("capped {capped} uncapped {uncapped} truth {truth}");
        assert!((uncapped - truth).abs() < 2e-3, "{uncapped} against {truth}");
        assert!((capped - truth).abs() < 0.02, "{capped} against {truth}");
    }
}
