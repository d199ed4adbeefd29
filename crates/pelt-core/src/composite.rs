//! Compositing: the paper's equations, one pixel at a time.
//!
//! ```text
//! i_n = i_{n-1} (1 − δα_n) + δi_n δα_n
//! α_n = α_{n-1} (1 − δα_n) + δα_n
//! ```
//!
//! `i` is premultiplied: it accumulates δi·δα. The recurrence runs in f64;
//! the layers store f32.

use glam::DVec3;

/// A pixel's hair layer after compositing, with the paper's diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HairPixel {
    /// Premultiplied colour i_n.
    pub color: DVec3,
    /// Hair alpha α_n.
    pub alpha: f64,
    /// Number of hairs composited, n.
    pub n: u32,
    /// Sum of their δα, so that δᾱ = `dalpha_sum / n`.
    pub dalpha_sum: f64,
}

impl HairPixel {
    /// Adds one hair of coverage `dalpha` and radiance `di`.
    #[inline]
    pub fn add(&mut self, dalpha: f64, di: DVec3) {
        self.color = self.color * (1.0 - dalpha) + di * dalpha;
        self.alpha = self.alpha * (1.0 - dalpha) + dalpha;
        self.n += 1;
        self.dalpha_sum += dalpha;
    }

    /// Mean δα of the hairs in this pixel, δᾱ (0 when there are none).
    pub fn mean_dalpha(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.dalpha_sum / self.n as f64
        }
    }
}

/// Composites hairs in the order given.
pub fn composite(hairs: impl IntoIterator<Item = (f64, DVec3)>) -> HairPixel {
    let mut p = HairPixel::default();
    for (dalpha, di) in hairs {
        p.add(dalpha, di);
    }
    p
}

/// Eqs. 1–2, the explicit solution: `i_n = Σ δi_i δα_i Π_{l>i} (1 − δα_l)`.
/// Quadratic in n; for checking [`composite`].
pub fn explicit_sums(hairs: &[(f64, DVec3)]) -> (DVec3, f64) {
    let mut color = DVec3::ZERO;
    let mut alpha = 0.0;
    for (i, &(da, di)) in hairs.iter().enumerate() {
        let through: f64 = hairs[i + 1..].iter().map(|&(d, _)| 1.0 - d).product();
        color += di * da * through;
        alpha += da * through;
    }
    (color, alpha)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn recurrence_equals_explicit_sums() {
        let mut rng = Rng::keyed(11, 0);
        for trial in 0..200 {
            let n = 1 + trial % 60;
            let hairs: Vec<(f64, DVec3)> = (0..n)
                .map(|_| {
                    (
                        rng.uniform().powi(3),
                        DVec3::new(rng.uniform(), rng.uniform(), 2.0 * rng.uniform()),
                    )
                })
                .collect();
            let p = composite(hairs.iter().copied());
            let (c, a) = explicit_sums(&hairs);
            assert!((p.alpha - a).abs() < 1e-12, "{} vs {a}", p.alpha);
            assert!((p.color - c).abs().max_element() < 1e-12);
            assert_eq!(p.n as usize, n);
        }
    }

    #[test]
    fn mean_alpha_matches_eq5() {
        // ⟨α_n⟩ = 1 − (1 − δᾱ)^n for independent δα of mean δᾱ.
        let mut rng = Rng::keyed(5, 5);
        let (n, trials) = (40, 40_000);
        let mean_da = 0.03;
        let mut sum = 0.0;
        for _ in 0..trials {
            // Uniform on [0, 2δᾱ]: mean δᾱ, far from Gaussian on purpose.
            let p = composite((0..n).map(|_| (2.0 * mean_da * rng.uniform(), DVec3::ONE)));
            sum += p.alpha;
        }
        let measured = sum / trials as f64;
        let eq5 = 1.0 - (1.0f64 - mean_da).powi(n);
        assert!((measured - eq5).abs() < 1.5e-3, "{measured} vs {eq5}");
    }

    #[test]
    fn an_opaque_hair_resolves() {
        // δα = 1: the limit the paper says the equations handle.
        let p = composite([(0.3, DVec3::ONE), (1.0, DVec3::new(0.2, 0.4, 0.6))]);
        assert_eq!(p.alpha, 1.0);
        assert_eq!(p.color, DVec3::new(0.2, 0.4, 0.6));
    }
}
