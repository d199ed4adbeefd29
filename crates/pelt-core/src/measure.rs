//! Measurements taken while rendering: the raw, mergeable sums that the
//! analysis (`pelt-analysis`) turns into the paper's statistics.
//!
//! - [`DalphaAccumulator`]: moments and a fine histogram of δα over visible
//!   fragments (the paper's figure 1);
//! - [`PairAccumulator`]: sums over same-pixel pairs and depth ranks, for
//!   the independence and depth-order assumptions;
//! - [`TileMean`]: mean δα per tile, for homogeneity.
//!
//! Every accumulator merges in a fixed order, so the results do not depend
//! on the thread count.

use serde::{Deserialize, Serialize};

/// Fine log-spaced bins for δα: 1000 per decade from 1e-8 to 1.
const DECADES: f64 = 8.0;
const PER_DECADE: f64 = 1000.0;

/// Streaming moments and a fine histogram of δα, mergeable in a fixed
/// order so that results do not depend on the thread count.
#[derive(Clone, Debug)]
pub struct DalphaAccumulator {
    /// Fragments seen.
    pub count: u64,
    sum: f64,
    sum2: f64,
    min: f64,
    max: f64,
    fine: Vec<u64>,
}

impl Default for DalphaAccumulator {
    fn default() -> Self {
        DalphaAccumulator {
            count: 0,
            sum: 0.0,
            sum2: 0.0,
            min: f64::INFINITY,
            max: 0.0,
            fine: vec![0; (DECADES * PER_DECADE) as usize + 1],
        }
    }
}

fn fine_bin(x: f64) -> usize {
    let b = ((x.log10() + DECADES) * PER_DECADE).floor();
    b.clamp(0.0, DECADES * PER_DECADE) as usize
}

/// [`fine_bin`] of an f32, by table: the same bin for every f32 (a test
/// checks each bin's edge), without a logarithm. The table has an entry
/// for each 2¹³ consecutive f32 bit patterns from 1e-8 to 1, a span of at
/// most 0.1 %, narrower than a bin (0.23 %), so that at most one bin
/// edge falls in it: the entry holds the bin at its start and the first
/// bit pattern of the next bin (`u32::MAX` where there is none).
fn fine_bin_f32(x: f32) -> usize {
    let table = fine_table();
    let bits = x.to_bits();
    let k = (bits >> FINE_SHIFT) as usize;
    match k.checked_sub(table.first).and_then(|i| table.entries.get(i)) {
        Some(&(bin, next)) if x > 0.0 => bin as usize + (bits >= next) as usize,
        _ => fine_bin(x as f64),
    }
}

/// Bit patterns of f32 per entry of [`fine_table`], as a shift.
const FINE_SHIFT: u32 = 13;

struct FineTable {
    /// The first entry's `bits >> FINE_SHIFT`.
    first: usize,
    /// (bin at the entry's first pattern, first pattern of the next bin).
    entries: Vec<(u32, u32)>,
}

fn fine_table() -> &'static FineTable {
    static TABLE: std::sync::OnceLock<FineTable> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let bin = |bits: u32| fine_bin(f32::from_bits(bits) as f64);
        let first = (10f32.powf(-DECADES as f32).to_bits() >> FINE_SHIFT) as usize;
        let end = (1f32.to_bits() >> FINE_SHIFT) as usize;
        let entries = (first..end)
            .map(|k| {
                let lo = (k as u32) << FINE_SHIFT;
                let hi = lo | ((1 << FINE_SHIFT) - 1);
                let (b_lo, b_hi) = (bin(lo), bin(hi));
                if b_hi == b_lo {
                    return (b_lo as u32, u32::MAX);
                }
                // The first pattern past the edge: fine_bin grows with x.
                let (mut a, mut b) = (lo, hi);
                while b - a > 1 {
                    let m = a + (b - a) / 2;
                    if bin(m) == b_lo {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                (b_lo as u32, b)
            })
            .collect();
        FineTable { first, entries }
    })
}

fn fine_center(b: usize) -> f64 {
    10f64.powf((b as f64 + 0.5) / PER_DECADE - DECADES)
}

impl DalphaAccumulator {
    #[inline]
    /// Adds one fragment's δα.
    pub fn add(&mut self, dalpha: f64) {
        self.add_binned(dalpha, fine_bin(dalpha));
    }

    /// [`DalphaAccumulator::add`] of an f32 δα (a fragment's, as stored),
    /// its bin found by table.
    #[inline]
    pub fn add_f32(&mut self, dalpha: f32) {
        self.add_binned(dalpha as f64, fine_bin_f32(dalpha));
    }

