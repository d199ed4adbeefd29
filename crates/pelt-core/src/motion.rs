//! Motion blur: the coverage of a shape that translates linearly while the
//! shutter is open, averaged over the shutter (a box filter in time).
//!
//! A pixel's time-averaged coverage is `(1/T)∫ area(shape(t) ∩ pixel) dt`.
//! The integrand has one closed form between *events*: the times when a
//! corner of one outline crosses an edge of the other (a polygon), or when
//! the circle starts or stops touching a line or passes through a corner
//! (a disc). So the shutter is cut at those events and each piece is
//! integrated exactly:
//!
//! - **Polygons** (ribbon pieces of a moving hair): the area of two convex
//!   polygons' intersection is piecewise *quadratic* in a translation, and
//!   its first moment piecewise cubic. Two nodes integrate both exactly, so
//!   a moving polygon's coverage and centroid are exact.
//! - **Discs** (particles): by inclusion–exclusion the area in a pixel is
//!   the disc, less the caps beyond each edge line, plus the parts in the
//!   quadrants beyond each corner. A cap depends only on a distance that is
//!   linear in time, so its time integral is closed form. A corner's part
//!   is, between events, empty, a cap, the disc less two caps, or (with the
//!   corner inside the disc) a sum of terms each in one of the corner's two
//!   distances, which are linear in time: closed form too. So a moving
//!   disc's coverage is exact, with no quadrature.
//!
//! Work grows with the pixels the streak crosses: each pixel is found by
//! rows of the swept shape's reach and costs a bounded number of events, so
//! a streak costs in proportion to its screen length. A disc's row is
//! measured line by line (each line shared by two pixels, see [`Row`]).
//!
//! Time runs over `[0, 1]` (the shutter, normalised); the shape is at
//! `start + t·motion`.

use glam::DVec2;

use crate::coverage::{clip_to_pixel, PixelRect};
use crate::disc::{cap, disc_in_pixel};
use std::f64::consts::PI;

/// Two-point Gauss–Legendre on [0, 1]: exact for cubics.
#[allow(clippy::excessive_precision)] // the tables' digits
const GL2: [(f64, f64); 2] = [(0.211_324_865_405_187_1, 0.5), (0.788_675_134_594_812_9, 0.5)];

/// Below this many pixels of travel a shape is treated as still.
pub const STILL: f64 = 1e-6;

/// The times in `[ta, tb]` when `p0 + t·d` (one coordinate) lies in
/// `[lo, hi]`; `None` when there are none.
#[inline]
fn slab(p0: f64, d: f64, lo: f64, hi: f64, ta: f64, tb: f64) -> Option<(f64, f64)> {
    if d == 0.0 {
        return (p0 >= lo && p0 <= hi && ta <= tb).then_some((ta, tb));
    }
    let (u, v) = ((lo - p0) / d, (hi - p0) / d);
    let (u, v) = if u <= v { (u, v) } else { (v, u) };
    let (a, b) = (ta.max(u), tb.min(v));
    (a <= b).then_some((a, b))
}

/// Time-integrated sums of a moving polygon in one pixel: `∫ area dt` and
/// the first moment `∫ area·centroid dt`.
#[derive(Clone, Copy, Default)]
struct Sums {
    area: f64,
    moment: DVec2,
}

/// Small sorted set of event times.
struct Events<const N: usize> {
    t: [f64; N],
    n: usize,
}

impl<const N: usize> Events<N> {
    fn new(a: f64, b: f64) -> Self {
        let mut e = Events { t: [0.0; N], n: 2 };
        e.t[0] = a;
        e.t[1] = b;
        e
    }

    /// Adds `t` when it falls strictly inside the first two.
    #[inline]
    fn add(&mut self, t: f64) {
        if t > self.t[0] && t < self.t[1] && self.n < self.t.len() {
            self.t[self.n] = t;
            self.n += 1;
        }
    }

    /// The intervals between consecutive events.
    fn intervals(&mut self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let s = &mut self.t[..self.n];
        s.sort_unstable_by(f64::total_cmp);
        s.windows(2).map(|w| (w[0], w[1])).filter(|(u, v)| v > u)
    }
}

