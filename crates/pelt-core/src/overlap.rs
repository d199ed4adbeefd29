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
//! The fraction is measured on [`ROWS`] × [`COLS`] sample points over the
//! pixel, an A-buffer: the samples under nearer hairs are one bit mask,
//! each hair's outline is scanned into rows of bits, and the fraction is
//! the share of its samples the mask leaves clear. The cost is one scan
//! per outline, whatever the pixel's depth of hair. δα itself stays
//! analytic: a hair alone keeps it to the last bit. As the pixel fills,
//! the area a hair adds is taken more and more from the samples it newly
//! covers ([`Overlap::composite_exact`]), so that a pile of hairs that
//! covers the pixel adds up to it without bias. docs/hiding.md gives the
//! accuracy and the cost.

use glam::{DVec2, DVec3};

use crate::composite::HairPixel;
use crate::coverage::Outline;
use crate::hide::Fragment;
use crate::zbuffer::InFront;

/// Sample rows over a pixel, at heights (r + ½)/ROWS. The share of the
/// samples inside a region is a stratified estimate of its area, unbiased
/// for hairs placed at random, with an error of about a sample's spacing
/// along the region's boundary. A hair costs one step per row it crosses.
pub const ROWS: usize = 64;

/// Sample columns over a pixel: a row of samples is one `u64`, so columns
/// cost nothing beyond the row.
pub const COLS: usize = 64;

// Rows are scanned four at a time; a row is one u64.
const _: () = assert!(ROWS.is_multiple_of(4) && COLS <= 64);

/// Each row's samples are shifted along it by this much of their spacing,
/// row r by the fractional part of (r + ½)·φ (φ the golden ratio): an
/// edge along a column then crosses each row at a different place among
/// its samples, so that over the rows its count of samples averages out
/// instead of erring alike in every row (a regular grid's aliasing).
const SHIFT: [f32; ROWS] = {
    let mut t = [0.0f32; ROWS];
    let mut r = 0;
    while r < ROWS {
        let x = (r as f64 + 0.5) * 0.618_033_988_749_894_8;
        t[r] = (x - (x as u64) as f64) as f32;
        r += 1;
    }
    t
};

/// Each row's number as a float, read instead of converted.
const ROW: [f32; ROWS] = {
    let mut t = [0.0f32; ROWS];
    let mut r = 0;
    while r < ROWS {
        t[r] = r as f32;
        r += 1;
    }
    t
};

/// Samples in a pixel.
const SAMPLES: u32 = (ROWS * COLS) as u32;

/// Once the hairs composited so far leave less than this of the pixel
/// uncovered, the ones behind are not measured: all of them together could
/// add at most this much.
const COVERED: f64 = 1e-7;

/// Scratch space for [`Overlap::composite_exact`], reused across pixels.
pub struct Overlap {
    /// The samples under the nearer opaque outlines, row by row.
    covered: [u64; ROWS],
    /// The samples of the outline in hand.
    own: [u64; ROWS],
    /// What the nearer outlines let through at each sample, row-major:
    /// used instead of `covered` in a pixel with a translucent outline.
    transmit: Vec<f32>,
    /// A thin hair's outlines, widened to be measured.
    wide: Vec<Outline>,
    /// The samples of the fragment in hand that no opaque surface hides.
    seen: [u64; ROWS],
    /// Each row's samples by column of opaque sub-samples ([`seen_rows`]).
    columns: (u32, Vec<[u64; 16]>),
    /// The outlines in hand, transposed, in a pixel measured so.
    flipped: Vec<Outline>,
}

impl Default for Overlap {
    fn default() -> Self {
        Overlap {
            covered: [0; ROWS],
            own: [0; ROWS],
            transmit: Vec::new(),
            wide: Vec::new(),
            seen: [0; ROWS],
            columns: (0, Vec::new()),
            flipped: Vec::new(),
        }
    }
}

