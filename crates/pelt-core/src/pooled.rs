//! The `pooled` estimator: the dense pelt's expected pixel, given the
//! sparse render, with the hair count pooled over a small neighbourhood.
//!
//! A render at `--density RF` holds the sparse render's hairs plus
//! (RF − 1) times as many new ones drawn from the same distribution. So a
//! pixel of the dense pelt is the sparse pixel with new hairs mixed in,
//! and its expected alpha is
//!
//! ```text
//! E[α_dense] = 1 − (1 − α_n) · E[Π_new (1 − δα)] = 1 − (1 − α_n) · E[e^(−c·λ)],
//! ```
//!
//! where λ is the pixel's true mean hair count (of which the sparse render
//! drew n, Poisson), and `c = (RF − 1)·(−ln(1 − δ̄))` the optical depth new
//! hairs add per unit of λ. The paper's estimator puts λ = n: a concave
//! function of a noisy count, biased low (Jensen), and zero where the
//! sparse render left a pixel empty. Here λ gets a Gamma prior fitted to
//! the neighbourhood (mean μ and variance v of n over a Gaussian of σ = 1
//! px: shape `μ²/(v − μ)`, rate `μ/(v − μ)`, the excess over Poisson
//! variance being the spread of λ), the pixel's own n updates it, and the
//! expectation is taken exactly under the posterior Gamma(a, b):
//! `E[e^(−cλ)] = (b / (b + c))^a`. A homogeneous neighbourhood (v ≤ μ)
//! pins λ to μ: `e^(−cμ)`. So an empty pixel inside the pelt is filled,
//! a pixel at the fringe gets what its neighbours say, and a pixel with
//! no hair within the kernel's 2-pixel reach gets nothing: no halo beyond
//! the sparse hairs by more than 2 pixels.
//!
//! Colour: depth order decides which hairs a dense pixel shows (its nearest
//! ones), which no per-pixel average of the sparse colour knows. So when
//! the render kept the `fragment` layer (each fragment standing for RF
//! hairs at its own depth, composited in the pixel's order), the pooled
//! model takes its colours from that layer: the pixel keeps its fragment
//! colour for the coverage its own fragments give, and the rest of the
//! expected coverage takes the neighbourhood's fragment-layer colour;
//! where the fragment layer's alpha exceeds the expectation, it is scaled
//! down. Without the fragment layer (a saved render of RF 1), the new hairs
//! take the neighbourhood's mean sparse colour, sharing the visible colour
//! with the pixel's own hairs in proportion to their optical depths
//! `−ln(1 − α)`, as randomly interleaved layers of fine fragments do.
//! `docs/renormalization.md` derives it and gives its measured accuracy.

/// σ of the neighbourhood's Gaussian, pixels.
pub const POOL_SIGMA: f64 = 1.0;

/// The kernel's reach, pixels: weights beyond it are zero.
pub const POOL_RADIUS: usize = 2;

/// What the sparse render gives the estimator, each `width × height`,
/// row-major.
#[derive(Clone, Copy)]
pub struct Sparse<'a> {
    /// The premultiplied hair layer.
    pub hair: &'a [[f32; 4]],
    /// The hair count n per pixel.
    pub n: &'a [f32],
    /// The mean δα per pixel.
    pub dalpha: &'a [f32],
    /// The `fragment` layer made for this factor, when the render kept it.
    pub fragment: Option<&'a [[f32; 4]]>,
}

/// Renormalizes the sparse hair layer to factor `rf` by the pooled
/// estimator.
pub fn pooled(s: Sparse<'_>, width: usize, height: usize, rf: f64) -> Vec<[f32; 4]> {
    if rf == 1.0 || s.hair.is_empty() {
        return s.hair.to_vec();
    }
    // Per pixel: weight, n, n², n·δᾱ (total δα), then the colour source's
    // α and premultiplied rgb (the fragment layer's, else the hair layer's).
    const C: usize = 8;
    let colour = s.fragment.unwrap_or(s.hair);
    let fields = |i: usize| -> [f64; C] {
        let k = s.n[i].max(0.0) as f64;
        let h = colour[i];
        [
            1.0,
            k,
            k * k,
            k * s.dalpha[i] as f64,
            h[3] as f64,
            h[0] as f64,
            h[1] as f64,
            h[2] as f64,
        ]
    };
    let sums = blur(width, height, fields);
    (0..s.hair.len())
        .map(|i| {
            let own_n = s.n[i].max(0.0) as f64;
            match s.fragment {
                Some(f) => over_fragment_layer(s.hair[i], f[i], own_n, &sums[i], rf),
                None => pixel(s.hair[i], own_n, &sums[i], rf),
            }
        })
        .collect()
}

