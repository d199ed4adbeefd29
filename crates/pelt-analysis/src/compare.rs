//! Comparing two renders: how well a renormalized render stands in for a
//! brute-force dense one.
//!
//! Pixel by pixel, the extra hairs of a dense render are different hairs,
//! so per-pixel errors stay large whatever the estimator. The paper's
//! argument is statistical; the errors that test it are those of means over
//! regions, and of images blurred by a few pixels. Both are measured here,
//! for the final image and for the (renormalized) hair layer, over the whole
//! image and over the interior and edge masks of [`crate::stats`].

use serde::Serialize;

use pelt_core::Layers;

use crate::stats::region_masks;

/// Why two renders cannot be compared.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CompareError {
    /// The images differ in size.
    Size {
        /// The test's (width, height).
        test: (u32, u32),
        /// The reference's.
        reference: (u32, u32),
    },
}

impl std::fmt::Display for CompareError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CompareError::Size { test, reference } => write!(
                f,
                "the images differ in size: {}x{} against {}x{}",
                test.0, test.1, reference.0, reference.1
            ),
        }
    }
}

impl std::error::Error for CompareError {}

/// Rec. 709 luminance of linear RGB.
#[inline]
pub fn luminance(p: [f32; 4]) -> f64 {
    0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64
}

/// A separable Gaussian blur of each channel, clamped at the borders.
pub fn gaussian_blur(pixels: &[[f32; 4]], width: usize, height: usize, sigma: f64) -> Vec<[f32; 4]> {
    if sigma <= 0.0 {
        return pixels.to_vec();
    }
    // Three σ, but never wider than the image: past its border the clamped
    // kernel only repeats edge pixels, and a huge σ would cost its width.
    let r = (3.0 * sigma).ceil().min(width.max(height) as f64) as isize;
    let kernel: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let norm: f64 = kernel.iter().sum();
    let pass = |src: &[[f64; 4]], horizontal: bool| -> Vec<[f64; 4]> {
        let mut out = vec![[0.0; 4]; src.len()];
        for y in 0..height {
            for x in 0..width {
                let mut acc = [0.0; 4];
                for (k, w) in kernel.iter().enumerate() {
                    let d = k as isize - r;
                    let (sx, sy) = if horizontal {
                        ((x as isize + d).clamp(0, width as isize - 1) as usize, y)
                    } else {
                        (x, (y as isize + d).clamp(0, height as isize - 1) as usize)
                    };
                    let p = src[sy * width + sx];
                    for c in 0..4 {
                        acc[c] += w * p[c];
                    }
                }
                out[y * width + x] = acc.map(|v| v / norm);
            }
        }
        out
    };
    let wide: Vec<[f64; 4]> = pixels.iter().map(|p| p.map(|c| c as f64)).collect();
    pass(&pass(&wide, true), false)
        .into_iter()
        .map(|p| p.map(|c| c as f32))
        .collect()
}

/// Mean SSIM of two luminance images (Wang et al. 2004): 11×11 Gaussian
/// window of σ 1.5, constants for a dynamic range of 1 (luminance clamped
/// to [0, 1], as displayed).
pub fn ssim(a: &[f64], b: &[f64], width: usize, height: usize) -> f64 {
    let clamp = |v: &[f64]| -> Vec<[f32; 4]> { v.iter().map(|&x| [x.clamp(0.0, 1.0) as f32, 0.0, 0.0, 0.0]).collect() };
    let (ca, cb) = (clamp(a), clamp(b));
    // Local moments through the same Gaussian blur: E[a], E[b], E[a²], E[b²], E[ab].
    let prods: Vec<[f32; 4]> = ca
        .iter()
        .zip(&cb)
        .map(|(p, q)| {
            let (x, y) = (p[0], q[0]);
            [x * x, y * y, x * y, 0.0]
        })
        .collect();
    let ab: Vec<[f32; 4]> = ca.iter().zip(&cb).map(|(p, q)| [p[0], q[0], 0.0, 0.0]).collect();
    let mu = gaussian_blur(&ab, width, height, 1.5);
    let m2 = gaussian_blur(&prods, width, height, 1.5);
    let (c1, c2) = (0.01f64.powi(2), 0.03f64.powi(2));
    let mut sum = 0.0;
    for i in 0..width * height {
        let (ma, mb) = (mu[i][0] as f64, mu[i][1] as f64);
        let va = (m2[i][0] as f64 - ma * ma).max(0.0);
        let vb = (m2[i][1] as f64 - mb * mb).max(0.0);
        let cov = m2[i][2] as f64 - ma * mb;
        sum += ((2.0 * ma * mb + c1) * (2.0 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
    }
    sum / (width * height) as f64
}

/// Relative errors of mean luminance, `(test − reference) / reference`.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct LuminanceErrors {
    /// Over the whole image.
    pub all: Option<f64>,
    /// Over interior pixels.
    pub interior: Option<f64>,
    /// Over edge pixels.
    pub edge: Option<f64>,
}

/// Errors of one layer, at one blur.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Errors {
    /// Root mean square error of R, G, B and A.
    pub rmse: [f64; 4],
    /// Mean absolute error of alpha.
    pub alpha_mae: f64,
    /// Relative error of mean luminance, per mask.
    pub relative_luminance: LuminanceErrors,
}