/// The time-averaged coverage of disc(`c0 + t·m`, `r`) in every pixel of
/// `rect` it touches: `emit(px, py, area, t̄)` with `area` the mean over the
/// shutter of the covered fraction and `t̄` the middle of the time the disc
/// touches the pixel (for depth along the path).
/// Summed over all pixels the areas give πr² whatever the motion.
pub fn disc_streak(c0: DVec2, m: DVec2, r: f64, rect: PixelRect, mut emit: impl FnMut(i32, i32, f64, f64)) {
    if !(r > 0.0 && r.is_finite() && c0.is_finite() && m.is_finite()) {
        return;
    }
    let (x0, y0, x1, y1) = (rect.x0 as f64, rect.y0 as f64, rect.x1 as f64, rect.y1 as f64);
    let Some((ta, tb)) = slab(c0.x, m.x, x0 - r, x1 + r, 0.0, 1.0) else {
        return;
    };
    let Some((ta, tb)) = slab(c0.y, m.y, y0 - r, y1 + r, ta, tb) else {
        return;
    };
    let still = m.length() < STILL;
    let at = |t: f64| c0 + m * t;
    let (ya, yb) = (at(ta).y, at(tb).y);
    let (ylo, yhi) = (ya.min(yb) - r, ya.max(yb) + r);
    let mut lines: Vec<f64> = Vec::new();
    // Differences of larger sums leave rounding of about 1e-16 of the disc
    // where it does not reach: not a fragment.
    let least = 1e-12 * PI * r * r;
    for py in (ylo.floor() as i32).max(rect.y0)..=(yhi.floor() as i32).min(rect.y1 - 1) {
        let Some((ra, rb)) = slab(c0.y, m.y, py as f64 - r, py as f64 + 1.0 + r, ta, tb) else {
            continue;
        };
        let (xa, xb) = (at(ra).x, at(rb).x);
        let (xlo, xhi) = (xa.min(xb) - r, xa.max(xb) + r);
        let (px0, px1) = ((xlo.floor() as i32).max(rect.x0), (xhi.floor() as i32).min(rect.x1 - 1));
        if px0 > px1 {
            continue;
        }
        if still {
            for px in px0..=px1 {
                let area = disc_in_pixel(c0, r, px, py);
                if area > least {
                    emit(px, py, area, 0.5);
                }
            }
            continue;
        }
        // The row's window from the whole shutter, not the rectangle's part
        // of it: a pixel's value is the same in every tile.
        let Some((wa, wb)) = slab(c0.y, m.y, py as f64 - r, py as f64 + 1.0 + r, 0.0, 1.0) else {
            continue;
        };
        let row = Row::new(c0, m, r, py, wa, wb);
        lines.clear();
        lines.extend((px0..=px1 + 1).map(|x| row.left_of(x as f64)));
        for (i, px) in (px0..=px1).enumerate() {
            let area = lines[i + 1] - lines[i];
            if area > least {
                // Depth is read at the middle of the time the disc touches the pixel.
                let w = slab(c0.x, m.x, px as f64 - r, px as f64 + 1.0 + r, wa, wb);
                let t = w.map_or(0.5 * (wa + wb), |(a, b)| 0.5 * (a + b));
                emit(px, py, area, t);
            }
        }
    }
}

/// One pixel row `[py, py + 1]` of a moving disc's streak, over the window
/// `[wa, wb]` outside which the disc misses the row.
///
/// A pixel's time-integrated coverage is `F(x + 1) − F(x)`, where
/// `F(X) = ∫ area(disc ∩ {x ≤ X} ∩ row) dt`. By inclusion–exclusion,
/// `F(X) = L(X) − (T − Q_T(X)) − (B − Q_B(X))`: the part of the disc left
/// of the line, less its parts above and below the row on that side. `T`,
/// `B` and `L` are caps, each a function of one distance that is linear in
/// time, so their integrals are closed form ([`cap_integral`]); so are
/// `Q_T` and `Q_B`, the parts beyond the row's corners at `X`
/// ([`quadrant_integral`]). Each line is shared by the two pixels beside
/// it, and a row's coverage telescopes to its band's, so a streak's sums
/// are the disc's area to rounding.
struct Row {
    c0: DVec2,
    m: DVec2,
    r: f64,
    top: f64,
    bottom: f64,
    window: (f64, f64),
    /// ∫ of the disc's parts above and below the row.
    above: f64,
    below: f64,
}