impl Overlap {
    /// Composites one pixel's fragments, ordered near to far, with their
    /// exact overlap; `shape(k)` is fragment k's outlines and the opaque
    /// sub-samples of the pixel it is in front of
    /// ([`ZBuffer::in_front`](crate::zbuffer::ZBuffer::in_front); its δα
    /// is already scaled by their share). n and the δα sum (the
    /// diagnostics) count every fragment at its own δα.
    ///
    /// `may_be_translucent` false says that no outline has an opacity
    /// below 1 (the caller saw every one as it was stored): the pixel is
    /// then not searched for one, which would read every fragment's
    /// outlines, the hidden ones' too.
    pub fn composite_exact<'o>(
        &mut self,
        near_to_far: &[Fragment],
        may_be_translucent: bool,
        shape: impl Fn(usize) -> (&'o [Outline], &'o InFront),
    ) -> HairPixel {
        // A bit a sample in the common case; a transmission a sample where
        // some piece is translucent and stops only part of what is behind.
        let translucent =
            may_be_translucent && (0..near_to_far.len()).any(|k| shape(k).0.iter().any(|o| o.opacity < 1.0));
        if translucent {
            self.transmit.clear();
            self.transmit.resize(ROWS * COLS, 1.0);
        } else {
            self.covered = [0; ROWS];
        }
        // An outline costs a step for each sample row it crosses, and the
        // columns nothing: in a pixel whose hairs run mostly along the
        // columns, the samples are laid out transposed (the pixel, its
        // outlines and its opaque sub-samples reflected in its diagonal,
        // which keeps every area and overlap), so that they cross few rows.
        // The nearest hairs vote: they are the ones measured, where a pixel
        // deep in hair is covered long before its farthest.
        let voters = near_to_far.len().min(VOTERS);
        let transpose = near_to_far.len() > 1 && mostly_along_columns((0..voters).map(|k| shape(k).0));
        let mut flipped = std::mem::take(&mut self.flipped);
        // What the samples still let through, summed: SAMPLES when nothing
        // covers them, 0 when nothing behind can show.
        let mut open = SAMPLES as f64;
        let mut p = HairPixel::default();
        for (k, f) in near_to_far.iter().enumerate() {
            let dalpha = f.dalpha as f64;
            p.n += 1;
            p.dalpha_sum += dalpha;
            if p.alpha >= 1.0 - COVERED || open <= 0.0 {
                continue; // the pixel is covered: nothing behind it shows
            }
            if near_to_far.len() == 1 {
                // A lone hair: nothing to measure.
                let [r, g, b] = f.color.map(|c| c as f64);
                p.color += DVec3::new(r, g, b) * dalpha;
                p.alpha = dalpha.min(1.0);
                continue;
            }
            let (own, in_front) = shape(k);
            let (own, in_front): (&[Outline], InFront) = if transpose {
                flipped.clear();
                flipped.extend(own.iter().map(Outline::transposed));
                (&flipped, in_front.transposed())
            } else {
                (own, *in_front)
            };
            // Where the opaque surfaces hide the hair, its outline neither
            // is measured nor covers the samples.
            let seen = (in_front != InFront::ALL).then(|| {
                seen_rows(&in_front, &mut self.columns, &mut self.seen);
                self.seen
            });
            // The share of the hair's samples that nearer hairs leave
            // clear (or, translucent ones over them, the mean of what they
            // let through), and what of the open samples the hair takes.
            let (fraction, taken) = if translucent {
                self.translucent_fraction(own, seen.as_ref())
            } else {
                let (fraction, newly) = self.opaque_fraction(own, seen.as_ref());
                (fraction, newly as f64)
            };
            // Two estimates of the area the hair adds, each unbiased for
            // hairs placed at random: its exact δα times that share; and
            // the area still uncovered, 1 − α, times its share of the
            // samples still open. The first keeps a lone hair, and hairs
            // apart, exact, but its ratio is noisy: summed over a pile that
            // covers the pixel it strays past 1, where α is cut, so it is
            // biased dark there (2·10⁻³ on 192 random strips). The second
            // never takes α past 1, and reaches it as the samples run out.
            // Weighting the second by the share c of the samples that
            // nearer hairs cover, fixed before this hair so that the mix
            // stays unbiased, hands over from one to the other as the
            // pixel fills.
            let c = 1.0 - open / SAMPLES as f64;
            // (Partly hidden, a hair can take only the samples it is seen
            // at, where the open ones span the pixel: it counts what it
            // takes, each sample 1/SAMPLES of the pixel.)
            let sampled = if seen.is_none() {
                (1.0 - p.alpha) * taken / open
            } else {
                taken / SAMPLES as f64
            };
            open = (open - taken).max(0.0);
            // δα is the hair's area times the share φ of the pixel's
            // opaque sub-samples it is in front of; the fraction already
            // leaves out its samples where it is hidden, so δα/φ is what
            // it scales.
            let area = match seen {
                None => dalpha,
                Some(_) => dalpha / in_front.fraction(),
            };
            let visible = (1.0 - c) * area * fraction + c * sampled;
            let [r, g, b] = f.color.map(|c| c as f64);
            p.color += DVec3::new(r, g, b) * visible;
            p.alpha = (p.alpha + visible).min(1.0);
        }
        self.flipped = flipped;
        p
    }

    /// Scans a fragment's outlines into `own`; the rows touched, or `None`
    /// when the outlines cross no sample row.
    fn scan_own(&mut self, own: &[Outline]) -> Option<(usize, usize)> {
        let (mut r0, mut r1) = (ROWS, 0);
        for o in own {
            let own = &mut self.own;
            if let Some((a, b)) = scan(o, |r, bits| own[r] |= bits) {
                (r0, r1) = (r0.min(a), r1.max(b));
            }
        }
        (r0 <= r1).then_some((r0, r1))
    }

    /// [`Self::scan_own`] of the outlines widened to [`MEASURED_WIDTH`]
    /// where they are narrower: the samples a thin hair is measured over.
    fn scan_widened(&mut self, own: &[Outline]) -> Option<(usize, usize)> {
        let mut wide = std::mem::take(&mut self.wide);
        wide.clear();
        wide.extend(own.iter().map(|o| widened(o).unwrap_or(*o)));
        let rows = self.scan_own(&wide);
        self.wide = wide;
        rows
    }

    /// The share of the outlines' samples that no nearer outline covers,
    /// and how many samples the outlines newly cover; they are then added
    /// to `covered`. A hair narrower than [`MEASURED_WIDTH`] is measured
    /// over its outlines widened to it, and added as it is.
    fn opaque_fraction(&mut self, own: &[Outline], seen: Option<&[u64; ROWS]>) -> (f64, u32) {
        let (mut mine, mut clear) = (0, 0);
        let mut newly = 0;
        let seen_in = |r: usize| seen.map_or(u64::MAX, |s| s[r]);
        // One row of a hair measured over the samples `wide` and covering
        // `own` (the same, but for a thin hair's widened outline).
        let mut row = |covered: &mut u64, wide: u64, own: u64, seen: u64| {
            mine += wide.count_ones();
            clear += (wide & seen & !*covered).count_ones();
            let m = own & seen;
            newly += (m & !*covered).count_ones();
            *covered |= m;
        };
        if !own.iter().any(thin) {
            if let ([o], None) = (own, seen) {
                // One outline, seen whole (the common case): the samples it
                // newly covers are the ones it finds clear.
                let covered = &mut self.covered;
                scan(o, |r, m| {
                    mine += m.count_ones();
                    clear += (m & !covered[r]).count_ones();
                    covered[r] |= m;
                });
                newly = clear;
            } else if let [o] = own {
                // One outline, partly behind a surface: straight into
                // `covered` where it is seen.
                scan(o, |r, m| row(&mut self.covered[r], m, m, seen_in(r)));
            } else if let Some((r0, r1)) = self.scan_own(own) {
                for r in r0..r1 + 1 {
                    let m = std::mem::take(&mut self.own[r]);
                    row(&mut self.covered[r], m, m, seen_in(r));
                }
            }
        } else if let ([o], None) = (own, seen) {
            // One thin outline seen whole: measured over it widened and
            // added as it is, both in one pass over the rows.
            let covered = &mut self.covered;
            scan_pair(&widened(o).unwrap_or(*o), o, |r, wide, own| {
                mine += wide.count_ones();
                clear += (wide & !covered[r]).count_ones();
                newly += (own & !covered[r]).count_ones();
                covered[r] |= own;
            });
        } else if let [o] = own {
            // One thin outline, partly behind a surface: the same where it
            // is seen.
            let covered = &mut self.covered;
            scan_pair(&widened(o).unwrap_or(*o), o, |r, wide, own| {
                row(&mut covered[r], wide, own, seen_in(r))
            });
        } else {
            if let Some((r0, r1)) = self.scan_widened(own) {
                for r in r0..r1 + 1 {
                    let m = std::mem::take(&mut self.own[r]);
                    mine += m.count_ones();
                    clear += (m & seen_in(r) & !self.covered[r]).count_ones();
                }
            }
            for o in own {
                scan(o, |r, m| {
                    let m = m & seen_in(r);
                    newly += (m & !self.covered[r]).count_ones();
                    self.covered[r] |= m;
                });
            }
        }
        if mine == 0 {
            // No sample even so (a piece shorter than their spacing).
            let covered = &self.covered;
            let clear = centreline(own, |r, c| ((seen_in(r) & !covered[r]) >> c & 1) as f64);
            return (clear, newly);
        }
        (clear as f64 / mine as f64, newly)
    }

    /// Where samples hold transmissions: the mean of what the nearer
    /// outlines let through over the outlines' samples (over them widened,
    /// for a hair narrower than [`MEASURED_WIDTH`]) that `seen` holds, and
    /// what they take of it: each outline then stops, at those samples,
    /// the share of what passes that its opacity says.
    fn translucent_fraction(&mut self, own: &[Outline], seen: Option<&[u64; ROWS]>) -> (f64, f64) {
        let seen_in = |r: usize| seen.map_or(u64::MAX, |s| s[r]);
        let (mut mine, mut through) = (0u32, 0.0f64);
        if let Some((r0, r1)) = self.scan_widened(own) {
            for r in r0..r1 + 1 {
                let row = &self.transmit[r * COLS..(r + 1) * COLS];
                let m = std::mem::take(&mut self.own[r]);
                mine += m.count_ones();
                through += ones(m & seen_in(r)).map(|c| row[c] as f64).sum::<f64>();
            }
        }
        let fraction = if mine == 0 {
            let transmit = &self.transmit;
            centreline(own, |r, c| {
                ((seen_in(r) >> c) & 1) as f64 * transmit[r * COLS + c] as f64
            })
        } else {
            through / mine as f64
        };
        let mut taken = 0.0f64;
        for o in own {
            let stop = o.opacity;
            let transmit = &mut self.transmit;
            scan(o, |r, bits| {
                for c in ones(bits & seen_in(r)) {
                    let t = &mut transmit[r * COLS + c];
                    taken += (*t * stop) as f64;
                    *t *= 1.0 - stop;
                }
            });
        }
        (fraction, taken)
    }
}

