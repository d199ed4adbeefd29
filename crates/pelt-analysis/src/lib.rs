//! The analysis of pelt renders: everything that measures a render rather
//! than making it. It depends on `pelt-core`, never the other way round.
//!
//! | module | what it answers |
//! | --- | --- |
//! | [`stats`] | the distributions of δα and n, inside the surface and at its silhouette |
//! | [`fits`] | Gaussian, Poisson and log-normal fits with KS and χ² |
//! | [`assumptions`] | the paper's three assumptions, each a [`assumptions::Check`] |
//! | [`compare`] | a render against a reference: RMSE, luminance per mask, SSIM |
//! | [`paper`] | the paper's own figures, to hold pelt's beside |
//!
//! [`RenderStats::of`] turns a finished [`pelt_core::Render`] into the
//! statistics that `pelt render --stats` writes.

#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod assumptions;
pub mod compare;
pub mod fits;
pub mod paper;
pub mod stats;

use pelt_core::compensation::CompensationStats;
use pelt_core::hide::Hiding;
use pelt_core::measure::TileMean;
use pelt_core::renormalize::Model;
use pelt_core::Render;
use serde::{Deserialize, Serialize};

use assumptions::{homogeneity, independence, particle_homogeneity, Check};
use fits::{fit_gaussian, fit_lognormal, fit_poisson, Fits};
use stats::{DalphaStats, HairCountStats, RegionStats};

/// What a field of stats written before it existed reads as.
fn one() -> f64 {
    1.0
}

/// Everything a render measured, summarized: the statistics JSON.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RenderStats {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Hairs rendered.
    pub hairs: u64,
    /// Particles rendered.
    #[serde(default)]
    pub particles: u64,
    /// The density they were rendered at.
    pub density: f64,
    /// The renormalization factor asked for.
    pub renormalization_factor: f64,
    /// The estimator of T asked for.
    pub renormalization_model: Model,
    /// What each hair's brightness variation was scaled by: √(1/RF) when
    /// renormalizing with `render.renormalization_contrast`, else 1.
    #[serde(default = "one")]
    pub variation_contrast: f64,
    /// How fragments were ordered.
    pub hiding: Hiding,
    /// Geometric compensation, when one replaced image renormalization.
    pub compensation: Option<CompensationStats>,
    /// δα over all visible hair fragments (the paper's figure 1).
    pub dalpha: DalphaStats,
    /// δα over all visible particle fragments, when there are particles:
    /// a disc's coverage is distributed unlike a ribbon's.
    #[serde(default)]
    pub particle_dalpha: Option<DalphaStats>,
    /// n over pixels with n > 0 (the paper's figure 2).
    pub n: HairCountStats,
    /// n inside the surface and at its silhouette.
    pub regions: RegionStats,
    /// Fits of the δα and n distributions.
    pub fits: Fits,
    /// The paper's assumptions, checked: homogeneity, independence, depth
    /// order, and (when a denser render was made to compare) ensemble.
    pub assumptions: Vec<Check>,
    /// Mean δα of each tile, for the homogeneity check and its map.
    pub tiles: Vec<TileMean>,
}

/// Statistics that deserialized but do not hold together.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum StatsError {
    /// A histogram without exactly one more edge than bins.
    HistogramShape {
        /// Which histogram.
        key: &'static str,
        /// Its edges.
        edges: usize,
        /// Its bins.
        bins: usize,
    },
    /// A histogram whose edges are not finite and increasing.
    HistogramEdges {
        /// Which histogram.
        key: &'static str,
    },
}

impl std::fmt::Display for StatsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StatsError::HistogramShape { key, edges, bins } => write!(
                f,
                "{key}: {edges} edges for {bins} bins: expected one more edge than bins, and at least one bin"
            ),
            StatsError::HistogramEdges { key } => write!(f, "{key}.edges: expected finite, increasing numbers"),
        }
    }
}

impl std::error::Error for StatsError {}

/// Bins of the δα histogram (the paper's figure 1).
pub const DALPHA_BINS: usize = 100;

impl RenderStats {
    /// Checks what serde cannot: that each histogram has one more edge
    /// than bins (and at least one bin), with finite, increasing edges.
    /// `pelt stats` reads files it did not write, so it checks before it
    /// draws.
    pub fn validate(&self) -> Result<(), StatsError> {
        let particle = self
            .particle_dalpha
            .as_ref()
            .map(|p| ("particle_dalpha.histogram", &p.histogram));
        for (key, h) in [
            ("dalpha.histogram", &self.dalpha.histogram),
            ("n.histogram", &self.n.histogram),
        ]
        .into_iter()
        .chain(particle)
        {
            if h.counts.is_empty() || h.edges.len() != h.counts.len() + 1 {
                return Err(StatsError::HistogramShape {
                    key,
                    edges: h.edges.len(),
                    bins: h.counts.len(),
                });
            }
            if h.edges.iter().any(|e| !e.is_finite()) || h.edges.windows(2).any(|w| w[1] <= w[0]) {
                return Err(StatsError::HistogramEdges { key });
            }
        }
        Ok(())
    }

    /// Visible fragments of hair and particles together.
    pub fn fragments(&self) -> u64 {
        self.dalpha.fragments + self.particle_dalpha.as_ref().map_or(0, |p| p.fragments)
    }

    /// The statistics of a finished render.
    pub fn of(render: &Render) -> RenderStats {
        let m = &render.measurements;
        let layers = &render.layers;
        let dalpha = &m.dalpha;
        let surface_alpha: Vec<f32> = layers.surface.iter().map(|p| p[3]).collect();
        let histogram = dalpha.histogram(DALPHA_BINS);
        let n = HairCountStats::of(&layers.hair_n);
        let fits = Fits {
            dalpha_gaussian: fit_gaussian(&histogram, dalpha.mean(), dalpha.std()),
            n_poisson: fit_poisson(&n.histogram, n.summary.mean),
            n_lognormal: fit_lognormal(&n.histogram),
        };
        let (indep, depth_order) = independence(&m.pairs);
        let mut assumptions = vec![homogeneity(&m.tiles, dalpha.std()), indep, depth_order];
        if m.particles > 0 {
            assumptions.push(particle_homogeneity(&m.particle_tiles, m.particle_dalpha.std()));
        }
        RenderStats {
            width: layers.width,
            height: layers.height,
            hairs: m.hairs,
            particles: m.particles,
            density: m.density,
            renormalization_factor: m.renormalization_factor,
            renormalization_model: m.renormalization_model,
            variation_contrast: m.variation_contrast,
            hiding: m.hiding,
            compensation: m.compensation.clone(),
            dalpha: DalphaStats::of(dalpha, histogram),
            particle_dalpha: (m.particles > 0)
                .then(|| DalphaStats::of(&m.particle_dalpha, m.particle_dalpha.histogram(DALPHA_BINS))),
            n,
            regions: RegionStats::of(
                &layers.hair_n,
                &surface_alpha,
                layers.width as usize,
                layers.height as usize,
            ),
            fits,
            assumptions,
            tiles: m.tiles.clone(),
        }
    }
}
