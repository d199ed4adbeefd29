//! Fits of the paper's two distributions, with goodness-of-fit figures:
//! δα against a Gaussian (its figure 1), n against Poisson and log-normal
//! distributions (its figure 2).
//!
//! Each fit works from a histogram, so that `pelt stats` can redo it from a
//! saved statistics file. Goodness of fit is the Kolmogorov–Smirnov
//! distance between the binned empirical CDF and the model's CDF, and the
//! chi-square per degree of freedom over bins whose expected count is at
//! least 5.

use serde::{Deserialize, Serialize};

use pelt_core::measure::Histogram;

/// A distribution family with named parameters, as the statistics JSON
/// stores it: a model name and a parameter list.
pub trait Distribution: Copy + std::fmt::Debug + PartialEq {
    /// The name the JSON gives it.
    const NAME: &'static str;
    /// Its parameters in the JSON's order.
    fn parameters(&self) -> Vec<f64>;
    /// Back from that list; `None` for the wrong length.
    fn from_parameters(p: &[f64]) -> Option<Self>;
}

/// Normal, of δα.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gaussian {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub sd: f64,
}

/// Poisson, of n.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Poisson {
    /// Rate λ, the mean.
    pub lambda: f64,
}

/// Log-normal, of n: ln n is normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogNormal {
    /// Mean of ln n.
    pub mu: f64,
    /// Standard deviation of ln n.
    pub sigma: f64,
}

impl Distribution for Gaussian {
    const NAME: &'static str = "gaussian";
    fn parameters(&self) -> Vec<f64> {
        vec![self.mean, self.sd]
    }
    fn from_parameters(p: &[f64]) -> Option<Self> {
        match *p {
            [mean, sd] => Some(Gaussian { mean, sd }),
            _ => None,
        }
    }
}

impl Distribution for Poisson {
    const NAME: &'static str = "poisson";
    fn parameters(&self) -> Vec<f64> {
        vec![self.lambda]
    }
    fn from_parameters(p: &[f64]) -> Option<Self> {
        match *p {
            [lambda] => Some(Poisson { lambda }),
            _ => None,
        }
    }
}

impl Distribution for LogNormal {
    const NAME: &'static str = "lognormal";
    fn parameters(&self) -> Vec<f64> {
        vec![self.mu, self.sigma]
    }
    fn from_parameters(p: &[f64]) -> Option<Self> {
        match *p {
            [mu, sigma] => Some(LogNormal { mu, sigma }),
            _ => None,
        }
    }
}

/// A fitted distribution and how well it fits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit<D> {
    /// The distribution and its parameters.
    pub distribution: D,
    /// Largest gap between the binned empirical CDF and the model's.
    pub ks_distance: f64,
    /// χ² per degree of freedom over bins expecting at least 5.
    pub chi2_per_dof: f64,
    /// Degrees of freedom of the χ².
    pub dof: usize,
}

/// [`Fit`] as the statistics JSON spells it: `model`, `parameters`, ….
#[derive(Serialize, Deserialize)]
struct FitRepr {
    model: String,
    parameters: Vec<f64>,
    ks_distance: f64,
    chi2_per_dof: f64,
    dof: usize,
}

impl<D: Distribution> Serialize for Fit<D> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        FitRepr {
            model: D::NAME.into(),
            parameters: self.distribution.parameters(),
            ks_distance: self.ks_distance,
            chi2_per_dof: self.chi2_per_dof,
            dof: self.dof,
        }
        .serialize(s)
    }
}

impl<'de, D: Distribution> Deserialize<'de> for Fit<D> {
    fn deserialize<De: serde::Deserializer<'de>>(d: De) -> Result<Self, De::Error> {
        use serde::de::Error as _;
        let r = FitRepr::deserialize(d)?;
        if r.model != D::NAME {
            return Err(De::Error::custom(format!(
                "fit model '{}' where '{}' belongs",
                r.model,
                D::NAME
            )));
        }
        let distribution = D::from_parameters(&r.parameters)
            .ok_or_else(|| De::Error::custom(format!("{} parameters for a {} fit", r.parameters.len(), D::NAME)))?;
        Ok(Fit {
            distribution,
            ks_distance: r.ks_distance,
            chi2_per_dof: r.chi2_per_dof,
            dof: r.dof,
        })
    }
}

/// The standard normal CDF, Φ(z) = erfc(−z/√2)/2 (Abramowitz–Stegun 7.1.26
/// is too coarse for tails; this uses a continued-fraction-free erfc of
/// W. J. Cody's rational form, accurate to ~1e-7).
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

