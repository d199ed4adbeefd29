//! The `pooled` estimator: the dense pelt's expected pixel, estimated
//! without bias from each pixel's own fragments, then spread over a small
//! neighbourhood so that pixels the sparse render left empty are filled.
//!
//! A render at `--density RF` holds the sparse render's hairs plus
//! (RF − 1)× as many new ones drawn from the same distribution. Model the
//! hairs of a pixel as a Poisson process of mean count λ, with δα, depth
//! and colour drawn from the pixel's distribution. The sparse render drew
//! n of them. The expected dense pixel is then a fixed function of λ and
//! that distribution, and two things make naive estimates of it low:
//!
//! - **Jensen.** Plugging n (or a neighbourhood mean of n) in for λ, as
//!   `paper`, `repeat` and `fragment` do, evaluates a concave function at a
//!   noisy count: `E[1 − (1 − δ)^(RF·n)] < 1 − (1 − δ)^(RF·λ)`. A sparse
//!   render of 2–4 hairs a pixel loses 2–9 % of the dense pelt's light.
//! - **Smoothing.** Averaging n over a wide neighbourhood first removes the
//!   noise but not the bias: λ itself varies from pixel to pixel (partings,
//!   clumps, silhouettes), and the same concavity then overestimates.
//!
//! Both are avoided by an estimator that is unbiased for each pixel: with
//! `E[Π (1 − x_j)] = exp(−λ·E[x])` for a Poisson sample, each sparse
//! fragment standing in with coverage `RF·δα` gives a pixel whose
//! expectation is the dense pixel's, colour and depth order included
//! ([`crate::hide::StandIn::Expected`], made at render time). Without that
//! layer (a saved render of RF 1), the pixel's n and the neighbourhood's
//! mean δα give its alpha the same way: `1 − (1 − α_n)(1 − t)^n`, with
//! `t = (RF − 1)·δ̄/(1 − δ̄)`, whose expectation over n is
//! `1 − exp(−RF·λ·δ̄)`, the dense pixel's; its colour is the pixel's own.
//!
//! Where RF·δα > 1 a stand-in is held at full coverage, and the rest, its
//! excess, is an optical depth passed on to the neighbours
//! ([`pass_on_excess`]).
//!
//! An unbiased estimate is noisy, and zero wherever the sparse render drew
//! no hair. So what each pixel adds to its sparse self, Δ = estimate −
//! sparse, is spread over its neighbours (a Gaussian of σ =
//! [`POOL_SIGMA`], reach [`POOL_RADIUS`] pixels) in proportion to the room
//! `1 − α_n` each has left. The spreading conserves Δ's sum exactly, so the
//! image stays unbiased; a pixel with no hair within the reach gets
//! nothing (no halo). `docs/renormalization.md` derives it and gives its
//! measured accuracy.

use std::borrow::Cow;

/// σ of the Gaussian that spreads each pixel's added coverage, pixels.
/// Small: a wide kernel moves coverage across silhouettes (measured on the
/// randomized family, σ = 1 biases the edges by −1 %, σ = 0.5 by −0.2 %).
pub const POOL_SIGMA: f64 = 0.5;

/// The kernel's reach, pixels: weights beyond it are zero.
pub const POOL_RADIUS: usize = 2;

/// σ of the neighbourhood over which the mean δα is taken when there is
/// no render-time layer, pixels.
pub const DALPHA_SIGMA: f64 = 1.0;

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
    /// The render-time layer for this factor (each fragment standing in
    /// as [`crate::hide::StandIn::Expected`]), when the render kept it.
    pub expected: Option<&'a [[f32; 4]]>,
    /// That layer's excess per pixel ([`crate::hide::StandIn::excess`]).
    pub excess: Option<&'a [f32]>,
}

/// Renormalizes the sparse hair layer to factor `rf` by the pooled
/// estimator.
pub fn pooled(s: Sparse<'_>, width: usize, height: usize, rf: f64) -> Vec<[f32; 4]> {
    if rf == 1.0 || s.hair.is_empty() {
        return s.hair.to_vec();
    }
    // Each pixel's estimate of its dense self and its excess: the
    // render-time layer's, or made here from the channels.
    let (estimate, excess): (Cow<[[f32; 4]]>, Cow<[f32]>) = match s.expected {
        Some(e) => (
            Cow::Borrowed(e),
            Cow::Borrowed(s.excess.filter(|x| x.len() == e.len()).unwrap_or(&[])),
        ),
        None => {
            let (e, x) = from_channels(s, width, height, rf);
            (Cow::Owned(e), Cow::Owned(x))
        }
    };
    let filled = spread(s.hair, &estimate, width, height);
    pass_on_excess(filled, &estimate, &excess, width, height)
}

