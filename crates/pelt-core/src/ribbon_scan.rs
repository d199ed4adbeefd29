//! Scanning a straight ribbon by its chords.
//!
//! A grid line that crosses both long sides of a ribbon cuts it along a
//! *chord*. Two chords whose ends come in the same order along both sides
//! do not cross inside the ribbon, and when no other chord lies between
//! them, the part of the ribbon between them lies in one pixel: a
//! quadrilateral with two corners on each side. Its area and the
//! along-ribbon parameter of its centroid follow in closed form from the
//! four parameters where the chords meet the sides, without clipping a
//! polygon ([`part`]). A thin hair crosses a pixel boundary between
//! nearly every pair of its fragments, so nearly every fragment is such a
//! part.
//!
//! Where one column's chord and one row's cross (a pixel corner inside
//! the ribbon, about once every ten pixels of a hair a tenth of a pixel
//! wide), the four pixels around the corner take four polygons that are
//! closed forms too ([`Frame::corner`]). Only where more chords cross
//! between two clean ones, or a chord runs through an end of the ribbon,
//! is the stretch between the clean chords on either side clipped to its
//! pixels as a polygon ([`crate::coverage::scan_quad`]). The ways are
//! the same area, exactly in exact arithmetic; in f64 they agree to about
//! 1e-15 of a pixel.
//!
//! Every number depends on the ribbon alone, not on the rectangle of
//! pixels asked for, so tiles agree bit for bit where they meet.

use glam::DVec2;

use crate::coverage::{bounds, scan_quad, PixelRect, SPLIT_CELLS};

/// Where one grid line crosses the ribbon: the parameters along its `+`
/// and `−` sides (0 at the start, 1 at the end; outside [0, 1] where the
/// line runs through an end instead), and the line itself.
#[derive(Clone, Copy, Debug, Default)]
struct Chord {
    plus: f64,
    minus: f64,
    /// The line's coordinate: x for a column boundary, y for a row's.
    line: i32,
}

impl Chord {
    /// No more chords of a family: after every other.
    const NONE: Chord = Chord {
        plus: f64::INFINITY,
        minus: f64::INFINITY,
        line: 0,
    };
}

/// The grid lines along one axis strictly inside the quad's extent on it,
/// in the order the ribbon meets them. Both sides run across them the
/// same way, so the parameters of their chords grow on both sides.
struct Lines {
    /// The first line met, how many there are, and the step from one to
    /// the next.
    first: i32,
    count: i32,
    step: i32,
    /// The sides' starts on this axis and the reciprocals of how far they
    /// run along it.
    start: (f64, f64),
    per_run: (f64, f64),
}

impl Lines {
    /// The lines along `AXIS`; `None` where there are some but the sides
    /// `(plus, minus)` do not both run across them one way (a ribbon along
    /// a line, or one tapering across it).
    fn new<const AXIS: usize>(quad: &[DVec2; 4], (plus, minus): (DVec2, DVec2), (lo, hi): (f64, f64)) -> Option<Lines> {
        let (first, last) = (lo.floor() as i32 + 1, hi.ceil() as i32 - 1);
        let (p, m) = (plus[AXIS], minus[AXIS]);
        let per_run = (1.0 / p, 1.0 / m);
        let start = (quad[0][AXIS], quad[3][AXIS]);
        let count = (last - first + 1).max(0);
        let one_way = p > 0.0 && m > 0.0 || p < 0.0 && m < 0.0;
        if count > 0 && !(one_way && per_run.0.is_finite() && per_run.1.is_finite()) {
            return None;
        }
        let (first, step) = if p < 0.0 { (last, -1) } else { (first, 1) };
        Some(Lines {
            first,
            count,
            step,
            start,
            per_run,
        })
    }

    /// The chord of the line met `i`-th, or [`Chord::NONE`] past the last.
    #[inline(always)]
    fn chord(&self, i: i32) -> Chord {
        let line = self.first + i * self.step;
        let l = line as f64;
        let c = Chord {
            plus: (l - self.start.0) * self.per_run.0,
            minus: (l - self.start.1) * self.per_run.1,
            line,
        };
        if i < self.count {
            c
        } else {
            Chord::NONE
        }
    }
}