fn erfc(x: f64) -> f64 {
    // Numerical Recipes' erfcc: fractional error below 1.2e-7 everywhere.
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// ln Γ(x) (Lanczos), for Poisson probabilities at large n.
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 6] = [
        76.180_091_729_471_46,
        -86.505_320_329_416_77,
        24.014_098_240_830_91,
        -1.231_739_572_450_155,
        0.001_208_650_973_866_179,
        -5.395_239_384_953e-6,
    ];
    let mut y = x;
    let tmp = x + 5.5;
    let tmp = tmp - (x + 0.5) * tmp.ln();
    let mut ser = 1.000_000_000_190_015;
    for g in G {
        y += 1.0;
        ser += g / y;
    }
    -tmp + (2.506_628_274_631_000_5 * ser / x).ln()
}

/// P(N = k) for N ~ Poisson(λ).
pub fn poisson_pmf(k: u64, lambda: f64) -> f64 {
    if lambda <= 0.0 {
        return if k == 0 { 1.0 } else { 0.0 };
    }
    (k as f64 * lambda.ln() - lambda - ln_gamma(k as f64 + 1.0)).exp()
}

/// Compares a histogram with a model that gives each bin's probability.
fn goodness<D>(h: &Histogram, distribution: D, free: usize, bin_p: impl Fn(f64, f64) -> f64) -> Fit<D> {
    let total: u64 = h.counts.iter().sum();
    let n = total.max(1) as f64;
    let (mut ecdf, mut mcdf, mut ks) = (0.0, 0.0, 0.0f64);
    let (mut chi2, mut bins) = (0.0, 0usize);
    let (mut obs_acc, mut exp_acc) = (0.0, 0.0);
    for (i, &c) in h.counts.iter().enumerate() {
        let p = bin_p(h.edges[i], h.edges[i + 1]).max(0.0);
        ecdf += c as f64 / n;
        mcdf += p;
        ks = ks.max((ecdf - mcdf).abs());
        // Pool bins until the expected count reaches 5.
        obs_acc += c as f64;
        exp_acc += p * n;
        if exp_acc >= 5.0 {
            chi2 += (obs_acc - exp_acc).powi(2) / exp_acc;
            bins += 1;
            obs_acc = 0.0;
            exp_acc = 0.0;
        }
    }
    let dof = bins.saturating_sub(1 + free).max(1);
    Fit {
        distribution,
        ks_distance: ks,
        chi2_per_dof: chi2 / dof as f64,
        dof,
    }
}

/// A Gaussian of the given mean and sd, against a histogram of δα.
pub fn fit_gaussian(h: &Histogram, mean: f64, sd: f64) -> Fit<Gaussian> {
    let sd = sd.max(1e-300);
    goodness(h, Gaussian { mean, sd }, 2, |a, b| {
        normal_cdf((b - mean) / sd) - normal_cdf((a - mean) / sd)
    })
}

/// Poisson(λ = mean), against a histogram of integer n (bins [a, b)).
pub fn fit_poisson(h: &Histogram, mean: f64) -> Fit<Poisson> {
    goodness(h, Poisson { lambda: mean }, 1, |a, b| {
        (a.ceil().max(1.0) as u64..b.ceil() as u64)
            .map(|k| poisson_pmf(k, mean))
            .sum::<f64>()
    })
}

/// A log-normal fitted by the moments of ln n, against a histogram of n.
/// Integer n is continuous-corrected: k covers [k − ½, k + ½).
pub fn fit_lognormal(h: &Histogram) -> Fit<LogNormal> {
    let (mut s, mut s2, mut w) = (0.0, 0.0, 0.0);
    for (i, &c) in h.counts.iter().enumerate() {
        for k in h.edges[i].ceil().max(1.0) as u64..h.edges[i + 1].ceil() as u64 {
            // Spread a wide bin's count evenly over its integers.
            let share = c as f64 / (h.edges[i + 1] - h.edges[i]).max(1.0);
            let l = (k as f64).ln();
            s += share * l;
            s2 += share * l * l;
            w += share;
        }
    }
    let mu = s / w.max(1e-300);
    let sigma = (s2 / w.max(1e-300) - mu * mu).max(1e-12).sqrt();
    let cdf = |x: f64| {
        if x <= 0.0 {
            0.0
        } else {
            normal_cdf((x.ln() - mu) / sigma)
        }
    };
    goodness(h, LogNormal { mu, sigma }, 2, |a, b| {
        cdf(b.ceil() - 0.5) - cdf(a.ceil().max(1.0) - 0.5)
    })
}

