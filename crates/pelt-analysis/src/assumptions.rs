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

use pelt_core::measure::{DalphaAccumulator, PairAccumulator, TileMean};

pelt_core::named_enum! {
    /// The paper's assumptions (its section 3), as pelt checks them.
    pub enum Assumption: "assumption" {
        /// ⟨δα⟩ is the same everywhere.
        Homogeneity = "homogeneity",
        /// δα of hairs sharing a pixel are independent.
        Independence = "independence",
        /// δα does not depend on the compositing order.
        DepthOrder = "depth order",
        /// The rendered hairs are a representative sample.
        Ensemble = "ensemble",
        /// Particles' ⟨δα⟩ is the same everywhere.
        ParticleHomogeneity = "particle homogeneity",
        /// The rendered particles are a representative sample.
        ParticleEnsemble = "particle ensemble",
    }
}

impl Assumption {
    /// The assumption as the paper states it.
    pub fn statement(self) -> &'static str {
        match self {
            Assumption::Homogeneity => "the δα are statistically homogeneous: ⟨δα_i⟩ ≡ δᾱ is a constant",
            Assumption::Independence => "the δα are statistically independent: ⟨δα_i δα_j⟩ = ⟨δα_i⟩⟨δα_j⟩",
            Assumption::DepthOrder => "δα does not depend on a hair's place in the compositing order",
            Assumption::Ensemble => {
                "the δα form a complete statistical ensemble: the rendered hairs are a representative sample"
            }
            Assumption::ParticleHomogeneity => "the particles' δα are statistically homogeneous",
            Assumption::ParticleEnsemble => "the rendered particles are a representative sample",
        }
    }

    /// What is measured to test it.
    pub fn measure(self) -> &'static str {
        match self {
            Assumption::Homogeneity => "coefficient of variation of the mean δα of image tiles",
            Assumption::Independence => "correlation of δα over pairs of hairs in one pixel",
            Assumption::DepthOrder => "correlation of δα with depth rank inside a pixel",
            Assumption::Ensemble => "Kolmogorov–Smirnov distance between the δα distributions of n and K·n hairs",
            Assumption::ParticleHomogeneity => "coefficient of variation of the mean particle δα of image tiles",
            Assumption::ParticleEnsemble => {
                "Kolmogorov–Smirnov distance between the particle δα distributions of n and K·n particles"
            }
        }
    }

    /// The largest |value| for which it holds.
    pub fn threshold(self) -> f64 {
        match self {
            Assumption::Homogeneity | Assumption::ParticleHomogeneity => HOMOGENEITY_MAX_SPREAD,
            Assumption::Independence => PAIR_MAX_CORRELATION,
            Assumption::DepthOrder => DEPTH_MAX_CORRELATION,
            Assumption::Ensemble | Assumption::ParticleEnsemble => ENSEMBLE_MAX_DISTANCE,
        }
    }
}

pelt_core::named_enum! {
    /// What a check concluded.
    pub enum Verdict: "verdict" {
        /// The measure is within its threshold.
        Holds = "holds",
        /// It is not: the renormalization may be off here.
        Warn = "warn",
    }
}

/// One assumption, tested. Serialized with the assumption's name,
/// statement and measure written out, so the JSON reads on its own.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(into = "CheckRepr", from = "CheckRepr")]
pub struct Check {
    /// Which assumption.
    pub assumption: Assumption,
    /// The measure's value.
    pub value: f64,
    /// The largest |value| for which it holds.
    pub threshold: f64,
    /// Holds or warn.
    pub verdict: Verdict,
    /// Why, in a sentence.
    pub reason: String,
}

/// [`Check`] as the statistics JSON spells it.
#[derive(Clone, Serialize, Deserialize)]
struct CheckRepr {
    name: Assumption,
    assumption: String,
    measure: String,
    value: f64,
    threshold: f64,
    verdict: Verdict,
    reason: String,
}