/// The nearest fragments of a pixel whose outlines vote on its samples'
/// layout ([`mostly_along_columns`]). A pixel deep in hair is covered by
/// its nearest hundred or so (at 1.8 M hairs on the peers dome, 61 M of
/// 222 M fragments are measured), and reading every outline to vote, with
/// a division each, cost some 8 % of the render there.
const VOTERS: usize = 32;

/// Whether the outlines run more along the pixel's columns than along its
/// rows: each outline's first side (a ribbon's along its segment) votes by
/// the share of its length that is up and down, less that across.
fn mostly_along_columns<'o>(outlines: impl Iterator<Item = &'o [Outline]>) -> bool {
    let mut vote = 0.0f32;
    for o in outlines.flatten() {
        let [a, b, ..] = o.corners;
        let (dx, dy) = ((b[0] - a[0]).abs(), (b[1] - a[1]).abs());
        if dx + dy > 0.0 {
            vote += (dy - dx) / (dx + dy);
        }
    }
    vote > 0.0
}

/// The samples of a pixel that `in_front` holds: sample (c, r) is seen
/// when the opaque sub-sample its position falls in is behind the hair.
/// `columns` caches, for the sub-sample count it was made for, row r's
/// samples in each column of sub-samples.
fn seen_rows(in_front: &InFront, columns: &mut (u32, Vec<[u64; 16]>), seen: &mut [u64; ROWS]) {
    let s = in_front.samples.clamp(1, 16);
    if columns.0 != s {
        // Row r's samples at (c + SHIFT[r])/COLS in [sx/s, (sx + 1)/s).
        let edge = |r: usize, v: u32| {
            let x = (v as f64 * COLS as f64 / s as f64 - SHIFT[r] as f64).ceil();
            x.clamp(0.0, COLS as f64) as usize
        };
        columns.0 = s;
        columns.1 = (0..ROWS)
            .map(|r| {
                std::array::from_fn(|sx| {
                    if (sx as u32) < s {
                        FROM[edge(r, sx as u32)] & BELOW[edge(r, sx as u32 + 1)]
                    } else {
                        0
                    }
                })
            })
            .collect();
    }
    for (r, row) in seen.iter_mut().enumerate() {
        let sy = ((2 * r + 1) * s as usize / (2 * ROWS)) as u32;
        let cols = &columns.1[r];
        *row = (0..s)
            .filter(|&sx| in_front.at(sx, sy))
            .fold(0, |m, sx| m | cols[sx as usize]);
    }
}