impl Row {
    fn new(c0: DVec2, m: DVec2, r: f64, py: i32, wa: f64, wb: f64) -> Row {
        let (top, bottom) = (py as f64, py as f64 + 1.0);
        let h = wb - wa;
        let y = |t: f64| c0.y + m.y * t;
        Row {
            c0,
            m,
            r,
            top,
            bottom,
            window: (wa, wb),
            above: cap_integral(y(wa) - top, y(wb) - top, h, r),
            below: cap_integral(bottom - y(wa), bottom - y(wb), h, r),
        }
    }

    /// F(X): the time-integrated area of the disc in the row, left of x = X.
    fn left_of(&self, x: f64) -> f64 {
        let (wa, wb) = self.window;
        let (c0, m, r) = (self.c0, self.m, self.r);
        let cx = |t: f64| c0.x + m.x * t;
        let left = cap_integral(cx(wa) - x, cx(wb) - x, wb - wa, r);
        // The parts beyond the row's corners at X, on the right of the line.
        let q_top = quadrant_integral(c0, m, r, DVec2::new(x, self.top), DVec2::new(1.0, -1.0), wa, wb);
        let q_bottom = quadrant_integral(c0, m, r, DVec2::new(x, self.bottom), DVec2::new(1.0, 1.0), wa, wb);
        left - (self.above - q_top) - (self.below - q_bottom)
    }
}

/// An antiderivative of [`cap`](crate::disc::cap) in d:
/// `r²(d·acos(d/r) − √(r² − d²)) + (r² − d²)^{3/2}/3` inside `[−r, r]`,
/// continued as constant beyond `r` and linearly (slope πr²) below `−r`.
fn cap_antiderivative(d: f64, r: f64) -> f64 {
    // Beyond the disc on either side: the values at ±r, without acos.
    if d >= r {
        return 0.0;
    }
    if d <= -r {
        return PI * r * r * (d + r) - PI * r * r * r;
    }
    let s = (r * r - d * d).max(0.0);
    r * r * (d * (d / r).acos() - s.sqrt()) + s * s.sqrt() / 3.0
}

/// `∫ cap dt` over a time span `h` in which the distance runs linearly
/// from `da` to `db`.
fn cap_integral(da: f64, db: f64, h: f64, r: f64) -> f64 {
    if (db - da).abs() <= 1e-6 * r {
        // Nearly parallel to the line: the midpoint, exact to O(Δd²).
        cap(0.5 * (da + db), r) * h
    } else {
        (cap_antiderivative(db, r) - cap_antiderivative(da, r)) / (db - da) * h
    }
}