/// Where a part of the ribbon begins or ends: a chord that crosses no
/// other, or an end of the ribbon.
#[derive(Clone, Copy)]
struct Cut {
    /// Its parameters along the `+` and `−` sides, and the half width
    /// there.
    plus: f64,
    minus: f64,
    half_plus: f64,
    half_minus: f64,
    line: i32,
    kind: CutKind,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum CutKind {
    Start,
    Column,
    Row,
    End,
}

impl Cut {
    /// Its corners on the `+` and `−` sides of the ribbon of `quad`.
    fn corners(&self, quad: &[DVec2; 4]) -> (DVec2, DVec2) {
        let on_line = |corner: DVec2, to: DVec2, t: f64| {
            let mut p = corner + (to - corner) * t;
            // Exactly on the line, so that clipping there leaves no sliver.
            match self.kind {
                CutKind::Row => p.y = self.line as f64,
                _ => p.x = self.line as f64,
            }
            p
        };
        match self.kind {
            CutKind::Start => (quad[0], quad[3]),
            CutKind::End => (quad[1], quad[2]),
            _ => (
                on_line(quad[0], quad[1], self.plus),
                on_line(quad[3], quad[2], self.minus),
            ),
        }
    }
}

/// The ribbon of `quad` (its corners `[a+, b+, b−, a−]`, from
/// [`crate::coverage::ribbon`]: a→b along its middle, widths `wa` at a and
/// `wb` at b, the sides symmetric about the middle) in every pixel of
/// `rect` it touches, as `visit(px, py, area, s)` with area > 0 and `s`
/// the parameter along a→b of the part's centroid. Returns how the
/// parts were found: [`Scanned`].
///
/// The chords of the column and row boundaries come in two sequences,
/// each in order along both sides; merged by their `+` parameter, a chord
/// crosses no other inside the ribbon when its `−` parameter lies between
/// those of the other family's chords before and after it (the ends of
/// the ribbon counting as chords at 0 and 1), so that the test needs no
/// chord beyond the two next ones.
pub(crate) fn scan_ribbon(
    a: DVec2,
    d: DVec2,
    (wa, wb): (f64, f64),
    quad: &[DVec2; 4],
    rect: PixelRect,
    mut visit: impl FnMut(i32, i32, f64, f64),
) -> Scanned {
    let per_len2 = 1.0 / d.length_squared();
    let (lo, hi) = bounds(quad);
    if !(lo.is_finite() && hi.is_finite()) {
        return Scanned::default();
    }
    let (ox, oy) = (lo.x.floor() as i32, lo.y.floor() as i32);
    let (qx1, qy1) = (hi.x.floor() as i32, hi.y.floor() as i32);
    let window = (
        ox.max(rect.x0),
        oy.max(rect.y0),
        qx1.min(rect.x1 - 1),
        qy1.min(rect.y1 - 1),
    );
    if window.0 > window.2 || window.1 > window.3 {
        return Scanned::default();
    }
    let sides = (quad[1] - quad[0], quad[2] - quad[3]);
    let short = qx1 - ox < SPLIT_CELLS && qy1 - oy < SPLIT_CELLS;
    let lines = short.then(|| {
        (
            Lines::new::<0>(quad, sides, (lo.x, hi.x)),
            Lines::new::<1>(quad, sides, (lo.y, hi.y)),
        )
    });
    let Some((Some(columns), Some(rows))) = lines else {
        // Long (a light's segment, clipped band by band), or not crossed
        // one way: clipped as a polygon.
        scan_quad(quad, rect, |px, py, area, c| {
            visit(px, py, area, along(a, d, per_len2, c))
        });
        return Scanned {
            whole: true,
            ..Scanned::default()
        };
    };
    let ribbon = Frame {
        a,
        d,
        len: d.length(),
        per_len2,
        widths: (wa, wb),
        quad,
        rect,
        window,
        step: (columns.step, rows.step),
    };
    // The pixel the ribbon is in after the chords so far: each column
    // boundary moves it one column the way the ribbon runs, each row's one
    // row.
    let (mut px, mut py) = (first_cell(ox, hi.x, columns.step), first_cell(oy, hi.y, rows.step));
    let mut from = ribbon.cut(0.0, 0.0, 0, CutKind::Start);
    // The chords that cross others since the last clean cut: how many,
    // and the first two (with whether each is a row's).
    let mut crossed = Crossed::default();
    let mut scanned = Scanned::default();
    // Where the ribbon was at the last clean cut.
    let mut at_from = (px, py);
    // Chords taken of each family, and the `−` parameter of the last one
    // taken (0: the ribbon's start).
    let (mut i, mut j) = (0, 0);
    let (mut last_column, mut last_row) = (0.0f64, 0.0f64);
    // The next chord of each family; only the one taken is made again.
    let (mut column, mut row) = (columns.chord(0), rows.chord(0));
    for _ in 0..columns.count + rows.count {
        let is_row = row.plus < column.plus;
        let (c, other_next, other_last) = if is_row {
            (row, column.minus, last_column)
        } else {
            (column, row.minus, last_row)
        };
        let clean = (0.0..=1.0).contains(&c.plus)
            & (0.0..=1.0).contains(&c.minus)
            & (other_last <= c.minus)
            & (c.minus <= other_next);
        if clean {
            let kind = if is_row { CutKind::Row } else { CutKind::Column };
            let to = ribbon.cut(c.plus, c.minus, c.line, kind);
            ribbon.region((from, to), &crossed, at_from, (px, py), &mut visit, &mut scanned);
            from = to;
            crossed.count = 0;
        } else {
            crossed.add(c, is_row);
        }
        if is_row {
            py += rows.step;
            last_row = c.minus;
            j += 1;
            row = rows.chord(j);
        } else {
            px += columns.step;
            last_column = c.minus;
            i += 1;
            column = columns.chord(i);
        }
        if clean {
            at_from = (px, py);
        }
    }
    let end = ribbon.cut(1.0, 1.0, 0, CutKind::End);
    ribbon.region((from, end), &crossed, at_from, (px, py), &mut visit, &mut scanned);
    scanned
}

/// How a ribbon's parts were found, for tests and counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Scanned {
    /// Pixel corners inside the ribbon, their four parts in closed form.
    pub corners: usize,
    /// Stretches clipped as polygons (several corners close together, or
    /// a chord through an end).
    pub stretches: usize,
    /// Whether the whole ribbon was clipped as a polygon instead.
    pub whole: bool,
}