/// The narrowest a hair is measured at: one and a half samples' spacing,
/// so that every row it crosses holds one of its samples. Thinner hairs
/// (the demo's are 0.003 px) would hold a sample only here and there, and
/// the share of those left clear, summed over hundreds of them, would be
/// noise (0.015 in α in the demo's silhouette). Widened, a hair reads the
/// coverage around it, which for hairs placed at random is its own.
const MEASURED_WIDTH: f64 = 1.5 / COLS as f64;

/// Whether either end of `o` (corners 0 and 3, 1 and 2) is narrower than
/// [`MEASURED_WIDTH`]: the cheap test before [`widened`].
#[inline]
fn thin(o: &Outline) -> bool {
    let [a, b, c, d] = o.corners;
    let across = |p: [f32; 2], q: [f32; 2]| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
    let w = (MEASURED_WIDTH * MEASURED_WIDTH) as f32;
    across(a, d) < w || across(b, c) < w
}

/// `o` widened about its centre line to [`MEASURED_WIDTH`] at either end
/// (corners 0 and 3 are one end, 1 and 2 the other), or `None` when it
/// is that wide already.
fn widened(o: &Outline) -> Option<Outline> {
    let p = o.points();
    let widen = |a: DVec2, b: DVec2, along: DVec2| {
        let (mid, d) = ((a + b) * 0.5, a - b);
        let len = d.length();
        if len >= MEASURED_WIDTH {
            return None;
        }
        // Across the ribbon; an end of no width takes the normal of the side.
        let dir = if len > 1e-12 {
            d / len
        } else {
            along.perp().normalize_or_zero()
        };
        let half = dir * (0.5 * MEASURED_WIDTH);
        Some((mid + half, mid - half))
    };
    let (e0, e1) = (widen(p[0], p[3], p[1] - p[0]), widen(p[1], p[2], p[1] - p[0]));
    if e0.is_none() && e1.is_none() {
        return None;
    }
    let (c0, c3) = e0.unwrap_or((p[0], p[3]));
    let (c1, c2) = e1.unwrap_or((p[1], p[2]));
    let f = |q: DVec2| [q.x as f32, q.y as f32];
    Some(Outline {
        corners: [f(c0), f(c1), f(c2), f(c3)],
        opacity: o.opacity,
    })
}

/// The set bits of `bits`, lowest first.
fn ones(mut bits: u64) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (bits != 0).then(|| {
            let c = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            c
        })
    })
}

/// The mean of `clear(row, column)` at points along the centre lines of
/// outlines that hold no sample: four points on each one's centre line
/// within the pixel. Each point falls in the cell of a sample, whose
/// state it reads: for hairs placed at random that is as likely covered
/// as the point itself, so the estimate is unbiased, only coarser.
fn centreline(own: &[Outline], clear: impl Fn(usize, usize) -> f64) -> f64 {
    const POINTS: usize = 4;
    let cell = |p: DVec2| {
        let r = (p.y * ROWS as f64).floor().clamp(0.0, ROWS as f64 - 1.0) as usize;
        let c = (p.x * COLS as f64 - SHIFT[r] as f64 + 0.5).floor();
        (r, c.clamp(0.0, COLS as f64 - 1.0) as usize)
    };
    let (mut sum, mut count) = (0.0, 0usize);
    for o in own {
        let [c0, c1, c2, c3] = o.points();
        let (m0, m1) = ((c0 + c3) * 0.5, (c1 + c2) * 0.5);
        let d = m1 - m0;
        match clip_to_pixel(m0, d) {
            Some((t0, t1)) => {
                for j in 0..POINTS {
                    let (r, c) = cell(m0 + d * (t0 + (t1 - t0) * (j as f64 + 0.5) / POINTS as f64));
                    sum += clear(r, c);
                    count += 1;
                }
            }
            None => {
                // The centre line misses the pixel but a corner reaches it.
                let (r, c) = cell((c0 + c1 + c2 + c3) * 0.25);
                sum += clear(r, c);
                count += 1;
            }
        }
    }
    if count == 0 {
        1.0
    } else {
        sum / count as f64
    }
}

