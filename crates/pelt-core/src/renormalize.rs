//! Renormalization: extrapolating n rendered hairs to m = n·RF.
//!
//! Two estimators of the transfer function T, which multiplies the hair
//! layer's colour and alpha (eq. 3):
//!
//! - [`Model::Paper`]: with δᾱ the pixel's mean δα and
//!   ⟨α_k⟩ = 1 − (1 − δᾱ)^k (eq. 5), T = ⟨α_m⟩ / ⟨α_n⟩ (eq. 8).
//! - [`Model::Repeat`]: T = (1 − (1 − α_n)^RF) / α_n, from the pixel's own
//!   alpha: what eq. 6's assertion gives exactly when δα repeats along with
//!   δi. It needs neither diagnostic channel and keeps α ≤ 1 by itself.
//! - [`Model::Fragment`]: no single T. Each kept fragment stands for RF
//!   hairs at its own depth, δα → 1 − (1 − δα)^RF, and the fragments are
//!   composited again in the pixel's order. This keeps what depth order
//!   does to colour (the nearest hairs dominate a dense pixel), which a
//!   per-pixel T cannot. It needs the fragments, so it runs at render time
//!   and is stored as its own layer.
//!
//! - [`Model::Pooled`]: no single T either. Each pixel's fragments give an
//!   unbiased estimate of the dense pixel for Poisson-placed hairs (each
//!   standing in with coverage RF·δα, at render time), and what each adds
//!   is spread over a 2-px neighbourhood, conserving its sum
//!   ([`crate::pooled`]). It fills pixels the sparse render left empty.
//!
//! `docs/renormalization.md` derives them.

crate::named_enum! {
    /// Which estimator of T to use.
    pub enum Model: "renormalization model", default Pooled {
        /// Eqs. 5 and 8, from n and δᾱ.
        Paper = "paper",
        /// From the pixel's alpha: (1 − (1 − α_n)^RF) / α_n.
        Repeat = "repeat",
        /// Per fragment, at render time: δα → 1 − (1 − δα)^RF in depth order.
        Fragment = "fragment",
        /// The dense pelt's expected pixel, estimated without bias per
        /// pixel and spread over the neighbourhood ([`crate::pooled`]).
        Pooled = "pooled",
    }
}

/// The repeat model's T = (1 − (1 − α)^RF) / α, in log1p/expm1 form.
pub fn transfer_repeat(alpha: f64, renormalization_factor: f64) -> f64 {
    if alpha <= 0.0 || renormalization_factor == 1.0 {
        return if alpha <= 0.0 { renormalization_factor } else { 1.0 };
    }
    if alpha >= 1.0 {
        return 1.0;
    }
    -(renormalization_factor * (-alpha).ln_1p()).exp_m1() / alpha
}

/// `1 − (1 − δᾱ)^k`, computed as `−expm1(k · log1p(−δᾱ))` so that it keeps
/// its precision for δᾱ ≪ 1, where the naive power rounds to nothing.
pub fn mean_alpha(dalpha_mean: f64, k: f64) -> f64 {
    if dalpha_mean >= 1.0 {
        return if k > 0.0 { 1.0 } else { 0.0 };
    }
    -(k * (-dalpha_mean).ln_1p()).exp_m1()
}

/// The transfer function T = ⟨α_m⟩/⟨α_n⟩ with m = n·RF (eq. 8).
///
/// T → RF as δᾱ → 0 (each hair adds independently) and T → 1 as the pixel
/// saturates; RF = 1 gives exactly 1.
pub fn transfer(dalpha_mean: f64, n: f64, renormalization_factor: f64) -> f64 {
    if n <= 0.0 || renormalization_factor == 1.0 {
        return 1.0;
    }
    if dalpha_mean <= 0.0 {
        return renormalization_factor;
    }
    if dalpha_mean >= 1.0 {
        return 1.0;
    }
    let l = (-dalpha_mean).ln_1p(); // < 0
    let (an, am) = ((n * l).exp_m1(), (n * renormalization_factor * l).exp_m1());
    if an == 0.0 {
        return renormalization_factor;
    }
    am / an
}