/// A layer compared as it is and after the blur.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct LayerComparison {
    /// Pixel by pixel.
    pub sharp: Errors,
    /// After the Gaussian blur.
    pub blurred: Errors,
}

/// Everything `pelt compare` reports.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Comparison {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// σ of the Gaussian blur, pixels.
    pub blur_sigma: f64,
    /// Pixels in each mask of the reference's surface layer.
    pub interior_pixels: usize,
    /// Pixels in the edge mask.
    pub edge_pixels: usize,
    /// The final images.
    pub image: LayerComparison,
    /// The hair layers, each renormalized as its file was composed.
    pub hair: LayerComparison,
    /// Mean SSIM of the final images' luminance.
    pub ssim: f64,
}

fn errors(test: &[[f32; 4]], reference: &[[f32; 4]], interior: &[bool], edge: &[bool]) -> Errors {
    let n = test.len() as f64;
    let mut sq = [0.0f64; 4];
    let mut alpha = 0.0;
    let (mut lt, mut lr) = ([0.0f64; 3], [0.0f64; 3]);
    for i in 0..test.len() {
        let (p, q) = (test[i], reference[i]);
        for c in 0..4 {
            sq[c] += (p[c] as f64 - q[c] as f64).powi(2);
        }
        alpha += (p[3] as f64 - q[3] as f64).abs();
        let (a, b) = (luminance(p), luminance(q));
        for (k, inside) in [true, interior[i], edge[i]].into_iter().enumerate() {
            if inside {
                lt[k] += a;
                lr[k] += b;
            }
        }
    }
    // No relative error over an empty mask, or against a black reference:
    // `None`, which the JSON writes as null and people read as n/a.
    let rel = |k: usize| (lr[k] != 0.0).then(|| (lt[k] - lr[k]) / lr[k]);
    Errors {
        rmse: sq.map(|s| (s / n).sqrt()),
        alpha_mae: alpha / n,
        relative_luminance: LuminanceErrors {
            all: rel(0),
            interior: rel(1),
            edge: rel(2),
        },
    }
}

/// Compares `test` against `reference` (same size), with blur σ `sigma`.
pub fn compare(test: &Layers, reference: &Layers, sigma: f64) -> Result<Comparison, CompareError> {
    if (test.width, test.height) != (reference.width, reference.height) {
        return Err(CompareError::Size {
            test: (test.width, test.height),
            reference: (reference.width, reference.height),
        });
    }
    let (w, h) = (reference.width as usize, reference.height as usize);
    let alpha: Vec<f32> = reference.surface.iter().map(|p| p[3]).collect();
    let masks = region_masks(&alpha, w, h, 2);
    let layer = |a: &[[f32; 4]], b: &[[f32; 4]]| {
        let sharp = errors(a, b, &masks.interior, &masks.edge);
        let blurred = errors(
            &gaussian_blur(a, w, h, sigma),
            &gaussian_blur(b, w, h, sigma),
            &masks.interior,
            &masks.edge,
        );
        LayerComparison { sharp, blurred }
    };
    let lum = |l: &Layers| l.beauty.iter().map(|&p| luminance(p)).collect::<Vec<f64>>();
    Ok(Comparison {
        width: reference.width,
        height: reference.height,
        blur_sigma: sigma,
        interior_pixels: masks.interior.iter().filter(|&&b| b).count(),
        edge_pixels: masks.edge.iter().filter(|&&b| b).count(),
        image: layer(&test.beauty, &reference.beauty),
        hair: layer(&test.renormalized_hair(), &reference.renormalized_hair()),
        ssim: ssim(&lum(test), &lum(reference), w, h),
    })
}