/// Calls `row(r, bits)` for each sample row r that the convex outline `o`
/// crosses, bit c set for each sample ((c + SHIFT[r])/COLS, (r + ½)/ROWS)
/// inside it: each row's span is where the half-planes of the outline's
/// four edges overlap; the first and last of those rows. Nothing, and
/// `None`, for an outline of no area (seen end-on, or not finite).
#[inline(always)]
fn scan(o: &Outline, mut row: impl FnMut(usize, u64)) -> Option<(usize, usize)> {
    let (mut from, mut to) = ([0u8; ROWS], [0u8; ROWS]);
    let rows = spans(o, &mut from, &mut to);
    if let Some((r0, r1)) = rows {
        for r in r0..r1 + 1 {
            row(r, bits(&from, &to, r));
        }
    }
    rows
}

/// [`scan`] of two outlines at once, `row(r, bits of a, bits of b)` over
/// the rows either crosses: a thin hair's widened outline, which it is
/// measured over, and its own, which covers the samples.
#[inline(always)]
fn scan_pair(a: &Outline, b: &Outline, mut row: impl FnMut(usize, u64, u64)) {
    let (mut fa, mut ta, mut fb, mut tb) = ([0u8; ROWS], [0u8; ROWS], [0u8; ROWS], [0u8; ROWS]);
    // A row an outline does not cross keeps span [0, 0): no bits.
    let (r0, r1) = match (spans(a, &mut fa, &mut ta), spans(b, &mut fb, &mut tb)) {
        (None, None) => return,
        (Some(r), None) | (None, Some(r)) => r,
        (Some((a0, a1)), Some((b0, b1))) => (a0.min(b0), a1.max(b1)),
    };
    for r in r0..r1 + 1 {
        row(r, bits(&fa, &ta, r), bits(&fb, &tb, r));
    }
}

/// Row r's bits from the first and past-the-last columns of its span.
#[inline(always)]
fn bits(from: &[u8; ROWS], to: &[u8; ROWS], r: usize) -> u64 {
    FROM[from[r] as usize & 127] & BELOW[to[r] as usize & 127]
}

/// The spans of [`scan`]: for each row r the outline crosses, its first
/// column `from[r]` and past its last `to[r]`; the rows, or `None`. A
/// column is 0 to [`COLS`], a byte: the arrays, made anew for every
/// outline, are then a quarter of the memory to clear.
#[inline(always)]
fn spans(o: &Outline, from: &mut [u8; ROWS], to: &mut [u8; ROWS]) -> Option<(usize, usize)> {
    let mut p = o.corners;
    let mut twice = 0.0;
    for i in 0..4 {
        let (a, b) = (p[i], p[(i + 1) % 4]);
        twice += a[0] * b[1] - a[1] * b[0];
    }
    if twice.is_nan() || twice.abs() <= 1e-18 {
        return None;
    }
    if twice < 0.0 {
        p.reverse();
    }
    let (gx, gy) = (COLS as f32, ROWS as f32);
    // Corners in sample units: sample (c, r) sits at column c + SHIFT[r],
    // row r.
    let p = p.map(|[x, y]| [x * gx, y * gy - 0.5]);
    let (ymin, ymax) = p.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), q| {
        (lo.min(q[1]), hi.max(q[1]))
    });
    // Only the rows where the outline lies over the pixel's columns can
    // hold its samples: an outline longer than the pixel (a segment's
    // trapezoid) crossing near a corner spans rows it has no sample in.
    let (ymin, ymax) = over_columns(&p, gx).map_or((ymin, ymax), |(lo, hi)| (ymin.max(lo), ymax.min(hi)));
    let r0 = ymin.ceil().max(0.0);
    let r1 = ymax.floor().min(gy - 1.0);
    if r0.is_nan() || r1.is_nan() || r0 > r1 {
        return None;
    }
    // Counter-clockwise (in these axes), the inside is left of each edge:
    // an edge along increasing y bounds the columns from above, one along
    // decreasing y from below, by a.x + s·(r − a.y) at row r (measured from the edge's
    // end, so that where it binds it is not a difference of large
    // numbers). A row's span is the tightest of the bounds; each kind is
    // kept in the order of the edges, unused entries ∓∞.
    let (mut lower, mut upper) = (Bounds::NONE_BELOW, Bounds::NONE_ABOVE);
    for i in 0..4 {
        let (a, b) = (p[i], p[(i + 1) % 4]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        if ey > 0.0 {
            upper.push(a[0], ex / ey, a[1]);
        } else if ey < 0.0 {
            lower.push(a[0], ex / ey, a[1]);
        }
    }
    let (r0, r1) = (r0 as usize, r1 as usize);
    // A ribbon's outline has two bounds of each kind, a long side and an
    // end: the rows then need only those.
    if lower.n <= 2 && upper.n <= 2 {
        fill_spans::<2>(&lower, &upper, (r0, r1), from, to);
    } else {
        fill_spans::<4>(&lower, &upper, (r0, r1), from, to);
    }
    Some((r0, r1))
}