    #[inline]
    fn add_binned(&mut self, dalpha: f64, bin: usize) {
        self.count += 1;
        self.sum += dalpha;
        self.sum2 += dalpha * dalpha;
        self.min = self.min.min(dalpha);
        self.max = self.max.max(dalpha);
        self.fine[bin] += 1;
    }

    /// Adds another accumulator's sample.
    pub fn merge(&mut self, other: &DalphaAccumulator) {
        self.count += other.count;
        self.sum += other.sum;
        self.sum2 += other.sum2;
        self.min = self.min.min(other.min);
        self.max = self.max.max(other.max);
        for (a, b) in self.fine.iter_mut().zip(&other.fine) {
            *a += b;
        }
    }

    /// Mean δα (0 when empty).
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum / self.count as f64
        }
    }

    /// Sample standard deviation of δα.
    pub fn std(&self) -> f64 {
        if self.count < 2 {
            return 0.0;
        }
        let m = self.mean();
        ((self.sum2 / self.count as f64 - m * m).max(0.0) * self.count as f64 / (self.count - 1) as f64).sqrt()
    }

    /// The q-quantile, to the fine bins' resolution (0.23 %).
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = (q * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (b, &c) in self.fine.iter().enumerate() {
            seen += c;
            if seen >= target {
                return fine_center(b).min(self.max).max(self.min);
            }
        }
        self.max
    }

    /// Kolmogorov–Smirnov distance to another sample: the largest gap
    /// between the two empirical CDFs, at the fine bins' resolution.
    pub fn ks_distance(&self, other: &DalphaAccumulator) -> f64 {
        if self.count == 0 || other.count == 0 {
            return if self.count == other.count { 0.0 } else { 1.0 };
        }
        let (mut a, mut b, mut d) = (0u64, 0u64, 0.0f64);
        for (x, y) in self.fine.iter().zip(&other.fine) {
            a += x;
            b += y;
            d = d.max((a as f64 / self.count as f64 - b as f64 / other.count as f64).abs());
        }
        d
    }

    /// `bins` equal bins from 0 to the 99.9th percentile; larger values
    /// fall in the last bin.
    pub fn histogram(&self, bins: usize) -> Histogram {
        let top = self.quantile(0.999).max(1e-12) * 1.0001;
        let width = top / bins as f64;
        let mut counts = vec![0u64; bins];
        for (b, &c) in self.fine.iter().enumerate() {
            if c > 0 {
                let i = ((fine_center(b) / width) as usize).min(bins - 1);
                counts[i] += c;
            }
        }
        Histogram {
            edges: (0..=bins).map(|i| i as f64 * width).collect(),
            counts,
        }
    }
}

/// A histogram: `counts[i]` values fell in `[edges[i], edges[i+1])`.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct Histogram {
    /// Bin edges, one more than bins.
    pub edges: Vec<f64>,
    /// Values per bin.
    pub counts: Vec<u64>,
}

/// Streaming sums over the pixels of a render for the independence checks.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairAccumulator {
    /// Σ over pixels of Σ_{i<j} δα_i δα_j, and the number of such pairs.
    pair_products: f64,
    pairs: f64,
    /// Σ (n − 1)·δα and Σ (n − 1)·δα²: the moments of one member of a
    /// random pair, for the intraclass correlation.
    pair_weighted: f64,
    pair_weighted2: f64,
    /// Over fragments of pixels with n ≥ 2: depth rank r ∈ [0, 1] (0 the
    /// farthest) against δα.
    count: f64,
    sum_r: f64,
    sum_r2: f64,
    sum_d: f64,
    sum_d2: f64,
    sum_rd: f64,
}

impl PairAccumulator {
    /// One pixel's δα, farthest first.
    pub fn add_pixel(&mut self, dalpha_far_to_near: &[f64]) {
        let n = dalpha_far_to_near.len();
        if n < 2 {
            return;
        }
        // One pass for the pixel's sums of δα, δα² and k·δα; the ranks
        // r = k/(n − 1) of k = 0..n sum in closed form: n/2, and
        // n(2n − 1)/(6(n − 1)) for r².
        let (mut s1, mut s2, mut sk) = (0.0, 0.0, 0.0);
        for (k, &d) in dalpha_far_to_near.iter().enumerate() {
            s1 += d;
            s2 += d * d;
            sk += k as f64 * d;
        }
        let (nf, m) = (n as f64, (n - 1) as f64);
        self.pair_products += 0.5 * (s1 * s1 - s2);
        self.pairs += 0.5 * nf * m;
        self.pair_weighted += m * s1;
        self.pair_weighted2 += m * s2;
        self.count += nf;
        self.sum_r += 0.5 * nf;
        self.sum_r2 += nf * (2.0 * nf - 1.0) / (6.0 * m);
        self.sum_d += s1;
        self.sum_d2 += s2;
        self.sum_rd += sk / m;
    }