/// The chords between two clean cuts that cross others.
#[derive(Clone, Copy, Default)]
struct Crossed {
    count: u32,
    /// The first two, each with whether it is a row boundary's.
    first: [(Chord, bool); 2],
}

impl Crossed {
    #[inline(always)]
    fn add(&mut self, c: Chord, row: bool) {
        if let Some(slot) = self.first.get_mut(self.count as usize) {
            *slot = (c, row);
        }
        self.count += 1;
    }

    /// The two chords, when they are all there are, one a column's and one
    /// a row's, both meeting the sides within the ribbon: then they cross
    /// at the corner where their lines meet, inside it.
    #[inline(always)]
    fn corner(&self) -> Option<[(Chord, bool); 2]> {
        let within = |(c, _): &(Chord, bool)| (0.0..=1.0).contains(&c.plus) && (0.0..=1.0).contains(&c.minus);
        (self.count == 2 && self.first[0].1 != self.first[1].1 && self.first.iter().all(within)).then_some(self.first)
    }
}

/// What every part of one ribbon's scan shares.
struct Frame<'q> {
    /// The ribbon's start, direction, length and 1 / length².
    a: DVec2,
    d: DVec2,
    len: f64,
    per_len2: f64,
    /// Its widths at the start and the end, and its corners.
    widths: (f64, f64),
    quad: &'q [DVec2; 4],
    /// The pixels asked for, and those of them the quad's bounds touch
    /// (x0, y0, x1, y1, inclusive).
    rect: PixelRect,
    window: (i32, i32, i32, i32),
    /// The step from cell to cell as the ribbon crosses a column's or a
    /// row's boundary.
    step: (i32, i32),
}