/// The optical depth `−ln E[e^(−cλ)]` that the new hairs add, from the
/// neighbourhood's sums (`w, Σn, Σn², Σn·δᾱ`) and the pixel's own n.
fn new_optical_depth(own_n: f64, s: &[f64; 8], rf: f64) -> f64 {
    let [w, sn, sn2, sd, ..] = *s;
    if sn <= 0.0 || w <= 0.0 {
        return 0.0;
    }
    let mu = sn / w;
    let var = (sn2 / w - mu * mu).max(0.0);
    let mean_dalpha = (sd / sn).clamp(0.0, 1.0 - 1e-12);
    // Optical depth of the new hairs per unit of the true count λ.
    let c = (rf - 1.0) * -(-mean_dalpha).ln_1p();
    let excess = var - mu;
    if excess <= 1e-9 * mu {
        c * mu
    } else {
        let (a, b) = (mu * mu / excess + own_n, mu / excess + 1.0);
        a * (c / b).ln_1p()
    }
}

/// One pixel over the fragment layer: the expected alpha, the fragment
/// layer's own colour for what its coverage gives, the neighbourhood's
/// fragment-layer colour for the rest.
fn over_fragment_layer(h: [f32; 4], f: [f32; 4], own_n: f64, s: &[f64; 8], rf: f64) -> [f32; 4] {
    let tau_new = new_optical_depth(own_n, s, rf);
    let alpha_n = (h[3] as f64).clamp(0.0, 1.0);
    if tau_new.is_nan() || tau_new <= 0.0 || alpha_n >= 1.0 {
        return f;
    }
    let alpha = 1.0 - (1.0 - alpha_n) * (-tau_new).exp();
    let have = (f[3] as f64).clamp(0.0, 1.0);
    let [_, _, _, _, sa, sr, sg, sb] = *s;
    if alpha <= have {
        let k = if have > 0.0 { alpha / have } else { 0.0 };
        return [
            (f[0] as f64 * k) as f32,
            (f[1] as f64 * k) as f32,
            (f[2] as f64 * k) as f32,
            alpha as f32,
        ];
    }
    let extra = alpha - have;
    let nb = if sa > 0.0 {
        [sr / sa, sg / sa, sb / sa]
    } else {
        [0.0; 3]
    };
    let col = |k: usize| (f[k] as f64 + extra * nb[k]) as f32;
    [col(0), col(1), col(2), alpha as f32]
}

/// One pixel without a fragment layer, from its own values and its
/// neighbourhood's sums.
fn pixel(h: [f32; 4], own_n: f64, s: &[f64; 8], rf: f64) -> [f32; 4] {
    let [_, _, _, _, sa, sr, sg, sb] = *s;
    let alpha_n = (h[3] as f64).clamp(0.0, 1.0);
    let tau_new = new_optical_depth(own_n, s, rf);
    if alpha_n >= 1.0 || tau_new.is_nan() || tau_new <= 0.0 {
        return h;
    }
    let keep_new = (-tau_new).exp();
    let alpha = 1.0 - (1.0 - alpha_n) * keep_new;
    let tau_own = -(-alpha_n).ln_1p();
    let share_own = tau_own / (tau_own + tau_new);
    let own = if alpha_n > 0.0 {
        [h[0] as f64 / alpha_n, h[1] as f64 / alpha_n, h[2] as f64 / alpha_n]
    } else {
        [0.0; 3]
    };
    let nb = if sa > 0.0 { [sr / sa, sg / sa, sb / sa] } else { own };
    let col = |k: usize| (alpha * (share_own * own[k] + (1.0 - share_own) * nb[k])) as f32;
    [col(0), col(1), col(2), alpha as f32]
}

/// Gaussian-weighted sums of `fields` over each pixel's neighbourhood
/// (separable, truncated at [`POOL_RADIUS`]; pixels outside the image do
/// not count, so the weight sum falls at the borders).
fn blur<const C: usize>(width: usize, height: usize, fields: impl Fn(usize) -> [f64; C]) -> Vec<[f64; C]> {
    let r = POOL_RADIUS as isize;
    let kernel: Vec<f64> = (-r..=r)
        .map(|d| (-(d * d) as f64 / (2.0 * POOL_SIGMA * POOL_SIGMA)).exp())
        .collect();
    let rows = blur_axis(width, height, (1, 0), &kernel, fields);
    blur_axis(width, height, (0, 1), &kernel, |i| rows[i])
}