impl From<Check> for CheckRepr {
    fn from(c: Check) -> Self {
        CheckRepr {
            name: c.assumption,
            assumption: c.assumption.statement().into(),
            measure: c.assumption.measure().into(),
            value: c.value,
            threshold: c.threshold,
            verdict: c.verdict,
            reason: c.reason,
        }
    }
}

impl From<CheckRepr> for Check {
    fn from(r: CheckRepr) -> Self {
        Check {
            assumption: r.name,
            value: r.value,
            threshold: r.threshold,
            verdict: r.verdict,
            reason: r.reason,
        }
    }
}

impl Check {
    /// Whether the assumption holds.
    pub fn holds(&self) -> bool {
        self.verdict == Verdict::Holds
    }
}

fn check(assumption: Assumption, value: f64, reason: String) -> Check {
    let threshold = assumption.threshold();
    let holds = value.abs() <= threshold || !value.is_finite() && threshold.is_infinite();
    Check {
        assumption,
        value,
        threshold,
        verdict: if holds { Verdict::Holds } else { Verdict::Warn },
        reason,
    }
}

// Thresholds, chosen so that the paper's example holds and scenes built
// to break an assumption warn (see the tests in `tests/assumptions.rs`).
/// Homogeneity: the largest coefficient of variation of tile means.
pub const HOMOGENEITY_MAX_SPREAD: f64 = 0.3;
/// Independence: the largest |intraclass correlation| of same-pixel δα.
pub const PAIR_MAX_CORRELATION: f64 = 0.2;
/// Depth order: the largest |correlation| of δα with depth rank.
pub const DEPTH_MAX_CORRELATION: f64 = 0.25;
/// Ensemble: the largest KS distance between densities 1 and K.
pub const ENSEMBLE_MAX_DISTANCE: f64 = 0.05;
/// Tiles with fewer fragments are left out of the homogeneity check.
pub const MIN_TILE_FRAGMENTS: u64 = 500;

/// Homogeneity: relative spread of tile means of δα.
pub fn homogeneity(tiles: &[TileMean], sd: f64) -> Check {
    homogeneity_of(Assumption::Homogeneity, "hair", tiles, sd)
}

/// [`homogeneity`] of the particles' δα.
pub fn particle_homogeneity(tiles: &[TileMean], sd: f64) -> Check {
    homogeneity_of(Assumption::ParticleHomogeneity, "particles", tiles, sd)
}

fn homogeneity_of(which: Assumption, what: &str, tiles: &[TileMean], sd: f64) -> Check {
    let used: Vec<&TileMean> = tiles.iter().filter(|t| t.fragments >= MIN_TILE_FRAGMENTS).collect();
    if used.len() < 2 {
        return check(
            which,
            0.0,
            format!("fewer than two tiles hold enough {what} to compare"),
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
    check(which, spread, reason)
}

/// Independence of δα within pixels, and against depth order.
pub fn independence(pairs: &PairAccumulator) -> (Check, Check) {
    let rho = pairs.pair_correlation();
    let a = check(
        Assumption::Independence,
        rho,
        format!(
            "hairs sharing a pixel have δα correlated by {rho:+.3} over {:.3e} pairs",
            pairs.pairs()
        ),
    );
    let r = pairs.depth_correlation();
    let b = check(
        Assumption::DepthOrder,
        r,
        format!("δα correlates with depth rank (nearest = 1) by {r:+.3}"),
    );
    (a, b)
}

/// Ensemble: the δα distributions of n and K·n hairs, by KS distance.
pub fn ensemble(sparse: &DalphaAccumulator, dense: &DalphaAccumulator, k: f64) -> Check {
    ensemble_of(Assumption::Ensemble, sparse, dense, k)
}

/// [`ensemble`] for the particles' δα.
pub fn particle_ensemble(sparse: &DalphaAccumulator, dense: &DalphaAccumulator, k: f64) -> Check {
    ensemble_of(Assumption::ParticleEnsemble, sparse, dense, k)
}

fn ensemble_of(which: Assumption, sparse: &DalphaAccumulator, dense: &DalphaAccumulator, k: f64) -> Check {
    let d = sparse.ks_distance(dense);
    check(
        which,
        d,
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
