//! The statistics the paper reasons with: the distribution of δα over
//! visible fragments (its figure 1) and of n over pixels (its figure 2),
//! and n inside the surface against n at its silhouette.

use serde::Serialize;

/// Fine log-spaced bins for δα: 1000 per decade from 1e-8 to 1.
const DECADES: f64 = 8.0;
const PER_DECADE: f64 = 1000.0;

/// Streaming moments and a fine histogram of δα, mergeable in a fixed
/// order so that results do not depend on the thread count.
#[derive(Clone, Debug)]
pub struct DalphaAccumulator {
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

fn fine_center(b: usize) -> f64 {
    10f64.powf((b as f64 + 0.5) / PER_DECADE - DECADES)
}

impl DalphaAccumulator {
    #[inline]
    pub fn add(&mut self, dalpha: f64) {
        self.count += 1;
        self.sum += dalpha;
        self.sum2 += dalpha * dalpha;
        self.min = self.min.min(dalpha);
        self.max = self.max.max(dalpha);
        self.fine[fine_bin(dalpha)] += 1;
    }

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

    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum / self.count as f64
        }
    }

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
    pub edges: Vec<f64>,
    pub counts: Vec<u64>,
}

/// Mean, spread and histogram of δα over visible fragments.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct DalphaStats {
    pub fragments: u64,
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
    pub histogram: Histogram,
}

/// n over a set of pixels.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct CountStats {
    pub pixels: u64,
    pub mean: f64,
    pub std: f64,
    pub max: u64,
    /// 10th, 50th and 90th percentiles.
    pub p10: u64,
    pub p50: u64,
    pub p90: u64,
}

impl CountStats {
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
    pub summary: CountStats,
    pub histogram: Histogram,
}

impl HairCountStats {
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