impl Frame<'_> {
    /// The half width at parameter `s`.
    #[inline(always)]
    fn half(&self, s: f64) -> f64 {
        let (wa, wb) = self.widths;
        0.5 * (wa + (wb - wa) * s)
    }

    /// The cut across the ribbon at parameters `plus` and `minus` along
    /// its sides, on grid line `line`, with its half widths there.
    #[inline(always)]
    fn cut(&self, plus: f64, minus: f64, line: i32, kind: CutKind) -> Cut {
        Cut {
            plus,
            minus,
            half_plus: self.half(plus),
            half_minus: self.half(minus),
            line,
            kind,
        }
    }

    #[inline(always)]
    fn inside(&self, (px, py): (i32, i32)) -> bool {
        let w = self.window;
        px >= w.0 && px <= w.2 && py >= w.1 && py <= w.3
    }

    /// The ribbon between clean cuts `from` and `to`, with the chords
    /// `crossed` between them; `at_from` is the pixel just past `from`,
    /// `at_to` the one just before `to`; `scanned` counts how.
    #[inline(always)]
    fn region(
        &self,
        (from, to): (Cut, Cut),
        crossed: &Crossed,
        at_from: (i32, i32),
        at_to: (i32, i32),
        visit: &mut impl FnMut(i32, i32, f64, f64),
        scanned: &mut Scanned,
    ) {
        if crossed.count == 0 {
            if self.inside(at_to) {
                let (area, s) = part(from, to, self.len);
                if area > 0.0 {
                    visit(at_to.0, at_to.1, area, s);
                }
            }
            return;
        }
        if let Some(pair) = crossed.corner() {
            self.corner((from, to), pair, at_from, visit);
            scanned.corners += 1;
            return;
        }
        self.stretch((from, to), visit);
        scanned.stretches += 1;
    }

    /// The ribbon between clean cuts `from` and `to` across which one
    /// column's chord and one row's cross, at the pixel corner where their
    /// lines meet: four polygons around it, one in each pixel, in closed
    /// form (the shoelace formula in the ribbon's own frame, about the
    /// corner). `pair` holds the chord met first on the `+` side, then
    /// the other; `start` is the pixel before both.
    #[inline(never)]
    fn corner(
        &self,
        (from, to): (Cut, Cut),
        [(a, a_row), (b, _)]: [(Chord, bool); 2],
        start: (i32, i32),
        visit: &mut impl FnMut(i32, i32, f64, f64),
    ) {
        let (ap, am, bp, bm) = (a.plus, a.minus, b.plus, b.minus);
        let (x, y) = if a_row { (b.line, a.line) } else { (a.line, b.line) };
        let rel = DVec2::new(x as f64, y as f64) - self.a;
        // The corner's place along the ribbon and across it.
        let s_corner = rel.dot(self.d) * self.per_len2;
        let u_corner = self.d.perp_dot(rel) / self.len;
        // A point of the ribbon's side (`+` or `−`) at parameter s, about
        // the corner, in pixel units both ways.
        let plus = |s: f64, h: f64| DVec2::new((s - s_corner) * self.len, h - u_corner);
        let minus = |s: f64, h: f64| DVec2::new((s - s_corner) * self.len, -h - u_corner);
        let (a_plus, a_minus) = (plus(ap, self.half(ap)), minus(am, self.half(am)));
        let (b_plus, b_minus) = (plus(bp, self.half(bp)), minus(bm, self.half(bm)));
        let (f_plus, f_minus) = (plus(from.plus, from.half_plus), minus(from.minus, from.half_minus));
        let (t_plus, t_minus) = (plus(to.plus, to.half_plus), minus(to.minus, to.half_minus));
        let o = DVec2::ZERO;
        let (sa, sb) = (self.step_of(a_row), self.step_of(!a_row));
        let pieces = [
            (&[f_plus, a_plus, o, b_minus, f_minus][..], start),
            (&[a_plus, b_plus, o][..], (start.0 + sa.0, start.1 + sa.1)),
            (&[b_minus, a_minus, o][..], (start.0 + sb.0, start.1 + sb.1)),
            (
                &[b_plus, t_plus, t_minus, a_minus, o][..],
                (start.0 + sa.0 + sb.0, start.1 + sa.1 + sb.1),
            ),
        ];
        for (poly, pixel) in pieces {
            if !self.inside(pixel) {
                continue;
            }
            let (mut twice, mut moment) = (0.0, 0.0);
            for (k, p) in poly.iter().enumerate() {
                let q = poly[(k + 1) % poly.len()];
                let cross = p.x * q.y - q.x * p.y;
                twice += cross;
                moment += (p.x + q.x) * cross;
            }
            if twice != 0.0 {
                let s = s_corner + moment / (3.0 * twice * self.len);
                visit(pixel.0, pixel.1, 0.5 * twice.abs(), s.clamp(0.0, 1.0));
            }
        }
    }

    /// The stretch of the ribbon between cuts `from` and `to`, across which
    /// chords cross, clipped to each pixel it touches (of those asked for).
    #[inline(never)]
    fn stretch(&self, (from, to): (Cut, Cut), visit: &mut impl FnMut(i32, i32, f64, f64)) {
        let ((p1, p4), (p2, p3)) = (from.corners(self.quad), to.corners(self.quad));
        scan_quad(&[p1, p2, p3, p4], self.rect, |x, y, area, c| {
            visit(x, y, area, along(self.a, self.d, self.per_len2, c))
        });
    }

    /// The step in pixels across a row's boundary (`row`) or a column's.
    #[inline(always)]
    fn step_of(&self, row: bool) -> (i32, i32) {
        if row {
            (0, self.step.1)
        } else {
            (self.step.0, 0)
        }
    }
}

