//! The statistics the paper reasons with: the distribution of δα over
//! visible fragments (its figure 1) and of n over pixels (its figure 2),
//! and n inside the surface against n at its silhouette.

use pelt_core::measure::{DalphaAccumulator, Histogram};
use serde::Serialize;

/// Mean, spread and histogram of δα over visible fragments.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct DalphaStats {
    /// Visible fragments.
    pub fragments: u64,
    /// Mean δα.
    pub mean: f64,
    /// Its standard deviation.
    pub std: f64,
    /// Smallest δα.
    pub min: f64,
    /// Largest δα.
    pub max: f64,
    /// Figure 1's histogram.
    pub histogram: Histogram,
}

impl DalphaStats {
    /// The summary of an accumulated sample and its histogram.
    pub fn of(a: &DalphaAccumulator, histogram: Histogram) -> DalphaStats {
        DalphaStats {
            fragments: a.count,
            mean: a.mean(),
            std: a.std(),
            min: if a.count > 0 { a.quantile(0.0) } else { 0.0 },
            max: a.quantile(1.0),
            histogram,
        }
    }
}

/// n over a set of pixels.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct CountStats {
    /// Pixels counted.
    pub pixels: u64,
    /// Mean n.
    pub mean: f64,
    /// Its standard deviation.
    pub std: f64,
    /// Largest n.
    pub max: u64,
    /// 10th, 50th and 90th percentiles.
    pub p10: u64,
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
}

impl CountStats {
    /// The summary of `values`.
    pub fn of(values: impl IntoIterator<Item = u64>) -> CountStats {
        let mut v: Vec<u64> = values.into_iter().collect();
        v.sort_unstable();
        let k = v.len() as u64;
        if k == 0 {
            return CountStats {
                pixels: 0,
                mean: 0.0,
                std: 0.0,
                max: 0,
                p10: 0,
                p50: 0,
                p90: 0,
            };
        }
        let mean = v.iter().sum::<u64>() as f64 / k as f64;
        let var = v.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / (k.max(2) - 1) as f64;
        let q = |p: f64| v[((p * k as f64).ceil() as usize).clamp(1, v.len()) - 1];
        CountStats {
            pixels: k,
            mean,
            std: var.sqrt(),
            max: *v.last().unwrap(),
            p10: q(0.1),
            p50: q(0.5),
            p90: q(0.9),
        }
    }
}

/// Hair count statistics over pixels with n > 0, with histogram.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct HairCountStats {
    #[serde(flatten)]
    /// Moments and percentiles.
    pub summary: CountStats,
    /// Figure 2's histogram.
    pub histogram: Histogram,
}

impl HairCountStats {
    /// n over the pixels where n > 0.
    pub fn of(n: &[f32]) -> HairCountStats {
        let values: Vec<u64> = n.iter().filter(|&&x| x > 0.0).map(|&x| x as u64).collect();
        let summary = CountStats::of(values.iter().copied());
        let width = (summary.max as f64 / 100.0).ceil().max(1.0) as u64;
        let bins = (summary.max / width + 1) as usize;
        let mut counts = vec![0u64; bins];
        for &x in &values {
            counts[(x / width) as usize] += 1;
        }
        let edges = (0..=bins).map(|i| (i as u64 * width) as f64).collect();
        HairCountStats {
            summary,
            histogram: Histogram { edges, counts },
        }
    }
}

/// Pixels inside the opaque surface and at its silhouette.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionMasks {
    /// Fully covered by the surface and away from its silhouette.
    pub interior: Vec<bool>,
    /// On the silhouette itself: partly covered, or covered beside empty.
    pub silhouette: Vec<bool>,
    /// Within `radius` pixels of the silhouette (pixels partly covered).
    pub edge: Vec<bool>,
}

/// Masks from the surface alpha. The silhouette is where 0 < α < 1, or a
/// fully covered pixel touches an empty one.
pub fn region_masks(surface_alpha: &[f32], width: usize, height: usize, radius: usize) -> RegionMasks {
    let at = |x: usize, y: usize| surface_alpha[y * width + x];
    let mut silhouette = vec![false; width * height];
    for y in 0..height {
        for x in 0..width {
            let a = at(x, y);
            let mut s = a > 0.0 && a < 1.0;
            if a >= 1.0 {
                let nb = [(x.wrapping_sub(1), y), (x + 1, y), (x, y.wrapping_sub(1)), (x, y + 1)];
                s |= nb.iter().any(|&(u, v)| u < width && v < height && at(u, v) <= 0.0);
            }
            silhouette[y * width + x] = s;
        }
    }
    let mut edge = vec![false; width * height];
    for y in 0..height {
        for x in 0..width {
            if silhouette[y * width + x] {
                for v in y.saturating_sub(radius)..(y + radius + 1).min(height) {
                    for u in x.saturating_sub(radius)..(x + radius + 1).min(width) {
                        edge[v * width + u] = true;
                    }
                }
            }
        }
    }
    let interior = (0..width * height)
        .map(|i| surface_alpha[i] >= 1.0 && !edge[i])
        .collect();
    RegionMasks {
        interior,
        silhouette,
        edge,
    }
}

/// n inside the surface and at its edges: the paper's 30–70 and 200–470.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct RegionStats {
    /// Pixels fully on the surface, away from its silhouette, with n > 0.
    pub interior: CountStats,
    /// Pixels within a few pixels of the silhouette, with n > 0.
    pub edge: CountStats,
    /// Pixels on the silhouette itself, with n > 0: the paper's edge pixels,
    /// where the surface is seen edge-on.
    pub silhouette: CountStats,
    /// The distance in pixels that defines `edge`.
    pub edge_radius: usize,
}

impl RegionStats {
    /// n per region, from the surface's alpha.
    pub fn of(n: &[f32], surface_alpha: &[f32], width: usize, height: usize) -> RegionStats {
        let edge_radius = 2;
        let masks = region_masks(surface_alpha, width, height, edge_radius);
        let pick = |mask: &[bool]| CountStats::of((0..n.len()).filter(|&i| mask[i] && n[i] > 0.0).map(|i| n[i] as u64));
        RegionStats {
            interior: pick(&masks.interior),
            edge: pick(&masks.edge),
            silhouette: pick(&masks.silhouette),
            edge_radius,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn count_stats_percentiles() {
        let s = CountStats::of(1..=10);
        assert_eq!((s.p10, s.p50, s.p90, s.max), (1, 5, 9, 10));
        assert!((s.mean - 5.5).abs() < 1e-12);
    }

    #[test]
    fn masks_split_a_square() {
        // A 10x10 image with a fully covered 6x6 square in its middle.
        let (w, h) = (10, 10);
        let alpha: Vec<f32> = (0..100)
            .map(|i| {
                if (2..8).contains(&(i % 10)) && (2..8).contains(&(i / 10)) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let m = region_masks(&alpha, w, h, 1);
        // Silhouette ring is x or y in {2, 7}; the edge band reaches 1 further.
        assert!(m.edge[2 * 10 + 2] && m.edge[10 + 1] && !m.edge[0]);
        assert!(m.interior[4 * 10 + 4] && m.interior[5 * 10 + 5]);
        assert!(!m.interior[3 * 10 + 3]);
        assert_eq!(m.interior.iter().filter(|&&b| b).count(), 4);
    }
}