/// One fit, without its type: for tables.
#[derive(Clone, Debug, PartialEq)]
pub struct FitRow {
    /// What was fitted: `δα` or `n`.
    pub quantity: &'static str,
    /// The family, for people: `Gaussian`, `Poisson`, `log-normal`.
    pub family: &'static str,
    /// Its parameters in the JSON's order.
    pub parameters: Vec<f64>,
    /// KS distance.
    pub ks_distance: f64,
    /// χ² per degree of freedom.
    pub chi2_per_dof: f64,
    /// Degrees of freedom.
    pub dof: usize,
}

impl<D: Distribution> Fit<D> {
    fn row(&self, quantity: &'static str, family: &'static str) -> FitRow {
        FitRow {
            quantity,
            family,
            parameters: self.distribution.parameters(),
            ks_distance: self.ks_distance,
            chi2_per_dof: self.chi2_per_dof,
            dof: self.dof,
        }
    }
}

impl Fits {
    /// The three fits as table rows, in the paper's order.
    pub fn rows(&self) -> [FitRow; 3] {
        [
            self.dalpha_gaussian.row("δα", "Gaussian"),
            self.n_poisson.row("n", "Poisson"),
            self.n_lognormal.row("n", "log-normal"),
        ]
    }
}

/// The fits a render's statistics carry.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Fits {
    /// δα against a Gaussian (the paper's figure 1).
    pub dalpha_gaussian: Fit<Gaussian>,
    /// n against a Poisson (figure 2).
    pub n_poisson: Fit<Poisson>,
    /// n against a log-normal (figure 2).
    pub n_lognormal: Fit<LogNormal>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use pelt_core::rng::Rng;

    #[test]
    fn normal_cdf_known_values() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-7);
        assert!((normal_cdf(1.96) - 0.975_002).abs() < 1e-6);
        assert!((normal_cdf(-1.0) - 0.158_655).abs() < 1e-6);
    }

    #[test]
    fn poisson_pmf_sums_to_one_and_matches_small_cases() {
        assert!((poisson_pmf(0, 2.0) - (-2.0f64).exp()).abs() < 1e-12);
        assert!((poisson_pmf(3, 2.0) - 8.0 / 6.0 * (-2.0f64).exp()).abs() < 1e-10);
        let s: f64 = (0..200).map(|k| poisson_pmf(k, 23.0)).sum();
        assert!((s - 1.0).abs() < 1e-9);
    }

    fn hist(values: &[f64], edges: Vec<f64>) -> Histogram {
        let mut counts = vec![0u64; edges.len() - 1];
        for &v in values {
            if let Some(i) = (0..counts.len()).find(|&i| v >= edges[i] && v < edges[i + 1]) {
                counts[i] += 1;
            }
        }
        Histogram { edges, counts }
    }

    #[test]
    fn gaussian_data_fits_a_gaussian_and_not_a_shifted_one() {
        let mut rng = Rng::keyed(3, 3);
        // Box–Muller samples of N(0.0027, 0.0006).
        let v: Vec<f64> = (0..20_000)
            .map(|_| {
                let (u1, u2) = (rng.uniform().max(1e-300), rng.uniform());
                0.0027 + 0.0006 * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            })
            .collect();
        let edges: Vec<f64> = (0..=60).map(|i| i as f64 * 0.0001).collect();
        let h = hist(&v, edges);
        let good = fit_gaussian(&h, 0.0027, 0.0006);
        assert!(good.ks_distance < 0.01 && good.chi2_per_dof < 2.0, "{good:?}");
        let bad = fit_gaussian(&h, 0.0030, 0.0006);
        assert!(bad.ks_distance > 0.1 && bad.chi2_per_dof > 20.0, "{bad:?}");
    }

    #[test]
    fn poisson_counts_fit_poisson_better_than_lognormal_misfit() {
        let mut rng = Rng::keyed(9, 9);
        // Poisson(23) by inversion.
        let v: Vec<f64> = (0..20_000)
            .map(|_| {
                let u = rng.uniform();
                let (mut k, mut c) = (0u64, poisson_pmf(0, 23.0));
                while c < u && k < 200 {
                    k += 1;
                    c += poisson_pmf(k, 23.0);
                }
                k as f64
            })
            .collect();
        let edges: Vec<f64> = (0..=80).map(|i| i as f64).collect();
        let h = hist(&v, edges);
        let p = fit_poisson(&h, 23.0);
        assert!(p.ks_distance < 0.01 && p.chi2_per_dof < 2.0, "{p:?}");
        let l = fit_lognormal(&h);
        assert!(l.distribution.mu > 3.0 && l.distribution.mu < 3.2, "{l:?}");
        assert!(l.chi2_per_dof > p.chi2_per_dof);
    }
}
