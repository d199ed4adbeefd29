//! Discrete distributions for choosing a triangle or cell by area.

/// A cumulative distribution over items with non-negative weights.
#[derive(Clone, Debug)]
pub struct Cdf {
    cumulative: Vec<f64>,
}

impl Cdf {
    /// The CDF of non-negative `weights`.
    pub fn new(weights: impl IntoIterator<Item = f64>) -> Self {
        let mut sum = 0.0;
        let cumulative = weights
            .into_iter()
            .map(|w| {
                sum += w.max(0.0);
                sum
            })
            .collect();
        Cdf { cumulative }
    }

    /// Sum of the weights.
    pub fn total(&self) -> f64 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    /// Number of weights.
    pub fn len(&self) -> usize {
        self.cumulative.len()
    }

    /// Whether there are no weights.
    pub fn is_empty(&self) -> bool {
        self.cumulative.is_empty()
    }

    /// The item that `u ∈ [0, 1)` falls in, and `u` re-stretched to [0, 1)
    /// within that item, so the caller can reuse it as a fresh uniform.
    pub fn sample(&self, u: f64) -> (usize, f64) {
        let total = self.total();
        let x = u * total;
        let i = self
            .cumulative
            .partition_point(|&c| c <= x)
            .min(self.cumulative.len() - 1);
        let lo = if i == 0 { 0.0 } else { self.cumulative[i - 1] };
        let w = self.cumulative[i] - lo;
        let r = if w > 0.0 {
            ((x - lo) / w).clamp(0.0, 1.0 - f64::EPSILON)
        } else {
            0.5
        };
        (i, r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_follows_the_weights() {
        let cdf = Cdf::new([1.0, 0.0, 3.0]);
        let mut counts = [0usize; 3];
        let n = 40_000;
        for k in 0..n {
            let (i, r) = cdf.sample((k as f64 + 0.5) / n as f64);
            assert!((0.0..1.0).contains(&r));
            counts[i] += 1;
        }
        assert_eq!(counts[1], 0);
        assert_eq!(counts[0], n / 4);
        assert_eq!(counts[2], 3 * n / 4);
    }
}