/// Luminance of `test − reference` per pixel, after the blur.
pub fn luminance_difference(test: &Layers, reference: &Layers, sigma: f64) -> Vec<f64> {
    let (w, h) = (reference.width as usize, reference.height as usize);
    let a = gaussian_blur(&test.beauty, w, h, sigma);
    let b = gaussian_blur(&reference.beauty, w, h, sigma);
    a.iter().zip(&b).map(|(&p, &q)| luminance(p) - luminance(q)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use pelt_core::renormalize::Model;

    fn flat(w: u32, h: u32, v: f32) -> Layers {
        let n = (w * h) as usize;
        let mut l = Layers {
            width: w,
            height: h,
            hair: vec![[v, v, v, 0.5]; n],
            hair_n: vec![10.0; n],
            hair_dalpha: vec![0.01; n],
            surface: vec![[0.1, 0.1, 0.1, 1.0]; n],
            z: vec![1.0; n],
            background: [0.0; 4],
            renormalization_factor: 1.0,
            renormalization_model: Model::Paper,
            beauty: vec![],
            fragment: None,
        };
        l.compose(1.0, Model::Paper).unwrap();
        l
    }

    #[test]
    fn blur_keeps_the_mean_and_a_constant() {
        // A point far from the borders keeps its total; its peak spreads
        // to 1/(2πσ²) of it.
        let (w, h) = (31, 25);
        let mut img = vec![[0.0f32; 4]; w * h];
        img[12 * w + 15] = [81.0, 0.0, 0.0, 1.0];
        let b = gaussian_blur(&img, w, h, 1.5);
        let total: f64 = b.iter().map(|p| p[0] as f64).sum();
        assert!((total - 81.0).abs() < 1e-3, "{total}");
        let peak = 81.0 / (2.0 * std::f64::consts::PI * 1.5 * 1.5);
        assert!(
            (b[12 * w + 15][0] as f64 - peak).abs() / peak < 0.02,
            "{}",
            b[12 * w + 15][0]
        );
        let c = gaussian_blur(&vec![[0.25f32; 4]; w * h], w, h, 2.0);
        assert!(c.iter().all(|p| (p[0] - 0.25).abs() < 1e-6));
    }

    #[test]
    fn identical_images_compare_perfectly() {
        let a = flat(20, 12, 0.2);
        let c = compare(&a, &a, 2.0).unwrap();
        assert_eq!(c.image.sharp.rmse, [0.0; 4]);
        assert_eq!(c.hair.blurred.relative_luminance.all, Some(0.0));
        assert!((c.ssim - 1.0).abs() < 1e-9);
    }

    #[test]
    fn an_empty_mask_has_no_relative_error() {
        // No surface at all: the interior and edge masks are empty.
        let mut a = flat(20, 12, 0.2);
        a.surface = vec![[0.0; 4]; 240];
        a.compose(1.0, Model::Paper).unwrap();
        let c = compare(&a, &a, 1.0).unwrap();
        assert_eq!(c.interior_pixels, 0);
        let r = c.image.sharp.relative_luminance;
        assert_eq!((r.all, r.interior, r.edge), (Some(0.0), None, None));
    }

    #[test]
    fn a_brighter_image_has_the_expected_relative_error() {
        let (a, b) = (flat(20, 12, 0.22), flat(20, 12, 0.2));
        let c = compare(&a, &b, 0.0).unwrap();
        // Final = hair + 0.5·surface: luminance 0.22 + 0.05 against 0.2 + 0.05.
        assert!((c.image.sharp.relative_luminance.all.unwrap() - 0.02 / 0.25).abs() < 1e-6);
        assert!((c.image.sharp.rmse[0] - 0.02).abs() < 1e-6);
        assert_eq!(c.image.sharp.rmse[3], 0.0);
        assert!(c.ssim < 1.0);
        assert!(compare(&a, &flat(21, 12, 0.2), 0.0).is_err());
    }

    #[test]
    fn ssim_drops_with_noise_but_not_with_a_tiny_offset() {
        let (w, h) = (32, 32);
        let base: Vec<f64> = (0..w * h).map(|i| 0.3 + 0.2 * ((i % w) as f64 / w as f64)).collect();
        let noisy: Vec<f64> = base
            .iter()
            .enumerate()
            .map(|(i, v)| v + if i % 2 == 0 { 0.1 } else { -0.1 })
            .collect();
        let shifted: Vec<f64> = base.iter().map(|v| v + 0.001).collect();
        let (s_noise, s_shift) = (ssim(&noisy, &base, w, h), ssim(&shifted, &base, w, h));
        assert!(s_noise < 0.9, "{s_noise}");
        assert!(s_shift > 0.999, "{s_shift}");
    }
}