/// `∫ area(disc ∩ quadrant) dt` over `[pa, pb]`, the quadrant beyond
/// `corner` in the directions `out` (±1 per axis), in closed form.
fn quadrant_integral(c0: DVec2, m: DVec2, r: f64, corner: DVec2, out: DVec2, pa: f64, pb: f64) -> f64 {
    // While the disc's box reaches into the quadrant: out·(c − corner) > −r per axis.
    let x = slab(out.x * (c0.x - corner.x), out.x * m.x, -r, f64::INFINITY, pa, pb);
    let Some((qa, qb)) = x.and_then(|(a, b)| slab(out.y * (c0.y - corner.y), out.y * m.y, -r, f64::INFINITY, a, b))
    else {
        return 0.0;
    };
    let mut ev = Events::<8>::new(qa, qb);
    for (k, c, d) in [(corner.x, c0.x, m.x), (corner.y, c0.y, m.y)] {
        if d != 0.0 {
            // The circle touches the line (the slab gave the far ends).
            ev.add((k - r - c) / d);
            ev.add((k + r - c) / d);
        }
    }
    // The circle through the corner: |c0 + t·m − k|² = r².
    let e = c0 - corner;
    let (qa2, qb2, qc2) = (m.length_squared(), 2.0 * m.dot(e), e.length_squared() - r * r);
    let disc = qb2 * qb2 - 4.0 * qa2 * qc2;
    if disc > 0.0 && qa2 > 0.0 {
        let q = -0.5 * (qb2 + qb2.signum() * disc.sqrt());
        ev.add(q / qa2);
        if q != 0.0 {
            ev.add(qc2 / q);
        }
    }
    // The corner's distances a(t), b(t) from the centre are linear in time.
    let (a0, da) = (out.x * (corner.x - c0.x), -out.x * m.x);
    let (b0, db) = (out.y * (corner.y - c0.y), -out.y * m.y);
    let mut sum = 0.0;
    for (u, v) in ev.intervals() {
        let h = v - u;
        // Between events the regime holds throughout. With the corner
        // outside the disc the two lines cut off disjoint caps, so the part
        // is empty, one cap, or the disc less two caps; with the corner
        // inside, a sum of one-distance terms. (Inside the disc's box a
        // corner outside it cannot change side of either axis, so the signs
        // at the middle hold throughout.)
        let tm = 0.5 * (u + v);
        let (a, b) = (a0 + da * tm, b0 + db * tm);
        let cap_a = || cap_integral(a0 + da * u, a0 + da * v, h, r);
        let cap_b = || cap_integral(b0 + db * u, b0 + db * v, h, r);
        if a >= r || b >= r {
            continue;
        }
        if a * a + b * b >= r * r || a <= -r || b <= -r {
            sum += match (a > 0.0, b > 0.0) {
                (true, true) => 0.0,
                (false, true) => cap_b(),
                (true, false) => cap_a(),
                (false, false) => {
                    PI * r * r * h
                        - cap_integral(-(a0 + da * u), -(a0 + da * v), h, r)
                        - cap_integral(-(b0 + db * u), -(b0 + db * v), h, r)
                }
            };
            continue;
        }
        sum += inside_corner_integral((a0, da), (b0, db), u, v, r);
    }
    sum
}

/// `∫ quad(a(t), b(t)) dt` over `[u, v]` while the corner is inside the
/// disc, with `a = a0 + da·t`, `b = b0 + db·t` ([`crate::disc::quadrant`]'s
/// frame). There `quad = ab − ½(b√(r² − b²) + a√(r² − a²)) + ½r²(acos(a/r)
/// − asin(b/r))`: each term is a function of one linear argument, so the
/// integral is closed form.
fn inside_corner_integral((a0, da): (f64, f64), (b0, db): (f64, f64), u: f64, v: f64, r: f64) -> f64 {
    let h = v - u;
    let (au, av, bu, bv) = (a0 + da * u, a0 + da * v, b0 + db * u, b0 + db * v);
    // ∫ a·b dt, a polynomial.
    let poly = |t: f64| a0 * b0 * t + 0.5 * (a0 * db + b0 * da) * t * t + da * db * t * t * t / 3.0;
    let ab = poly(v) - poly(u);
    // ∫ f(x(t)) dt for x linear from x0 to x1, with F' = f: (F(x1) − F(x0))/(dx/dt),
    // or the midpoint where x barely moves.
    let linear = |x0: f64, x1: f64, f: &dyn Fn(f64) -> f64, big_f: &dyn Fn(f64) -> f64| {
        if (x1 - x0).abs() <= 1e-6 * r {
            f(0.5 * (x0 + x1)) * h
        } else {
            (big_f(x1) - big_f(x0)) / (x1 - x0) * h
        }
    };
    let s = |x: f64| (r * r - x * x).max(0.0).sqrt();
    let root = |x: f64| x * s(x);
    let root_f = |x: f64| -s(x).powi(3) / 3.0;
    let unit = |x: f64| (x / r).clamp(-1.0, 1.0);
    let acos = |x: f64| unit(x).acos();
    let acos_f = |x: f64| r * (unit(x) * unit(x).acos()) - s(x);
    let asin = |x: f64| unit(x).asin();
    let asin_f = |x: f64| r * (unit(x) * unit(x).asin()) + s(x);
    let roots = linear(bu, bv, &root, &root_f) + linear(au, av, &root, &root_f);
    let angle = linear(au, av, &acos, &acos_f) - linear(bu, bv, &asin, &asin_f);
    ab - 0.5 * roots + 0.5 * r * r * angle
}