/// Bounds on a row's columns, `x + s·(r − y)` for row r, of one kind
/// (lower or upper): the first `n` are an outline's edges.
struct Bounds {
    x: [f32; 4],
    s: [f32; 4],
    y: [f32; 4],
    n: usize,
}

impl Bounds {
    /// No lower bound: each entry −∞ at every row.
    const NONE_BELOW: Bounds = Bounds {
        x: [f32::NEG_INFINITY; 4],
        s: [0.0; 4],
        y: [0.0; 4],
        n: 0,
    };
    /// No upper bound.
    const NONE_ABOVE: Bounds = Bounds {
        x: [f32::INFINITY; 4],
        s: [0.0; 4],
        y: [0.0; 4],
        n: 0,
    };

    #[inline(always)]
    fn push(&mut self, x: f32, s: f32, y: f32) {
        (self.x[self.n], self.s[self.n], self.y[self.n]) = (x, s, y);
        self.n += 1;
    }
}

/// The spans of rows `r0..=r1` from the first `E` bounds of each kind
/// (those beyond are ∓∞, and would not change a span), four rows at a
/// time, branch-free, so that it runs as vectors.
#[inline(always)]
fn fill_spans<const E: usize>(
    lower: &Bounds,
    upper: &Bounds,
    (r0, r1): (usize, usize),
    from: &mut [u8; ROWS],
    to: &mut [u8; ROWS],
) {
    for chunk in r0 / 4..r1 / 4 + 1 {
        let rf: [f32; 4] = std::array::from_fn(|j| ROW[4 * chunk + j]);
        let shift: [f32; 4] = std::array::from_fn(|j| SHIFT[4 * chunk + j]);
        let (mut lo, mut hi) = ([f32::NEG_INFINITY; 4], [f32::INFINITY; 4]);
        for e in 0..E {
            for j in 0..4 {
                let l = lower.x[e] + lower.s[e] * (rf[j] - lower.y[e]);
                let h = upper.x[e] + upper.s[e] * (rf[j] - upper.y[e]);
                lo[j] = if l > lo[j] { l } else { lo[j] };
                hi[j] = if h < hi[j] { h } else { hi[j] };
            }
        }
        for j in 0..4 {
            from[4 * chunk + j] = column((lo[j] - shift[j]).ceil()) as u8;
            to[4 * chunk + j] = column((hi[j] - shift[j]).floor() + 1.0) as u8;
        }
    }
}