/// Each pixel's unbiased estimate of its dense self from n, δᾱ and the
/// hair layer alone: the alpha of Poisson-placed hairs, the pixel's colour;
/// and its excess, n·max(RF·δ̄ − 1, 0).
fn from_channels(s: Sparse<'_>, width: usize, height: usize, rf: f64) -> (Vec<[f32; 4]>, Vec<f32>) {
    let sums = blur(width, height, DALPHA_SIGMA, |i| {
        let k = s.n[i].max(0.0) as f64;
        [k, k * s.dalpha[i] as f64]
    });
    (0..s.hair.len())
        .map(|i| {
            let h = s.hair[i].map(f64::from);
            let n = s.n[i].max(0.0) as f64;
            let [sn, sd] = sums[i];
            if n <= 0.0 || sn <= 0.0 || h[3].is_nan() || h[3] <= 0.0 || h[3] >= 1.0 {
                return (s.hair[i], 0.0);
            }
            let mean = (sd / sn).clamp(0.0, 1.0 - 1e-12);
            // Per sparse hair, what new hairs add: E[(1 − δα)(1 − t)] = 1 − RF·δ̄.
            let t = (rf - 1.0) * mean / (1.0 - mean);
            let keep = if t >= 1.0 { 0.0 } else { (n * (-t).ln_1p()).exp() };
            let alpha = 1.0 - (1.0 - h[3]) * keep;
            let k = alpha / h[3];
            (
                [h[0] * k, h[1] * k, h[2] * k, alpha].map(|v| v as f32),
                (n * (rf * mean - 1.0).max(0.0)) as f32,
            )
        })
        .unzip()
}

/// Where a stand-in's coverage RF·δα exceeded 1, the pixel showed only 1 of
/// it; the dense pelt has the rest nearby. So each pixel's excess ε (an
/// optical depth) goes to its neighbours, itself excluded (it is opaque),
/// by the same Gaussian: a pixel receiving ε̃ keeps `e^(−ε̃)` of what showed
/// through it, and the coverage it gains takes the givers' colours. Under
/// Poisson placement this restores `E[T] = exp(−λ·RF·δ̄)`, which an opaque
/// stand-in alone leaves too light where the dense pelt saturates.
fn pass_on_excess(
    mut px: Vec<[f32; 4]>,
    estimate: &[[f32; 4]],
    excess: &[f32],
    width: usize,
    height: usize,
) -> Vec<[f32; 4]> {
    if excess.iter().all(|&e| e <= 0.0) {
        return px;
    }
    // ε and ε times the giver's un-premultiplied colour.
    let received = scatter(
        width,
        height,
        |_| 1.0,
        true,
        |q| {
            let (e, a) = (excess[q] as f64, (estimate[q][3] as f64).max(1e-12));
            let colour = |c: usize| e * estimate[q][c] as f64 / a;
            [e, colour(0), colour(1), colour(2)]
        },
    );
    for (out, &[eps, r, g, b]) in px.iter_mut().zip(&received) {
        if eps <= 1e-12 || out[3] >= 1.0 {
            continue;
        }
        let alpha = out[3] as f64;
        let gained = (1.0 - alpha) * -(-eps).exp_m1();
        *out = [
            (out[0] as f64 + gained * r / eps).max(0.0) as f32,
            (out[1] as f64 + gained * g / eps).max(0.0) as f32,
            (out[2] as f64 + gained * b / eps).max(0.0) as f32,
            (alpha + gained).min(1.0) as f32,
        ];
    }
    px
}