/// The time-averaged coverage of the convex quadrilateral `quad + t·m` in
/// every pixel of `rect` it touches: `emit(px, py, area, centroid)` with
/// `centroid` the mean position of the covered part in the quad's own frame
/// (its position at t = 0), to look up colour and depth along a ribbon.
/// Exact: see the module's notes.
pub fn polygon_sweep(quad: &[DVec2; 4], m: DVec2, rect: PixelRect, mut emit: impl FnMut(i32, i32, f64, DVec2)) {
    if !(m.is_finite() && quad.iter().all(|p| p.is_finite())) {
        return;
    }
    let (lo, hi) = crate::coverage::bounds(quad);
    let (ylo, yhi) = (lo.y + m.y.min(0.0), hi.y + m.y.max(0.0));
    for py in (ylo.floor() as i32).max(rect.y0)..=(yhi.floor() as i32).min(rect.y1 - 1) {
        let fy = py as f64;
        // When the quad's y-extent meets the row: its bounds then bound x.
        let Some((ra, rb)) = slab(0.0, m.y, fy - hi.y, fy + 1.0 - lo.y, 0.0, 1.0) else {
            continue;
        };
        let (xlo, xhi) = (lo.x + (m.x * ra).min(m.x * rb), hi.x + (m.x * ra).max(m.x * rb));
        for px in (xlo.floor() as i32).max(rect.x0)..=(xhi.floor() as i32).min(rect.x1 - 1) {
            let fx = px as f64;
            let Some((pa, pb)) = slab(0.0, m.x, fx - hi.x, fx + 1.0 - lo.x, ra, rb) else {
                continue;
            };
            let s = polygon_pixel(quad, m, px, py, pa, pb);
            if s.area > 0.0 {
                emit(px, py, s.area, s.moment / s.area);
            }
        }
    }
}