/// The parameter along the ribbon from `a` along `d` (1/|d|² being
/// `per_len2`) of the point `c`, held to [0, 1].
#[inline]
fn along(a: DVec2, d: DVec2, per_len2: f64, c: DVec2) -> f64 {
    ((c - a).dot(d) * per_len2).clamp(0.0, 1.0)
}

/// The cell the ribbon starts in along an axis, as its lines run up
/// (`step` 1: the quad's first cell, `first`) or down (its last, below
/// `hi`).
#[inline]
fn first_cell(first: i32, hi: f64, step: i32) -> i32 {
    if step < 0 {
        hi.ceil() as i32 - 1
    } else {
        first
    }
}

/// The part of the ribbon between cuts `from` and `to` that no chord
/// crosses, which lies in one pixel: its area, and the parameter along
/// the ribbon of its centroid; `len` is the ribbon's length.
///
/// In the ribbon's own frame (s along it, scaled by `len`; the offset u
/// across it) the part's corners are (s, ±half(s)) at the four
/// parameters, so it is two triangles there: their areas and centroids
/// give the whole's, and a centroid's s is the mean of its corners'.
#[inline(always)]
fn part(from: Cut, to: Cut, len: f64) -> (f64, f64) {
    // Corners: 1 = from on +, 2 = to on +, 3 = to on −, 4 = from on −.
    let (s1, s2, s3, s4) = (from.plus, to.plus, to.minus, from.minus);
    let (u1, u2, u3, u4) = (from.half_plus, to.half_plus, -to.half_minus, -from.half_minus);
    // Twice each triangle's signed area in the frame: (1, 2, 3), (1, 3, 4).
    let t123 = (s2 - s1) * (u3 - u1) - (u2 - u1) * (s3 - s1);
    let t134 = (s3 - s1) * (u4 - u1) - (u3 - u1) * (s4 - s1);
    let twice = t123 + t134;
    if twice == 0.0 {
        return (0.0, 0.0);
    }
    let s = (t123 * (s1 + s2 + s3) + t134 * (s1 + s3 + s4)) / (3.0 * twice);
    (0.5 * twice.abs() * len, s.clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coverage::{clip_to_pixel, ribbon};

    /// A small deterministic generator, uniform in [0, 1).
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Scanning a ribbon by its chords gives, in every pixel of a
    /// rectangle that cuts it anywhere, the area that clipping the ribbon
    /// to that pixel alone gives (an independent computation) to 1e-12,
    /// and its centroid's place along the ribbon to 1e-9 px: ribbons of
    /// every slope and taper, among them ones nearly along a grid line,
    /// ones wider than long, and ones whose ends lie on pixel boundaries.
    #[test]
    fn chords_give_each_pixel_the_area_clipping_gives() {
        let mut rnd = uniform(777);
        let rect = PixelRect {
            x0: 3,
            y0: 5,
            x1: 30,
            y1: 28,
        };
        let mut counts = Scanned::default();
        for case in 0..30000 {
            let mut a = DVec2::new(rnd() * 40.0 - 5.0, rnd() * 40.0 - 5.0);
            let reach = [20.0, 3.0, 0.4][case % 3];
            let mut b = a + DVec2::new(rnd() * reach - 0.5 * reach, rnd() * reach - 0.5 * reach);
            match case % 7 {
                // Nearly along a row or a column, or exactly along one.
                1 => b.y = a.y + (rnd() - 0.5) * 1e-3,
                2 => b.x = a.x + (rnd() - 0.5) * 1e-9,
                3 => a.y = a.y.round(),
                4 => (a, b) = (a.round(), b.round()),
                _ => {}
            }
            let (wa, wb) = match case % 5 {
                0 => (rnd() * 2.0, rnd() * 2.0),
                1 => (rnd() * 0.5, 0.0),
                _ => (rnd() * 0.3, rnd() * 0.3),
            };
            let Some((d, _, quad)) = ribbon(a, b, wa, wb) else {
                continue;
            };
            let mut got = std::collections::HashMap::new();
            let scanned = scan_ribbon(a, d, (wa, wb), &quad, rect, |x, y, area, s| {
                assert!(rect.contains(x, y) && area > 0.0 && (0.0..=1.0).contains(&s));
                let e: &mut (f64, f64) = got.entry((x, y)).or_insert((0.0, 0.0));
                e.0 += area;
                e.1 += s * area;
            });
            counts.corners += scanned.corners;
            counts.stretches += scanned.stretches;
            counts.whole |= scanned.whole;
            for y in rect.y0..rect.y1 {
                for x in rect.x0..rect.x1 {
                    let (e, c) = clip_to_pixel(&quad, x, y);
                    let (g, m) = got.get(&(x, y)).copied().unwrap_or((0.0, 0.0));
                    assert!(
                        (e - g).abs() < 1e-12,
                        "case {case} pixel {x},{y}: {g} vs {e}; a {a} b {b} w {wa} {wb}"
                    );
                    let s = ((c - a).dot(d) / d.length_squared()).clamp(0.0, 1.0);
                    assert!(
                        e <= 1e-9 || (m / g - s).abs() * d.length() < 1e-9,
                        "case {case} pixel {x},{y}: s {} vs {s}, area {e} a {a} b {b} w {wa} {wb}",
                        m / g
                    );
                }
            }
        }
        // Every way of finding a part was taken, many times.
        assert!(
            counts.corners > 2000 && counts.stretches > 3000 && counts.whole,
            "{counts:?}"
        );
    }

    /// A ribbon a tenth of a pixel wide crossing the grid diagonally is
    /// nearly all clean parts: the stretches clipped as polygons are the
    /// pixel corners inside it, about one per ten pixels of length.
    #[test]
    fn a_thin_ribbon_clips_only_where_a_corner_lies_inside_it() {
        let (a, b) = (DVec2::new(0.3, 0.45), DVec2::new(40.7, 29.9));
        let (wa, wb) = (0.1, 0.1);
        let (d, _, quad) = ribbon(a, b, wa, wb).unwrap();
        let mut parts = 0;
        let rect = PixelRect {
            x0: 0,
            y0: 0,
            x1: 64,
            y1: 64,
        };
        let scanned = scan_ribbon(a, d, (wa, wb), &quad, rect, |_, _, _, _| parts += 1);
        // The ribbon's area, 0.1 × its length (50 px): 5 corners expected.
        let corners = (0..64)
            .flat_map(|x| (0..64).map(move |y| DVec2::new(x as f64, y as f64)))
            .filter(|&p| {
                let s = (p - a).dot(d) / d.length_squared();
                let off = (p - a).perp_dot(d).abs() / d.length();
                (0.0..=1.0).contains(&s) && off < 0.05
            })
            .count();
        assert!((2..=10).contains(&corners), "{corners} corners");
        // Each corner inside (none lie within a pixel of another here)
        // makes 4 parts in closed form where the 2 chords crossing there
        // would make 3 apart; the ribbon crosses 40 columns and 29 rows, so
        // 70 parts with no corner inside.
        assert_eq!(
            scanned,
            Scanned {
                corners,
                stretches: 0,
                whole: false
            }
        );
        assert_eq!(parts, 40 + 29 + 1 + corners);
    }
}