/// The sparse layer plus each pixel's added part `estimate − hair`, shared
/// out among its neighbours in proportion to their room `1 − α_n`
/// ([`scatter`]), so nothing is created or lost. Alpha is held at 1.
fn spread(hair: &[[f32; 4]], estimate: &[[f32; 4]], width: usize, height: usize) -> Vec<[f32; 4]> {
    let room = |i: usize| (1.0 - hair[i][3] as f64).clamp(0.0, 1.0);
    let added = scatter(width, height, room, false, |q| {
        [0, 1, 2, 3].map(|c| estimate[q][c] as f64 - hair[q][c] as f64)
    });
    (0..hair.len())
        .map(|p| {
            let h = hair[p].map(f64::from);
            let mut add = added[p];
            if h[3] + add[3] > 1.0 && add[3] > 0.0 {
                let k = (1.0 - h[3]) / add[3];
                add = add.map(|v| v * k);
            }
            if add == [0.0; 4] {
                return hair[p];
            }
            [
                (h[0] + add[0]).max(0.0) as f32,
                (h[1] + add[1]).max(0.0) as f32,
                (h[2] + add[2]).max(0.0) as f32,
                (h[3] + add[3]).clamp(0.0, 1.0) as f32,
            ]
        })
        .collect()
}

/// What each pixel p receives when every pixel q shares out `give(q)`
/// among its neighbours in proportion to `w_pq · room(p)` (w the Gaussian
/// of [`POOL_SIGMA`], reach [`POOL_RADIUS`]), q itself left out when
/// `skip_self`. Each giver's shares sum to 1, so what is given is neither
/// created nor lost.
fn scatter<const C: usize>(
    width: usize,
    height: usize,
    room: impl Fn(usize) -> f64,
    skip_self: bool,
    give: impl Fn(usize) -> [f64; C],
) -> Vec<[f64; C]> {
    // The Gaussian's weight at the centre is 1.
    let own_room = |q: usize| if skip_self { room(q) } else { 0.0 };
    // Σ_p w_pq room(p): the room around each giver q.
    let around = blur(width, height, POOL_SIGMA, |i| [room(i)]);
    let per_room = |q: usize| {
        let r = around[q][0] - own_room(q);
        if r <= 0.0 {
            [0.0; C]
        } else {
            give(q).map(|v| v / r)
        }
    };
    let sums = blur(width, height, POOL_SIGMA, per_room);
    (0..width * height)
        .map(|p| {
            let mut s = sums[p];
            if skip_self {
                // The blur counted p's own gift, at weight 1.
                let own = per_room(p);
                for c in 0..C {
                    s[c] -= own[c];
                }
            }
            let g = room(p);
            s.map(|v| v * g)
        })
        .collect()
}