/// `∫ area dt` and the first moment `∫ area·(centroid − t·m) dt` of a
/// moving quad in one pixel over `[pa, pb]`.
fn polygon_pixel(quad: &[DVec2; 4], m: DVec2, px: i32, py: i32, pa: f64, pb: f64) -> Sums {
    // 2 ends, 16 corner-on-edge crossings each way at most.
    let mut ev = Events::<34>::new(pa, pb);
    let (fx, fy) = (px as f64, py as f64);
    // The intersection changes shape only when a corner of one outline
    // crosses an edge of the other (crossing the edge's line elsewhere
    // changes nothing, so those times are left out; a little slack keeps
    // crossings at an edge's very end).
    const SLACK: f64 = 1e-9;
    let within = |v: f64, lo: f64| v >= lo - SLACK && v <= lo + 1.0 + SLACK;
    // A corner of the quad crosses one of the pixel's edges.
    for q in quad {
        if m.x != 0.0 {
            for x in [fx, fx + 1.0] {
                let t = (x - q.x) / m.x;
                if within(q.y + t * m.y, fy) {
                    ev.add(t);
                }
            }
        }
        if m.y != 0.0 {
            for y in [fy, fy + 1.0] {
                let t = (y - q.y) / m.y;
                if within(q.x + t * m.x, fx) {
                    ev.add(t);
                }
            }
        }
    }
    // A corner of the pixel crosses one of the quad's edges.
    for i in 0..4 {
        let (a, b) = (quad[i], quad[(i + 1) % 4]);
        let (e, n) = (b - a, DVec2::new(a.y - b.y, b.x - a.x));
        let (nm, e2) = (n.dot(m), e.length_squared());
        if nm != 0.0 && e2 > 0.0 {
            for k in [
                DVec2::new(fx, fy),
                DVec2::new(fx + 1.0, fy),
                DVec2::new(fx, fy + 1.0),
                DVec2::new(fx + 1.0, fy + 1.0),
            ] {
                let t = n.dot(k - a) / nm;
                let s = (k - a - m * t).dot(e) / e2;
                if (-SLACK..=1.0 + SLACK).contains(&s) {
                    ev.add(t);
                }
            }
        }
    }
    let mut s = Sums::default();
    for (u, v) in ev.intervals() {
        let h = v - u;
        for (x, w) in GL2 {
            let t = u + h * x;
            let moved = quad.map(|p| p + m * t);
            let (a, c) = clip_to_pixel(&moved, px, py);
            s.area += a * w * h;
            s.moment += (c - m * t) * (a * w * h);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const BIG: PixelRect = PixelRect {
        x0: -40,
        y0: -40,
        x1: 80,
        y1: 80,
    };

    fn streak_pixels(c0: DVec2, m: DVec2, r: f64) -> Vec<(i32, i32, f64)> {
        let mut out = Vec::new();
        disc_streak(c0, m, r, BIG, |x, y, a, _| out.push((x, y, a)));
        out
    }

    /// Space-and-time supersampling: `n × n` points of the pixel, each at
    /// `times` stratified instants of the shutter.
    fn supersampled(inside: impl Fn(DVec2, f64) -> bool, px: i32, py: i32, n: usize, times: usize) -> f64 {
        let mut hits = 0u64;
        for j in 0..n {
            for i in 0..n {
                let p = DVec2::new(
                    px as f64 + (i as f64 + 0.5) / n as f64,
                    py as f64 + (j as f64 + 0.5) / n as f64,
                );
                // Stratified instants, rotated by a per-point offset so that
                // they do not alias across the grid.
                let offset = crate::rng::Rng::keyed(7, (j * n + i) as u64).uniform();
                for k in 0..times {
                    let t = (k as f64 + offset) / times as f64;
                    hits += inside(p, t) as u64;
                }
            }
        }
        hits as f64 / (n * n * times) as f64
    }

    #[test]
    fn a_moving_disc_summed_over_pixels_and_time_is_pi_r_squared() {
        for (c0, m, r) in [
            (DVec2::new(3.3, 4.1), DVec2::new(17.3, 5.9), 0.37),
            (DVec2::new(10.5, 10.5), DVec2::new(-3.0, 0.0), 0.5),
            (DVec2::new(2.02, 7.9), DVec2::new(0.4, -21.7), 1.73),
            (DVec2::new(5.0, 5.0), DVec2::new(9.0, 9.0), 0.05),
            (DVec2::new(5.25, 5.5), DVec2::ZERO, 0.8),
        ] {
            let sum: f64 = streak_pixels(c0, m, r).iter().map(|p| p.2).sum();
            let rel = (sum - PI * r * r).abs() / (PI * r * r);
            // Each row telescopes to its band's closed form: rounding only (1e-12).
            assert!(rel < 1e-10, "r {r} m {m}: relative error {rel:e}");
        }
    }

    #[test]
    fn a_moving_disc_matches_space_and_time_supersampling() {
        let cases = [
            (DVec2::new(3.3, 4.1), DVec2::new(6.3, 2.9), 0.37),
            (DVec2::new(4.0, 2.6), DVec2::new(-1.7, 4.4), 1.2),
            (DVec2::new(2.02, 2.9), DVec2::new(0.6, 0.3), 0.15),
        ];
        let mut worst = 0.0f64;
        for (c0, m, r) in cases {
            for (px, py, a) in streak_pixels(c0, m, r) {
                let brute = supersampled(|p, t| (p - (c0 + m * t)).length_squared() <= r * r, px, py, 256, 256);
                worst = worst.max((a - brute).abs());
            }
        }
        // The reference's own error (256² points, 256 instants) is ~1e-5.
        assert!(worst < 1e-4, "worst per-pixel difference {worst:e}");
    }

    #[test]
    fn a_moving_disc_matches_a_fine_time_quadrature_of_the_exact_area() {
        // A second, independent reference: the exact static area averaged
        // over 20 000 instants (midpoint rule; the integrand is C¹).
        let (c0, m, r) = (DVec2::new(1.3, 2.1), DVec2::new(7.7, 3.1), 0.61);
        let mut worst = 0.0f64;
        for (px, py, a) in streak_pixels(c0, m, r) {
            let n = 20_000;
            let brute: f64 = (0..n)
                .map(|k| disc_in_pixel(c0 + m * ((k as f64 + 0.5) / n as f64), r, px, py))
                .sum::<f64>()
                / n as f64;
            worst = worst.max((a - brute).abs());
        }
        // Measured 8e-10 (7e-10 against 400 000 instants): closed form.
        assert!(worst < 2e-9, "worst {worst:e}");
    }

    #[test]
    fn a_still_disc_is_the_static_disc() {
        let (c, r) = (DVec2::new(3.4, 2.2), 0.9);
        for (px, py, a) in streak_pixels(c, DVec2::ZERO, r) {
            assert_eq!(a, disc_in_pixel(c, r, px, py));
        }
    }

    #[test]
    fn a_streak_is_clipped_to_its_rectangle_without_loss() {
        let (c0, m, r) = (DVec2::new(-3.3, 1.1), DVec2::new(30.0, 11.0), 0.4);
        let all = streak_pixels(c0, m, r);
        let mut tiles = Vec::new();
        for ty in 0..4 {
            for tx in 0..6 {
                let rect = PixelRect {
                    x0: -8 + 8 * tx,
                    y0: -8 + 8 * ty,
                    x1: 8 * tx,
                    y1: 8 * ty,
                };
                disc_streak(c0, m, r, rect, |x, y, a, _| tiles.push((x, y, a)));
            }
        }
        tiles.sort_by_key(|p| (p.1, p.0));
        let mut all = all;
        all.sort_by_key(|p| (p.1, p.0));
        for (a, b) in all.iter().zip(&tiles) {
            assert_eq!(a, b);
        }
        assert_eq!(all.len(), tiles.len());
    }

    fn ribbon(a: DVec2, b: DVec2, w: f64) -> [DVec2; 4] {
        let n = (b - a).perp().normalize() * (0.5 * w);
        [a + n, b + n, b - n, a - n]
    }

    #[test]
    fn a_moving_quad_sums_to_its_area_and_matches_supersampling() {
        for (quad, m) in [
            (
                ribbon(DVec2::new(2.3, 3.1), DVec2::new(3.1, 3.5), 0.13),
                DVec2::new(4.7, 1.9),
            ),
            (
                ribbon(DVec2::new(4.0, 1.2), DVec2::new(4.2, 2.1), 0.7),
                DVec2::new(-2.3, 3.3),
            ),
            (
                ribbon(DVec2::new(1.5, 1.5), DVec2::new(2.5, 1.5), 0.2),
                DVec2::new(0.0, 3.0),
            ),
        ] {
            let area = 0.5 * ((quad[0] - quad[2]).perp_dot(quad[1] - quad[3])).abs();
            let mut sum = 0.0;
            let mut worst = 0.0f64;
            polygon_sweep(&quad, m, BIG, |px, py, a, _| {
                sum += a;
                let inside = |p: DVec2, t: f64| {
                    let q = p - m * t;
                    (0..4).all(|i| (quad[(i + 1) % 4] - quad[i]).perp_dot(q - quad[i]) >= 0.0)
                        || (0..4).all(|i| (quad[(i + 1) % 4] - quad[i]).perp_dot(q - quad[i]) <= 0.0)
                };
                worst = worst.max((a - supersampled(inside, px, py, 256, 256)).abs());
            });
            assert!((sum - area).abs() < 1e-12 * area.max(1.0), "{sum} vs {area}");
            assert!(worst < 1e-4, "worst per-pixel difference {worst:e}");
        }
    }

    #[test]
    fn a_moving_quads_coverage_is_exact_against_a_fine_time_quadrature() {
        // Piecewise quadratic in time: two nodes between events are exact,
        // so a 20 000-instant midpoint rule agrees to its own error.
        let quad = ribbon(DVec2::new(2.3, 3.1), DVec2::new(3.0, 3.6), 0.3);
        let m = DVec2::new(3.7, -2.2);
        polygon_sweep(&quad, m, BIG, |px, py, a, c| {
            let n = 20_000;
            let (mut sa, mut sc) = (0.0, DVec2::ZERO);
            for k in 0..n {
                let t = (k as f64 + 0.5) / n as f64;
                let (ak, ck) = clip_to_pixel(&quad.map(|p| p + m * t), px, py);
                sa += ak;
                sc += (ck - m * t) * ak;
            }
            let (sa, sc) = (sa / n as f64, sc / n as f64);
            assert!((a - sa).abs() < 1e-8, "({px}, {py}): {a} vs {sa}");
            if sa > 1e-6 {
                assert!((c - sc / sa).length() < 1e-5, "({px}, {py}): {c} vs {}", sc / sa);
            }
        });
    }
}