    /// Number of same-pixel pairs seen.
    pub fn pairs(&self) -> f64 {
        self.pairs
    }

    /// Adds another accumulator's sums.
    pub fn merge(&mut self, o: &PairAccumulator) {
        self.pair_products += o.pair_products;
        self.pairs += o.pairs;
        self.pair_weighted += o.pair_weighted;
        self.pair_weighted2 += o.pair_weighted2;
        self.count += o.count;
        self.sum_r += o.sum_r;
        self.sum_r2 += o.sum_r2;
        self.sum_d += o.sum_d;
        self.sum_d2 += o.sum_d2;
        self.sum_rd += o.sum_rd;
    }

    /// Correlation of δα over pairs of hairs in one pixel (the intraclass
    /// correlation): (⟨δα_i δα_j⟩ − ⟨δα⟩²) / var(δα), the mean and variance
    /// taken over pair members, so that pixels with many hairs weigh the
    /// same on both sides. 0 for independent δα of one distribution.
    pub fn pair_correlation(&self) -> f64 {
        if self.pairs == 0.0 {
            return 0.0;
        }
        let members = 2.0 * self.pairs;
        let mean = self.pair_weighted / members;
        let var = self.pair_weighted2 / members - mean * mean;
        if var <= 0.0 {
            return 0.0;
        }
        (self.pair_products / self.pairs - mean * mean) / var
    }

    /// Pearson correlation of depth rank and δα within pixels.
    pub fn depth_correlation(&self) -> f64 {
        let n = self.count;
        if n < 2.0 {
            return 0.0;
        }
        let cov = self.sum_rd / n - (self.sum_r / n) * (self.sum_d / n);
        let vr = self.sum_r2 / n - (self.sum_r / n).powi(2);
        let vd = self.sum_d2 / n - (self.sum_d / n).powi(2);
        if vr <= 0.0 || vd <= 0.0 {
            0.0
        } else {
            cov / (vr * vd).sqrt()
        }
    }
}

/// Mean δα of one image tile.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TileMean {
    /// Tile's left pixel.
    pub x: u32,
    /// Tile's top pixel.
    pub y: u32,
    /// Visible fragments in the tile.
    pub fragments: u64,
    /// Their mean δα.
    pub mean: f64,
}

/// Everything a render measured besides its image: what the analysis
/// (`pelt-analysis`) turns into statistics, fits and assumption checks.
#[derive(Clone, Debug)]
pub struct Measurements {
    /// Hairs rendered.
    pub hairs: u64,
    /// Particles rendered.
    pub particles: u64,
    /// The density they were rendered at.
    pub density: f64,
    /// The renormalization factor asked for.
    pub renormalization_factor: f64,
    /// The estimator of T asked for.
    pub renormalization_model: crate::renormalize::Model,
    /// What each hair's and particle's brightness variation was scaled by (√(1/RF) under
    /// `render.renormalization_contrast`, else 1).
    pub variation_contrast: f64,
    /// How fragments were ordered.
    pub hiding: crate::hide::Hiding,
    /// A geometric compensation, when one replaced image renormalization.
    pub compensation: Option<crate::compensation::CompensationStats>,
    /// δα of every visible hair fragment.
    pub dalpha: DalphaAccumulator,
    /// δα of every visible particle fragment: a disc's coverage is
    /// distributed unlike a ribbon's, so the two are kept apart.
    pub particle_dalpha: DalphaAccumulator,
    /// Same-pixel pair sums, in depth order.
    pub pairs: PairAccumulator,
    /// Mean δα of each tile, in tile order.
    pub tiles: Vec<TileMean>,
    /// Mean particle δα of each tile, in tile order.
    pub particle_tiles: Vec<TileMean>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_and_quantiles_of_a_known_sample() {
        let mut a = DalphaAccumulator::default();
        for i in 1..=1000 {
            a.add(i as f64 * 1e-5);
        }
        assert!((a.mean() - 0.005005).abs() < 1e-12);
        let std = (((1000.0f64 * 1000.0 - 1.0) / 12.0) * 1000.0 / 999.0).sqrt() * 1e-5;
        assert!((a.std() - std).abs() < 1e-9, "{} {std}", a.std());
        assert!((a.quantile(0.5) - 0.005).abs() / 0.005 < 3e-3);
        let h = a.histogram(10);
        assert_eq!(h.counts.iter().sum::<u64>(), 1000);
        assert!(h.counts.iter().all(|&c| (95..=105).contains(&c)), "{:?}", h.counts);
    }

    #[test]
    fn merging_equals_adding() {
        let mut a = DalphaAccumulator::default();
        let mut b = DalphaAccumulator::default();
        let mut all = DalphaAccumulator::default();
        for i in 0..100 {
            let x = 0.001 + i as f64 * 1e-4;
            if i % 3 == 0 {
                a.add(x);
            } else {
                b.add(x);
            }
            all.add(x);
        }
        a.merge(&b);
        assert_eq!(a.count, all.count);
        assert!((a.mean() - all.mean()).abs() < 1e-15);
        assert_eq!(a.fine, all.fine);
    }