/// The least and greatest y of the convex polygon `p` (sample units)
/// where it lies within `0 ≤ x ≤ width`: its corners there, and where its
/// edges cross x = 0 and x = width. `None` when no part of it does.
#[inline(always)]
fn over_columns(p: &[[f32; 2]; 4], width: f32) -> Option<(f32, f32)> {
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for i in 0..4 {
        let (a, b) = (p[i], p[(i + 1) % 4]);
        if a[0] >= 0.0 && a[0] <= width {
            lo = lo.min(a[1]);
            hi = hi.max(a[1]);
        }
        for x in [0.0, width] {
            if (a[0] < x) != (b[0] < x) {
                let y = a[1] + (b[1] - a[1]) * ((x - a[0]) / (b[0] - a[0]));
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    // Rounding in the crossings must not cut a row the polygon holds:
    // widen by a little, which at worst scans a row more.
    (lo <= hi).then_some((lo - 1e-3, hi + 1e-3))
}

/// A whole number of columns, clamped to `0..=COLS`, as a table index:
/// by adding 1.5·2²³, whose float's low bits are then the number (no
/// saturating conversion, no bounds check on the 128-entry tables).
#[inline(always)]
fn column(x: f32) -> usize {
    const MAGIC: f32 = 12_582_912.0;
    let x = if x > 0.0 { x } else { 0.0 };
    let x = if x < COLS as f32 { x } else { COLS as f32 };
    ((x + MAGIC).to_bits().wrapping_sub(MAGIC.to_bits()) & 127) as usize
}

/// `FROM[c]`: the bits c and up; `BELOW[c]`: the bits under c (for c up
/// to 64; the rest only fill the tables to 128 entries).
const FROM: [u64; 128] = table(true);
const BELOW: [u64; 128] = table(false);

const fn table(from: bool) -> [u64; 128] {
    let mut t = [0u64; 128];
    let mut c = 0;
    while c < 128 {
        let below = if c >= 64 { u64::MAX } else { (1u64 << c) - 1 };
        t[c] = if from { !below } else { below };
        c += 1;
    }
    t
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
        Overlap::default().composite_exact(&near_to_far, true, |k| (&sorted[k].1, &InFront::ALL))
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
            // The samples resolve the overlap to about their spacing along
            // its edges: the issue's 10⁻³.
            let p = exact(&[near.clone(), far.clone()]);
            assert!(
                (p.alpha - union).abs() < 1e-3,
                "θ {degrees}: α {} union {union}",
                p.alpha
            );
            assert_eq!(p.n, 2);
            // Independence errs here by four times the tolerance or more.
            assert!((independent(&[near, far]).alpha - union).abs() > 4e-3);
            // Whichever is nearer, the union is the same.
            let swapped = exact(&[ribbon(a, b, w1, 1.0, 0, 2.0), ribbon(c, d, w2, 1.0, 1, 1.0)]);
            assert!((swapped.alpha - union).abs() < 1e-3);
        }
    }

    #[test]
    fn a_pixel_known_opaque_composites_as_one_searched() {
        // Told that no outline is translucent, the pixel is composited as
        // when it looks for one and finds none: to the bit.
        let frags: Vec<_> = (0..24u32)
            .map(|i| {
                let (a, b) = through_centre(0.4 + 0.23 * i as f64);
                let shift = DVec2::new(0.03 * (i % 5) as f64, -0.02 * (i % 7) as f64);
                ribbon(
                    a + shift,
                    b + shift,
                    0.02 + 0.004 * (i % 3) as f64,
                    1.0,
                    i,
                    1.0 + (i * 7 % 24) as f32,
                )
            })
            .collect();
        let mut sorted: Vec<&(Fragment, Vec<Outline>)> = frags.iter().collect();
        sorted.sort_by(|a, b| a.0.depth.total_cmp(&b.0.depth));
        let near_to_far: Vec<Fragment> = sorted.iter().map(|f| f.0).collect();
        let shape = |k: usize| (&sorted[k].1[..], &InFront::ALL);
        let searched = Overlap::default().composite_exact(&near_to_far, true, shape);
        let known = Overlap::default().composite_exact(&near_to_far, false, shape);
        assert!(searched.alpha > 0.2 && searched.alpha < 1.0, "α {}", searched.alpha);
        assert_eq!(searched, known);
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
        // (The second is measured partly by the samples it newly covers,
        // in proportion to those the first covers, 10 %: to about 10⁻⁴.)
        let sum: f64 = apart.iter().map(|f| f.0.dalpha as f64).sum();
        assert!(
            (exact(&apart).alpha - sum).abs() < 5e-4,
            "α {} sum {sum}",
            exact(&apart).alpha
        );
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
        // To the samples' resolution of the near ribbon's edges along the
        // rows: 0.2 px wide, it holds 13 rows of samples where 12.8 fit.
        let p = exact(&[near, far]);
        assert!((p.alpha - expect).abs() < 2e-3, "α {} expected {expect}", p.alpha);
    }
}

#[cfg(test)]
mod random_strips {
    use super::tests_support::*;
    use super::*;
    use crate::rng::Rng;

    /// `n` strips of width `w` through pixel (0, 0), each placed and
    /// turned at random, nearest first; and the area of their union where
    /// `keep` holds, supersampled on a `grid`² grid.
    fn strips(
        mut rng: Rng,
        n: usize,
        w: f64,
        grid: usize,
        keep: impl Fn(DVec2) -> bool,
    ) -> (Vec<(Fragment, Vec<Outline>)>, f64) {
        let mut frags = Vec::new();
        let mut lines = Vec::new();
        for i in 0..n {
            let c = DVec2::new(rng.uniform(), rng.uniform());
            let angle = rng.uniform() * std::f64::consts::PI;
            let d = DVec2::new(angle.cos(), angle.sin());
            frags.push(ribbon(c - 2.0 * d, c + 2.0 * d, w, 1.0, i as u32, 1.0 + i as f32));
            lines.push((c, d));
        }
        let inside = |p: DVec2| keep(p) && lines.iter().any(|&(c, d)| (p - c).perp_dot(d).abs() <= 0.5 * w);
        (frags, crate::disc::supersampled(inside, 0, 0, grid))
    }

    /// Over `pixels` pixels of `n` random strips: the mean α of the exact
    /// mode less the mean supersampled truth (the bias), and the worst
    /// pixel's error.
    fn bias(n: usize, w: f64, pixels: u64, grid: usize) -> (f64, f64) {
        let (mut sum_e, mut sum_t, mut sum_i, mut worst) = (0.0, 0.0, 0.0, 0.0f64);
        for seed in 0..pixels {
            let (frags, truth) = strips(Rng::keyed(seed, n as u64), n, w, grid, |_| true);
            let e = exact(&frags).alpha;
            sum_e += e;
            sum_t += truth;
            sum_i += independent(&frags).alpha;
            worst = worst.max((e - truth).abs());
        }
        let m = pixels as f64;
        eprintln!(
            "n {n} w {w}: mean exact {} independent {} truth {}, worst {worst}",
            sum_e / m,
            sum_i / m,
            sum_t / m
        );
        ((sum_e - sum_t) / m, worst)
    }

    #[test]
    fn random_strips_cover_their_supersampled_union() {
        // Strips placed independently at random, against a 256²
        // supersampling of their union: no bias over many pixels, also
        // where the hairs cover nearly all of the pixel (n = 192, α ≈
        // 0.9998), where a ratio of samples summed past 1 and cut there
        // would be biased dark by 2·10⁻³.
        for (n, limit) in [(10usize, 1e-3), (40, 1e-3), (192, 1e-4)] {
            let (bias, worst) = bias(n, 0.05, 40, 256);
            assert!(bias.abs() < limit, "n {n}: biased by {bias}");
            assert!(worst < 0.01, "n {n}: a pixel off by {worst}");
        }
    }

    #[test]
    fn a_pile_half_behind_a_surface_shows_the_union_beside_it() {
        // An opaque surface in front of every strip over the right half of
        // the pixel (4 × 4 sub-samples, the two right columns hidden): δα
        // is halved, as the z-buffer's fraction has it, and the pixel must
        // show the union's part in the left half, also where the samples
        // carry the estimate as the pile fills the pixel. Taking each strip
        // as half transparent instead gave 0.61 for 0.42 at n = 40.
        let mut left = InFront {
            samples: 4,
            bits: [0; 4],
        };
        for sy in 0..4 {
            left.bits[0] |= 0b0011 << (4 * sy);
        }
        for n in [40usize, 192] {
            let (mut sum, mut truth) = (0.0, 0.0);
            for seed in 0..20 {
                let (frags, t) = strips(Rng::keyed(seed, n as u64), n, 0.05, 256, |p| p.x < 0.5);
                truth += t;
                let near_to_far: Vec<Fragment> = frags
                    .iter()
                    .map(|f| Fragment {
                        dalpha: f.0.dalpha * 0.5,
                        ..f.0
                    })
                    .collect();
                sum += Overlap::default()
                    .composite_exact(&near_to_far, true, |k| (&frags[k].1, &left))
                    .alpha;
            }
            let bias = (sum - truth) / 20.0;
            assert!(bias.abs() < 1e-3, "n {n}: {} against {}", sum / 20.0, truth / 20.0);
        }
    }

    #[test]
    fn a_pixel_of_upright_hairs_is_measured_as_its_mirror_image() {
        // Hairs mostly along the columns, some of them thin, some partly
        // behind a surface: the pixel is measured on transposed samples,
        // which is measuring its reflection in the diagonal (hairs mostly
        // along the rows) on the samples as they are, to the bit.
        let mut hidden = InFront {
            samples: 4,
            bits: [0; 4],
        };
        hidden.bits[0] = 0b0000_0001_0011_1111; // seen: a row of four, then two, then one
        for n in [2usize, 7, 40] {
            let frags: Vec<(Fragment, Vec<Outline>)> = (0..n)
                .map(|i| {
                    let tilt = 1.2 + 0.7 * ((i * 37 % 11) as f64 / 11.0);
                    let (a, b) = through_centre(tilt);
                    let shift = DVec2::new(0.07 * (i % 9) as f64 - 0.3, 0.05 * (i % 5) as f64);
                    let width = if i % 3 == 0 { 0.004 } else { 0.06 };
                    ribbon(a + shift, b + shift, width, 1.0, i as u32, 1.0 + i as f32)
                })
                .collect();
            let mirrored: Vec<Vec<Outline>> = frags
                .iter()
                .map(|f| f.1.iter().map(Outline::transposed).collect())
                .collect();
            assert!(mostly_along_columns(frags.iter().map(|f| &f.1[..])));
            assert!(!mostly_along_columns(mirrored.iter().map(|o| &o[..])));
            let near_to_far: Vec<Fragment> = frags.iter().map(|f| f.0).collect();
            let seen = |k: usize| if k % 4 == 1 { hidden } else { InFront::ALL };
            let seen_mirrored: Vec<InFront> = (0..n).map(|k| seen(k).transposed()).collect();
            let seen: Vec<InFront> = (0..n).map(seen).collect();
            let upright = Overlap::default().composite_exact(&near_to_far, true, |k| (&frags[k].1, &seen[k]));
            let mirror = Overlap::default().composite_exact(&near_to_far, true, |k| (&mirrored[k], &seen_mirrored[k]));
            assert_eq!(upright, mirror, "n {n}");
            assert!(upright.alpha > 0.0 && upright.alpha < 1.0);
        }
    }

    #[test]
    fn opaque_sub_samples_transpose_by_the_diagonal() {
        let mut m = InFront {
            samples: 5,
            bits: [0; 4],
        };
        for (sx, sy) in [(0, 0), (4, 1), (1, 3), (2, 4)] {
            m.bits[0] |= 1 << (sy * 5 + sx);
        }
        let t = m.transposed();
        for sy in 0..5 {
            for sx in 0..5 {
                assert_eq!(t.at(sx, sy), m.at(sy, sx));
            }
        }
        assert_ne!(t, m);
        assert_eq!(t.transposed(), m);
        assert_eq!(t.fraction(), m.fraction());
        assert_eq!(InFront::ALL.transposed(), InFront::ALL);
    }

    #[test]
    fn strips_thinner_than_the_samples_spacing_are_unbiased() {
        // A quarter of the samples' spacing wide: most of them hold no
        // sample, and are measured over their outlines widened.
        let (bias, _) = bias(150, 0.25 / COLS as f64, 40, 512);
        assert!(bias.abs() < 1e-3, "biased by {bias}");
    }
}