/// One pass of the separable blur, along `(dx, dy)`.
fn blur_axis<const C: usize>(
    width: usize,
    height: usize,
    (dx, dy): (isize, isize),
    kernel: &[f64],
    get: impl Fn(usize) -> [f64; C],
) -> Vec<[f64; C]> {
    let r = (kernel.len() / 2) as isize;
    let mut out = vec![[0.0; C]; width * height];
    for y in 0..height as isize {
        for x in 0..width as isize {
            let mut acc = [0.0; C];
            for (k, w) in kernel.iter().enumerate() {
                let d = k as isize - r;
                let (xx, yy) = (x + d * dx, y + d * dy);
                if xx < 0 || yy < 0 || xx >= width as isize || yy >= height as isize {
                    continue;
                }
                let f = get(yy as usize * width + xx as usize);
                for c in 0..C {
                    acc[c] += w * f[c];
                }
            }
            out[y as usize * width + x as usize] = acc;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sparse<'a>(hair: &'a [[f32; 4]], n: &'a [f32], dalpha: &'a [f32]) -> Sparse<'a> {
        Sparse {
            hair,
            n,
            dalpha,
            fragment: None,
        }
    }

    #[test]
    fn factor_one_changes_nothing_and_empty_regions_stay_empty() {
        let hair = vec![[0.1, 0.05, 0.02, 0.2]; 25];
        let n = vec![3.0; 25];
        let d = vec![0.07; 25];
        assert_eq!(pooled(sparse(&hair, &n, &d), 5, 5, 1.0), hair);
        // No hair anywhere: nothing to add.
        let empty = vec![[0.0; 4]; 36];
        assert_eq!(pooled(sparse(&empty, &[0.0; 36], &[0.0; 36]), 6, 6, 15.0), empty);
    }

    #[test]
    fn a_homogeneous_pixel_gets_the_poisson_expectation() {
        // Every pixel: n = 4 hairs of δα = 0.01, alpha 1 − 0.99⁴, grey 0.5.
        let (k, d, rf) = (4.0f64, 0.01f64, 15.0);
        let a = 1.0 - (1.0 - d).powf(k);
        let hair = vec![[(0.5 * a) as f32, (0.5 * a) as f32, (0.5 * a) as f32, a as f32]; 49];
        let out = pooled(sparse(&hair, &[k as f32; 49], &[d as f32; 49]), 7, 7, rf);
        // Zero variance: λ = μ = 4, new optical depth (RF − 1)·4·(−ln 0.99).
        let want = 1.0 - (1.0 - a) * ((rf - 1.0) * k * (1.0 - d).ln()).exp();
        let centre = out[24];
        assert!((centre[3] as f64 - want).abs() < 1e-6, "{} vs {want}", centre[3]);
        // The colour stays grey 0.5, premultiplied.
        assert!((centre[0] as f64 - 0.5 * want).abs() < 1e-6);
    }

    #[test]
    fn an_empty_pixel_among_hairy_ones_is_filled_and_far_pixels_are_not() {
        // A 9×9 image: hair (n = 5, δα = 0.02) everywhere in columns 0..5
        // but at (2, 4), nothing in columns 5..9.
        let (w, h) = (9, 9);
        let mut hair = vec![[0.0f32; 4]; w * h];
        let mut n = vec![0.0f32; w * h];
        let mut d = vec![0.0f32; w * h];
        let a = 1.0 - 0.98f32.powi(5);
        for y in 0..h {
            for x in 0..5 {
                if (x, y) != (2, 4) {
                    hair[y * w + x] = [0.3 * a, 0.2 * a, 0.1 * a, a];
                    n[y * w + x] = 5.0;
                    d[y * w + x] = 0.02;
                }
            }
        }
        let out = pooled(sparse(&hair, &n, &d), w, h, 10.0);
        let hole = out[4 * w + 2];
        assert!(hole[3] > 0.5, "the hole is filled: {hole:?}");
        // Its colour is its neighbours' (0.3, 0.2, 0.1), premultiplied.
        assert!((hole[0] / hole[3] - 0.3).abs() < 1e-5 && (hole[2] / hole[3] - 0.1).abs() < 1e-5);
        // Beyond the kernel's reach of the last hairy column (x = 4), nothing.
        for y in 0..h {
            for x in 7..w {
                assert_eq!(out[y * w + x], [0.0; 4], "({x}, {y})");
            }
        }
        // Alpha never exceeds 1 and never falls below the sparse alpha.
        for (o, s) in out.iter().zip(&hair) {
            assert!(o[3] <= 1.0 && o[3] >= s[3] - 1e-6);
        }
    }

    #[test]
    fn heterogeneous_neighbourhoods_lean_on_the_pixels_own_count() {
        // Gamma–Poisson posterior: with a spread of λ around the pixel, a
        // pixel that drew many hairs expects more new ones than one that
        // drew few, and both lie between "λ = own n" and "λ = μ".
        let s = |own: f64| {
            // Neighbourhood: mean 4, variance 12 (excess 8 over Poisson).
            let w = 1.0;
            let (mu, var) = (4.0, 12.0);
            let sums = [w, mu, var + mu * mu, mu * 0.01, 0.3, 0.1, 0.1, 0.1];
            let a_own = 1.0 - 0.99f64.powf(own);
            pixel([0.0, 0.0, 0.0, a_own as f32], own, &sums, 10.0)[3] as f64
        };
        let (few, many) = (s(1.0), s(9.0));
        assert!(many > few);
        let at = |lambda: f64, own: f64| 1.0 - 0.99f64.powf(own) * 0.99f64.powf(9.0 * lambda);
        assert!(few > at(1.0, 1.0) && few < at(4.0, 1.0), "{few}");
    }
}