/// Renormalizes one premultiplied hair pixel. Alpha is kept ≤ 1 by lowering
/// the gain where T·α would exceed it, and colour takes the same gain, so
/// the hair's un-premultiplied colour never changes.
pub fn renormalize_pixel(
    rgba: [f32; 4],
    n: f32,
    dalpha_mean: f32,
    renormalization_factor: f64,
    model: Model,
) -> [f32; 4] {
    if n <= 0.0 || renormalization_factor == 1.0 {
        return rgba;
    }
    let t = match model {
        Model::Paper => transfer(dalpha_mean as f64, n as f64, renormalization_factor),
        Model::Repeat => transfer_repeat(rgba[3] as f64, renormalization_factor),
        // Per-fragment renormalization has no per-pixel form; `Layers`
        // holds its render-time layer instead. The pooled model needs the
        // neighbourhood: `Layers` runs it on the whole image.
        Model::Fragment | Model::Pooled => return rgba,
    };
    let a = rgba[3] as f64;
    let gain = if a * t > 1.0 { 1.0 / a } else { t };
    [
        (rgba[0] as f64 * gain) as f32,
        (rgba[1] as f64 * gain) as f32,
        (rgba[2] as f64 * gain) as f32,
        (a * gain).min(1.0) as f32,
    ]
}

/// Premultiplied `top` over `bottom`.
#[inline]
pub fn over(top: [f32; 4], bottom: [f32; 4]) -> [f32; 4] {
    let k = 1.0 - top[3];
    [
        top[0] + k * bottom[0],
        top[1] + k * bottom[1],
        top[2] + k * bottom[2],
        top[3] + k * bottom[3],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transfer_tends_to_rf_for_thin_hair() {
        for rf in [0.5, 2.0, 15.0, 50.0] {
            let t = transfer(1e-12, 30.0, rf);
            assert!((t - rf).abs() / rf < 1e-9, "{t} vs {rf}");
            // The naive form would give 0/0 here.
            let t = transfer(1e-17, 30.0, rf);
            assert!((t - rf).abs() / rf < 1e-9, "{t} vs {rf}");
        }
    }

    #[test]
    fn transfer_tends_to_one_when_saturated() {
        assert_eq!(transfer(1.0, 10.0, 15.0), 1.0);
        let t = transfer(0.5, 200.0, 15.0);
        assert!((t - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rf_one_is_the_identity() {
        assert_eq!(transfer(0.0027, 23.0, 1.0), 1.0);
        let px = [0.1, 0.2, 0.3, 0.4];
        assert_eq!(renormalize_pixel(px, 23.0, 0.0027, 1.0, Model::Paper), px);
        assert_eq!(renormalize_pixel(px, 23.0, 0.0027, 1.0, Model::Repeat), px);
    }

    #[test]
    fn transfer_matches_the_closed_form() {
        let (d, n, rf) = (0.0027f64, 23.0f64, 15.0f64);
        let expect = (1.0 - (1.0 - d).powf(n * rf)) / (1.0 - (1.0 - d).powf(n));
        assert!((transfer(d, n, rf) - expect).abs() < 1e-9);
        assert!((mean_alpha(d, n) - (1.0 - (1.0 - d).powf(n))).abs() < 1e-15);
    }

    #[test]
    fn repeat_model_is_exact_for_repeated_hairs() {
        // A pixel of n identical hairs, repeated RF times, is exactly the
        // recurrence run n·RF times: α_m = 1 − (1 − δα)^(n·RF).
        use crate::composite::composite;
        use glam::DVec3;
        let (da, n, rf) = (0.01, 20usize, 7usize);
        let few = composite((0..n).map(|_| (da, DVec3::splat(0.5))));
        let many = composite((0..n * rf).map(|_| (da, DVec3::splat(0.5))));
        let t = transfer_repeat(few.alpha, rf as f64);
        assert!((few.alpha * t - many.alpha).abs() < 1e-12);
        assert!((few.color.x * t - many.color.x).abs() < 1e-12);
        // And its limits.
        assert!((transfer_repeat(1e-15, 15.0) - 15.0).abs() < 1e-9);
        assert_eq!(transfer_repeat(1.0, 15.0), 1.0);
        assert_eq!(transfer_repeat(0.3, 1.0), 1.0);
        assert!(transfer_repeat(0.999, 50.0) * 0.999 <= 1.0);
    }

    #[test]
    fn alpha_stays_at_most_one_and_colour_follows() {
        let px = [0.3, 0.15, 0.06, 0.6];
        let out = renormalize_pixel(px, 300.0, 0.003, 15.0, Model::Paper);
        assert_eq!(out[3], 1.0);
        // Un-premultiplied colour is unchanged.
        assert!((out[0] / out[3] - px[0] / px[3]).abs() < 1e-6);
        assert!((out[1] / out[3] - px[1] / px[3]).abs() < 1e-6);
    }
}