    /// The table gives every f32 the bin the logarithm gives: on both
    /// sides of each bin edge, at each entry's ends, and at a million
    /// random values (and at the ends of the range and beyond it).
    #[test]
    fn the_f32_bin_table_agrees_with_the_logarithm() {
        let t = fine_table();
        let check = |bits: u32| {
            let x = f32::from_bits(bits);
            assert_eq!(fine_bin_f32(x), fine_bin(x as f64), "{x:e} ({bits:#x})");
        };
        let mut edges = 0;
        for (i, &(_, next)) in t.entries.iter().enumerate() {
            let lo = ((t.first + i) as u32) << FINE_SHIFT;
            check(lo);
            check(lo | ((1 << FINE_SHIFT) - 1));
            if next != u32::MAX {
                edges += 1;
                for b in next.saturating_sub(64)..next + 64 {
                    check(b);
                }
            }
        }
        // 1000 bins a decade, over eight decades.
        assert!(edges > 7900, "{edges} edges");
        let mut s = 7u64;
        for _ in 0..1_000_000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            check(((s >> 33) as u32) % 1f32.to_bits());
        }
        for x in [
            0.0f32,
            -0.0,
            1e-9,
            1e-8,
            1.0,
            1.5,
            f32::INFINITY,
            -1.0,
            f32::NAN,
            f32::MIN_POSITIVE,
        ] {
            assert_eq!(fine_bin_f32(x), fine_bin(x as f64), "{x:e}");
        }
    }

    #[test]
    fn independent_pairs_have_no_correlation() {
        let mut rng = crate::rng::Rng::keyed(1, 2);
        let mut acc = PairAccumulator::default();
        for k in 0..5000 {
            // Pixels of different hair counts, δα independent of it.
            let px: Vec<f64> = (0..2 + k % 30).map(|_| 0.002 + 0.002 * rng.uniform()).collect();
            acc.add_pixel(&px);
        }
        assert!(acc.pair_correlation().abs() < 0.02, "{}", acc.pair_correlation());
        assert!(acc.depth_correlation().abs() < 0.02);
    }

    #[test]
    fn depth_rank_sums_match_the_fragment_by_fragment_ones() {
        // The closed forms of Σr and Σr² per pixel against summing each
        // fragment's rank, and the correlation from either.
        let mut rng = crate::rng::Rng::keyed(9, 3);
        let mut acc = PairAccumulator::default();
        let (mut count, mut r1, mut r2, mut d1, mut d2, mut rd) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for p in 0..3000 {
            let n = 2 + p % 97;
            let px: Vec<f64> = (0..n).map(|k| 0.01 * (1.0 + rng.uniform()) + 1e-4 * k as f64).collect();
            acc.add_pixel(&px);
            for (k, &d) in px.iter().enumerate() {
                let r = k as f64 / (n - 1) as f64;
                (count, r1, r2, d1, d2, rd) = (count + 1.0, r1 + r, r2 + r * r, d1 + d, d2 + d * d, rd + r * d);
            }
        }
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        assert_eq!(acc.count, count);
        assert!(
            close(acc.sum_r, r1) && close(acc.sum_r2, r2),
            "{} {r1} {} {r2}",
            acc.sum_r,
            acc.sum_r2
        );
        assert!(close(acc.sum_d, d1) && close(acc.sum_d2, d2) && close(acc.sum_rd, rd));
        let cov = rd / count - (r1 / count) * (d1 / count);
        let reference = cov / ((r2 / count - (r1 / count).powi(2)) * (d2 / count - (d1 / count).powi(2))).sqrt();
        assert!(reference > 0.1, "{reference}");
        assert!(
            (acc.depth_correlation() - reference).abs() < 1e-9,
            "{} {reference}",
            acc.depth_correlation()
        );
    }

    #[test]
    fn shared_pixel_factors_correlate_and_trends_show() {
        let mut rng = crate::rng::Rng::keyed(4, 2);
        let mut acc = PairAccumulator::default();
        for _ in 0..5000 {
            // Every hair of a pixel shares its pixel's scale; δα grows nearer.
            let scale = 1.0 + rng.uniform() * 3.0;
            let px: Vec<f64> = (0..8)
                .map(|k| scale * 0.001 * (1.0 + 0.2 * k as f64 + 0.1 * rng.uniform()))
                .collect();
            acc.add_pixel(&px);
        }
        assert!(acc.pair_correlation() > 0.5);
        assert!(acc.depth_correlation() > 0.2);
    }
}