/// Gaussian-weighted sums of `fields` over each pixel's neighbourhood, σ
/// `sigma` (separable, truncated at [`POOL_RADIUS`]; pixels outside the
/// image do not count, so the weight sum falls at the borders).
fn blur<const C: usize>(width: usize, height: usize, sigma: f64, fields: impl Fn(usize) -> [f64; C]) -> Vec<[f64; C]> {
    let r = POOL_RADIUS as isize;
    let kernel: Vec<f64> = (-r..=r)
        .map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp())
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
    use crate::hide::{composite_extrapolated, composite_pixel, Fragment, Hiding, StandIn};
    use crate::rng::Rng;

    fn sparse<'a>(hair: &'a [[f32; 4]], n: &'a [f32], dalpha: &'a [f32]) -> Sparse<'a> {
        Sparse {
            hair,
            n,
            dalpha,
            expected: None,
            excess: None,
        }
    }

    /// A Poisson draw of mean `lambda` (Knuth's product of uniforms).
    fn poisson(rng: &mut Rng, lambda: f64) -> usize {
        let (limit, mut k, mut p) = ((-lambda).exp(), 0, 1.0);
        loop {
            p *= rng.uniform();
            if p <= limit {
                return k;
            }
            k += 1;
        }
    }

    fn mean_alpha(px: &[[f32; 4]]) -> f64 {
        px.iter().map(|p| p[3] as f64).sum::<f64>() / px.len() as f64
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
    fn poisson_placed_hairs_get_the_dense_pixels_expected_alpha() {
        // Every pixel draws n ~ Poisson(λ) hairs of δα = d. The dense pelt
        // draws k ~ Poisson(RF·λ), and E[(1 − d)^k] = exp(−RF·λ·d), so its
        // expected alpha is 1 − exp(−RF·λ·d).
        let (w, h, lambda, d, rf) = (256, 256, 3.0, 0.02f64, 10.0);
        let mut rng = Rng::keyed(7, 0);
        let mut hair = vec![[0.0f32; 4]; w * h];
        let mut n = vec![0.0f32; w * h];
        for i in 0..w * h {
            let k = poisson(&mut rng, lambda);
            let a = 1.0 - (1.0 - d).powi(k as i32);
            hair[i] = [(0.5 * a) as f32, (0.5 * a) as f32, (0.5 * a) as f32, a as f32];
            n[i] = k as f32;
        }
        let out = pooled(sparse(&hair, &n, &vec![d as f32; w * h]), w, h, rf);
        let want = 1.0 - (-rf * lambda * d).exp();
        let got = mean_alpha(&out);
        // 65,536 pixels: the mean's standard error is about 8e-4.
        assert!((got - want).abs() < 3e-3, "{got} vs {want}");
        // The plug-in λ = n (the `paper` and `repeat` models' assumption)
        // is 0.029 lower: E[1 − (1 − d)^(RF·n)] = 1 − exp(−λ(1 − (1 − d)^RF)).
        let plug_in = 1.0 - (-lambda * (1.0 - (1.0 - d).powf(rf))).exp();
        assert!(want - plug_in > 0.02);
        // Colour stays grey 0.5 wherever there is hair.
        for p in out.iter().filter(|p| p[3] > 0.0) {
            assert!((p[0] / p[3] - 0.5).abs() < 1e-5);
        }
    }

    #[test]
    fn the_expected_layer_gives_the_dense_pixels_depth_ordered_colour() {
        // Fragments of δα = d at depths z ~ U(0, 1), of grey colour z (the
        // nearest darkest), n ~ Poisson(λ) a pixel. The dense pixel, with
        // k = RF·λ·d: E[α] = 1 − e^(−k), and the nearest dominate its
        // colour: E[i] = ∫ k z e^(−k z) dz = (1 − e^(−k)(1 + k)) / k.
        let (w, h, lambda, d, rf) = (256, 256, 2.0, 0.03, 15.0);
        let mut rng = Rng::keyed(11, 0);
        let (mut hair, mut expected, mut copies) = (vec![], vec![], vec![]);
        let mut n = vec![];
        let px =
            |p: crate::composite::HairPixel| [p.color.x as f32, p.color.y as f32, p.color.z as f32, p.alpha as f32];
        for _ in 0..w * h {
            let k = poisson(&mut rng, lambda);
            let mut frags: Vec<Fragment> = (0..k)
                .map(|j| {
                    let z = rng.uniform() as f32;
                    Fragment {
                        hair: j as u32,
                        depth: z,
                        dalpha: d as f32,
                        color: [z; 3],
                    }
                })
                .collect();
            hair.push(px(composite_pixel(&mut frags, Hiding::Depth)));
            expected.push(px(composite_extrapolated(&frags, rf, StandIn::Expected).0));
            copies.push(px(composite_extrapolated(&frags, rf, StandIn::Copies).0));
            n.push(k as f32);
        }
        let dalpha = vec![d as f32; w * h];
        let mut s = sparse(&hair, &n, &dalpha);
        s.expected = Some(&expected);
        let out = pooled(s, w, h, rf);
        let k = rf * lambda * d;
        let (want_a, want_i) = (1.0 - (-k).exp(), (1.0 - (-k).exp() * (1.0 + k)) / k);
        let mean_i = |v: &[[f32; 4]]| v.iter().map(|p| p[0] as f64).sum::<f64>() / v.len() as f64;
        let (got_a, got_i) = (mean_alpha(&out), mean_i(&out));
        assert!((got_a - want_a).abs() < 3e-3, "alpha {got_a} vs {want_a}");
        assert!((got_i - want_i).abs() < 2e-3, "colour {got_i} vs {want_i}");
        // RF copies of each fragment at its own depth (the `fragment`
        // model) fall short of both.
        assert!(want_a - mean_alpha(&copies) > 0.02);
        assert!(want_i - mean_i(&copies) > 0.01);
    }

    #[test]
    fn stand_ins_beyond_full_coverage_pass_their_excess_on() {
        // Hairs so wide that RF·δα = 1.5: each stand-in shows 1, and the
        // 0.5 beyond it goes to the neighbours. Poisson-placed (λ = 0.5 a
        // pixel), the dense pelt's expected alpha is 1 − exp(−RF·λ·δα).
        let (w, h, lambda, d, rf) = (256, 256, 0.5, 0.1f64, 15.0);
        let mut rng = Rng::keyed(5, 0);
        let (mut hair, mut expected, mut excess, mut n) = (vec![], vec![], vec![], vec![]);
        for _ in 0..w * h {
            let k = poisson(&mut rng, lambda);
            let mut frags: Vec<Fragment> = (0..k)
                .map(|j| Fragment {
                    hair: j as u32,
                    depth: rng.uniform() as f32,
                    dalpha: d as f32,
                    color: [0.4, 0.3, 0.2],
                })
                .collect();
            let p = composite_pixel(&mut frags, Hiding::Depth);
            let (e, x) = composite_extrapolated(&frags, rf, StandIn::Expected);
            hair.push([p.color.x as f32, p.color.y as f32, p.color.z as f32, p.alpha as f32]);
            expected.push([e.color.x as f32, e.color.y as f32, e.color.z as f32, e.alpha as f32]);
            excess.push(x as f32);
            n.push(k as f32);
        }
        let dalpha = vec![d as f32; w * h];
        let mut s = sparse(&hair, &n, &dalpha);
        s.expected = Some(&expected);
        let want = 1.0 - (-rf * lambda * d).exp();
        let without = mean_alpha(&pooled(s, w, h, rf));
        s.excess = Some(&excess);
        let out = pooled(s, w, h, rf);
        let with = mean_alpha(&out);
        // Opaque stand-ins alone fall 0.1 short; with the excess passed
        // on, within 0.02.
        assert!(want - without > 0.08, "{without} vs {want}");
        assert!((with - want).abs() < 0.02, "{with} vs {want}");
        // The colour is the hairs' own, premultiplied.
        for p in out.iter().filter(|p| p[3] > 1e-3) {
            assert!((p[0] / p[3] - 0.4).abs() < 1e-4 && (p[2] / p[3] - 0.2).abs() < 1e-4);
        }
        // The same from n and δᾱ alone.
        let from_counts = mean_alpha(&pooled(sparse(&hair, &n, &dalpha), w, h, rf));
        eprintln!(
            "want {want:.4}: opaque stand-ins {without:.4}, with the excess {with:.4}, from n and δᾱ {from_counts:.4}"
        );
        assert!((from_counts - want).abs() < 0.02, "{from_counts} vs {want}");
    }

    #[test]
    fn an_empty_pixel_among_hairy_ones_is_filled_and_far_pixels_are_not() {
        // A 9×9 image: hair (n = 5, δα = 0.02) everywhere in columns 0..5
        // but at (2, 4), nothing in columns 5..9: a hard silhouette.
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
        assert!(hole[3] > 0.1, "the hole is filled: {hole:?}");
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
    fn spreading_conserves_what_the_pixels_add() {
        // Random sparse pixels; the spread image adds exactly the sum of
        // the per-pixel estimates' additions, wherever alpha stays below 1.
        let (w, h) = (40, 30);
        let mut rng = Rng::keyed(3, 0);
        let mut hair = vec![[0.0f32; 4]; w * h];
        let mut est = vec![[0.0f32; 4]; w * h];
        for i in 0..w * h {
            if rng.uniform() < 0.4 {
                let a = 0.3 * rng.uniform();
                let c = rng.uniform();
                hair[i] = [(c * a) as f32, (0.5 * a) as f32, 0.0, a as f32];
                let e = a + (1.0 - a) * 0.3 * rng.uniform();
                est[i] = [c * e, 0.5 * e, 0.0, e].map(|v| v as f32);
            }
        }
        let out = spread(&hair, &est, w, h);
        for c in [0, 1, 3] {
            let added: f64 = out.iter().zip(&hair).map(|(o, s)| o[c] as f64 - s[c] as f64).sum();
            let want: f64 = est.iter().zip(&hair).map(|(e, s)| e[c] as f64 - s[c] as f64).sum();
            assert!(
                (added - want).abs() < 1e-4 * want.abs().max(1.0),
                "channel {c}: {added} vs {want}"
            );
        }
    }
}
