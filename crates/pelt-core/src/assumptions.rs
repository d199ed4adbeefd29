//! The paper's three assumptions (its section 3), checked on a render.
//!
//! 1. **Ensemble**: the rendered δα are a representative sample. The δα
//!    distribution of n hairs should match that of K·n hairs of the same
//!    groom (`--density K`): Kolmogorov–Smirnov distance between the two.
//! 2. **Independence**: ⟨δα_i δα_j⟩ = ⟨δα_i⟩⟨δα_j⟩ for hairs i ≠ j in one
//!    pixel: the correlation of δα over such pairs; and no trend of δα with
//!    depth order inside a pixel.
//! 3. **Homogeneity**: ⟨δα⟩ is the same everywhere: the spread of the mean
//!    δα of image tiles, against the spread that sampling alone gives.
//!
//! Each check yields a number, a threshold and a verdict with its reason.

use serde::{Deserialize, Serialize};

use crate::stats::DalphaAccumulator;

/// One assumption, tested.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Check {
    pub name: String,
    /// The assumption as the paper states it.
    pub assumption: String,
    /// What is measured.
    pub measure: String,
    pub value: f64,
    pub threshold: f64,
    /// `holds` or `warn`.
    pub verdict: String,
    /// Why, in a sentence.
    pub reason: String,
}

impl Check {
    pub fn holds(&self) -> bool {
        self.verdict == "holds"
    }
}

fn check(name: &str, assumption: &str, measure: &str, value: f64, threshold: f64, reason: String) -> Check {
    let holds = value.abs() <= threshold || !value.is_finite() && threshold.is_infinite();
    Check {
        name: name.into(),
        assumption: assumption.into(),
        measure: measure.into(),
        value,
        threshold,
        verdict: if holds { "holds" } else { "warn" }.into(),
        reason,
    }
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
        let s1: f64 = dalpha_far_to_near.iter().sum();
        let s2: f64 = dalpha_far_to_near.iter().map(|d| d * d).sum();
        self.pair_products += 0.5 * (s1 * s1 - s2);
        self.pairs += 0.5 * (n * (n - 1)) as f64;
        self.pair_weighted += (n - 1) as f64 * s1;
        self.pair_weighted2 += (n - 1) as f64 * s2;
        for (k, &d) in dalpha_far_to_near.iter().enumerate() {
            let r = k as f64 / (n - 1) as f64;
            self.count += 1.0;
            self.sum_r += r;
            self.sum_r2 += r * r;
            self.sum_d += d;
            self.sum_d2 += d * d;
            self.sum_rd += r * d;
        }
    }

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
    pub x: u32,
    pub y: u32,
    pub fragments: u64,
    pub mean: f64,
}

/// Thresholds, chosen so that the paper's example holds and scenes built
/// to break an assumption warn (see the tests in `tests/assumptions.rs`).
pub const HOMOGENEITY_MAX_SPREAD: f64 = 0.3;
pub const PAIR_MAX_CORRELATION: f64 = 0.2;
pub const DEPTH_MAX_CORRELATION: f64 = 0.25;
pub const ENSEMBLE_MAX_DISTANCE: f64 = 0.05;
/// Tiles with fewer fragments are left out of the homogeneity check.
pub const MIN_TILE_FRAGMENTS: u64 = 500;

/// Homogeneity: relative spread of tile means of δα.
pub fn homogeneity(tiles: &[TileMean], sd: f64) -> Check {
    let used: Vec<&TileMean> = tiles.iter().filter(|t| t.fragments >= MIN_TILE_FRAGMENTS).collect();
    let assumption = "the δα are statistically homogeneous: ⟨δα_i⟩ ≡ δᾱ is a constant";
    let measure = "coefficient of variation of the mean δα of image tiles";
    if used.len() < 2 {
        return check(
            "homogeneity",
            assumption,
            measure,
            0.0,
            HOMOGENEITY_MAX_SPREAD,
            "fewer than two tiles hold enough hair to compare".into(),
        );
    }
    let k = used.len() as f64;
    let m = used.iter().map(|t| t.mean).sum::<f64>() / k;
    let spread = (used.iter().map(|t| (t.mean - m).powi(2)).sum::<f64>() / (k - 1.0)).sqrt() / m;
    // What sampling alone would give: sd/√n per tile.
    let sampling = (used.iter().map(|t| sd * sd / t.fragments as f64).sum::<f64>() / k).sqrt() / m;
    let (lo, hi) = used
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), t| (a.min(t.mean), b.max(t.mean)));
    let reason = format!(
        "tile means of δα spread by {:.1}% over {} tiles (sampling alone: {:.2}%), from {lo:.5} to {hi:.5}",
        100.0 * spread,
        used.len(),
        100.0 * sampling
    );
    check(
        "homogeneity",
        assumption,
        measure,
        spread,
        HOMOGENEITY_MAX_SPREAD,
        reason,
    )
}

/// Independence of δα within pixels, and against depth order.
pub fn independence(pairs: &PairAccumulator) -> (Check, Check) {
    let rho = pairs.pair_correlation();
    let a = check(
        "independence",
        "the δα are statistically independent: ⟨δα_i δα_j⟩ = ⟨δα_i⟩⟨δα_j⟩",
        "correlation of δα over pairs of hairs in one pixel",
        rho,
        PAIR_MAX_CORRELATION,
        format!(
            "hairs sharing a pixel have δα correlated by {rho:+.3} over {:.3e} pairs",
            pairs.pairs
        ),
    );
    let r = pairs.depth_correlation();
    let b = check(
        "depth order",
        "δα does not depend on a hair's place in the compositing order",
        "correlation of δα with depth rank inside a pixel",
        r,
        DEPTH_MAX_CORRELATION,
        format!("δα correlates with depth rank (nearest = 1) by {r:+.3}"),
    );
    (a, b)
}

/// Ensemble: the δα distributions of n and K·n hairs, by KS distance.
pub fn ensemble(sparse: &DalphaAccumulator, dense: &DalphaAccumulator, k: f64) -> Check {
    let d = sparse.ks_distance(dense);
    check(
        "ensemble",
        "the δα form a complete statistical ensemble: the rendered hairs are a representative sample",
        "Kolmogorov–Smirnov distance between the δα distributions of n and K·n hairs",
        d,
        ENSEMBLE_MAX_DISTANCE,
        format!(
            "δα of {} fragments against {} at density {k}: KS distance {d:.4}",
            sparse.count, dense.count
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn homogeneity_sees_a_step_in_tile_means() {
        let flat: Vec<TileMean> = (0..10)
            .map(|i| TileMean {
                x: i,
                y: 0,
                fragments: 10_000,
                mean: 0.003,
            })
            .collect();
        assert!(homogeneity(&flat, 0.001).holds());
        let step: Vec<TileMean> = (0..10)
            .map(|i| TileMean {
                x: i,
                y: 0,
                fragments: 10_000,
                mean: if i < 5 { 0.002 } else { 0.006 },
            })
            .collect();
        let c = homogeneity(&step, 0.001);
        assert!(!c.holds(), "{c:?}");
    }
}
