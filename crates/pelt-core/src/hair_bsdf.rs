//! A physically based hair fibre: the R, TT and TRT lobes of Marschner et
//! al. 2003 in the energy-conserving form of d'Eon et al. 2011 and Chiang
//! et al. 2016 (the model pbrt-v4 and Mitsuba 3 implement), plus the sum of
//! the higher orders.
//!
//! A fibre is a dielectric cylinder of index η = 1.55 with absorption σ_a
//! inside and a cuticle of scales tilted by α. Light leaving after p
//! internal paths is the lobe p: R (p = 0, reflection), TT (1), TRT (2),
//! and p ≥ 3 summed. Each lobe is a product of
//! - `Mp(θi, θo)`: longitudinal scattering, a normalized distribution in
//!   θi of variance v_p (from the longitudinal roughness β_m), about the
//!   mirror of θo shifted by the cuticle tilt;
//! - `Ap(h)`: the fraction of energy on the path: Fresnel and absorption;
//! - `Np(φ, h)`: azimuthal scattering, a trimmed logistic of scale s (from
//!   the azimuthal roughness β_n) about the exit angle Φ(p, h).
//!
//! With σ_a = 0 the lobes' energies sum to one exactly, for every roughness
//! (tested: the white furnace). pelt shades unresolved hair, whose whole
//! width is inside the pixel, so the offset h across the fibre is averaged
//! over [−1, 1], not sampled. The azimuthal lobes are narrow in h (at
//! β_n = 0.3 a lobe spans some 0.4 rad of an exit angle that sweeps 2π
//! across the fibre), so the average is a product integration in γ_o
//! (h = sin γ_o): on each of [`ACROSS_INTERVALS`] intervals the exit angle
//! is taken as linear and Np integrated exactly through its distribution
//! function, while the smooth factor Ap·cos γ_o is taken at the midpoint.
//! A quadrature in h of Np itself (6 Gauss–Legendre nodes) missed by 26 %
//! on average at β = 0.3.

use std::f64::consts::PI;

use glam::DVec3;

/// Index of refraction of keratin.
pub const ETA: f64 = 1.55;

/// Absorption of eumelanin and pheomelanin per unit concentration
/// (d'Eon et al. 2011, as pbrt-v4 tabulates them), per inverse diameter.
const EUMELANIN: [f64; 3] = [0.419, 0.697, 1.37];
const PHEOMELANIN: [f64; 3] = [0.187, 0.4, 1.05];

/// The fibre's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HairParams {
    /// Longitudinal roughness β_m in (0, 1].
    pub beta_m: f64,
    /// Azimuthal roughness β_n in (0, 1].
    pub beta_n: f64,
    /// Cuticle scale tilt α, radians.
    pub alpha: f64,
}

impl HairParams {
    /// pbrt-v4's and Mitsuba's defaults: β_m = 0.3, β_n = 0.3, α = 2°.
    pub const DEFAULT: HairParams = HairParams {
        beta_m: 0.3,
        beta_n: 0.3,
        alpha: 2.0 * PI / 180.0,
    };
}

/// σ_a of a fibre with these melanin concentrations.
pub fn sigma_a_from_melanin(eumelanin: f64, pheomelanin: f64) -> DVec3 {
    DVec3::from_array(std::array::from_fn(|c| {
        eumelanin * EUMELANIN[c] + pheomelanin * PHEOMELANIN[c]
    }))
}

/// σ_a that gives a fibre roughly the multiply scattered colour `color`
/// (Chiang et al. 2016, eq. 9), so a groom's albedo can drive the model.
pub fn sigma_a_from_reflectance(color: DVec3, beta_n: f64) -> DVec3 {
    let d = reflectance_fit(beta_n);
    DVec3::from_array(color.to_array().map(|c| (c.clamp(1e-4, 1.0).ln() / d).powi(2)))
}

/// Chiang et al.'s fit of `ln(reflectance) / √σ_a` as a polynomial in β_n.
fn reflectance_fit(b: f64) -> f64 {
    5.969 - 0.215 * b + 2.532 * b * b - 10.73 * b.powi(3) + 5.574 * b.powi(4) + 0.245 * b.powi(5)
}

/// The colour [`sigma_a_from_reflectance`] maps to `sigma_a`: its exact
/// inverse, the fibre's multiply scattered colour, for ambient light.
pub fn reflectance_from_sigma_a(sigma_a: DVec3, beta_n: f64) -> DVec3 {
    let d = reflectance_fit(beta_n);
    DVec3::from_array(sigma_a.to_array().map(|s| (-s.max(0.0).sqrt() * d).exp()))
}

/// A fibre ready to evaluate: the per-lobe constants precomputed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HairBsdf {
    /// Longitudinal variance per lobe p = 0, 1, 2, ≥3, with what `Mp`
    /// takes of it alone ([`Variance`]).
    mp: [Variance; 4],
    /// The azimuthal lobes' logistic, of scale s, and its constants.
    trimmed: Trimmed,
    /// sin and cos of 2^k α for k = 0, 1, 2: the tilt each lobe sees.
    sin2k: [f64; 3],
    cos2k: [f64; 3],
}

/// Intervals of γ_o ∈ [−π/2, π/2] in the average across the fibre. Against
/// a 4,000-point average over h at random directions, 24 err by 0.4 % on
/// average at β = 0.3 and 0.6 % at β = 0.2 (16: 0.8 % and 1.4 %).
pub const ACROSS_INTERVALS: usize = 24;

/// A fibre seen from one direction, averaged across its width, ready to
/// evaluate for any light: [`HairBsdf::seen_from`].
pub struct Across<'a> {
    bsdf: &'a HairBsdf,
    phi_o: f64,
    /// (sin, cos) of θo tilted for each lobe's Mp.
    shifted: [(f64, f64); 4],
    /// Φp of the R, TT and TRT lobes at each interval end.
    exits: [[f64; 3]; ACROSS_INTERVALS + 1],
    /// Per interval and lobe, dγ over Φp's slope across it (the same for
    /// every light), or NaN where Φp is flat there.
    per_slope: [[f64; 3]; ACROSS_INTERVALS],
    /// Ap of each lobe at each interval's midpoint, times ½ cos γ there.
    weighted: [[DVec3; 4]; ACROSS_INTERVALS],
    /// exp(Φp/s) at each interval end, where the logistic is wide enough
    /// to take its distribution function in factors: exp(−y/s) for
    /// y = φ − Φp − 2πn as exp(−φ/s)·exp(Φp/s)·exp(2πn/s), one exp per
    /// light where there were 75 (see `Trimmed::factored`).
    scaled: Option<[[f64; 3]; ACROSS_INTERVALS + 1]>,
}

/// The periods of 2π, n, that `Trimmed::wrap` holds: an azimuth
/// difference x = φ − Φp, with φ in [−2π, 2π] and Φp in [−π, 5π], is
/// brought into [−π, π) by n in [−3, 2]. An n outside the table (from
/// an x that is not finite) takes the direct form, without overflow.
const WRAPS: i32 = 4;

impl Across<'_> {
    /// The fibre's response to light arriving from `wi`, averaged across
    /// its width (see [`HairBsdf::eval`] for the frame and units).
    pub fn eval(&self, wi: DVec3) -> DVec3 {
        let b = self.bsdf;
        let (sin_i, cos_i, phi_i) = angles(wi);
        let phi = phi_i - self.phi_o;
        let mp: [f64; 4] = std::array::from_fn(|p| {
            let (sin_op, cos_op) = self.shifted[p];
            longitudinal(cos_i, cos_op, sin_i, sin_op, &b.mp[p])
        });
        let dg = PI / ACROSS_INTERVALS as f64;
        let t = &b.trimmed;
        let along = self.scaled.as_ref().map(|sc| (sc, (-phi / t.s).exp()));
        let cdf = |k: usize| self.cdf(k, phi, along);
        let mut at_a = cdf(0);
        let mut f = DVec3::ZERO;
        for k in 0..ACROSS_INTERVALS {
            let at_b = cdf(k + 1);
            let a = &self.exits[k];
            let w = &self.weighted[k];
            for p in 0..3 {
                let per_slope = self.per_slope[k][p];
                let np = if !per_slope.is_nan() {
                    per_slope * (at_a[p] - at_b[p])
                } else {
                    let d = (phi - a[p] + PI).rem_euclid(2.0 * PI) - PI;
                    t.density(d) * dg
                };
                f += w[p] * (mp[p] * np);
            }
            f += w[3] * (mp[3] * dg / (2.0 * PI));
            at_a = at_b;
        }
        f
    }

    /// The wrapped logistic's distribution function of the R, TT and TRT
    /// lobes at φ − Φp, Φp at interval end k; `along` is the factored
    /// exp(Φp/s) and exp(−φ/s) where the logistic is wide enough. Always
    /// inlined: in this hot loop the compiler has left it out of line in
    /// some builds, a tenth more instructions in the fibre.
    #[inline(always)]
    fn cdf(&self, k: usize, phi: f64, along: Option<(&[[f64; 3]; ACROSS_INTERVALS + 1], f64)>) -> [f64; 3] {
        let t = &self.bsdf.trimmed;
        let lobe = |p: usize| {
            let x = phi - self.exits[k][p];
            // exp(−y/s) for y = x − 2πn as exp(−φ/s)·exp(Φp/s)·exp(2πn/s).
            let n = period(x);
            match (along, t.wrap.get((n as i32).wrapping_add(WRAPS) as usize)) {
                (Some((sc, e_phi)), Some(wrap)) => t.periodic_cdf_from(n, e_phi * sc[k][p] * wrap),
                _ => t.periodic_cdf(x),
            }
        };
        [lobe(0), lobe(1), lobe(2)]
    }
}

/// γ_o at the ends of the intervals, and sin, cos at their midpoints.
struct AcrossNodes {
    ends: [f64; ACROSS_INTERVALS + 1],
    sin_ends: [f64; ACROSS_INTERVALS + 1],
    sin_mid: [f64; ACROSS_INTERVALS],
    cos_mid: [f64; ACROSS_INTERVALS],
    /// Whether midpoint k is its mirror's, N − 1 − k's, negated, to the
    /// bit (with the same cosine): Ap·cos γ is even in h = sin γ, so its
    /// weight there is the mirror's, made once for both.
    mirrored: [bool; ACROSS_INTERVALS],
}

static ACROSS: std::sync::LazyLock<AcrossNodes> = std::sync::LazyLock::new(|| {
    let dg = PI / ACROSS_INTERVALS as f64;
    let mut n = AcrossNodes {
        ends: [0.0; ACROSS_INTERVALS + 1],
        sin_ends: [0.0; ACROSS_INTERVALS + 1],
        sin_mid: [0.0; ACROSS_INTERVALS],
        cos_mid: [0.0; ACROSS_INTERVALS],
        mirrored: [false; ACROSS_INTERVALS],
    };
    for k in 0..=ACROSS_INTERVALS {
        n.ends[k] = -PI / 2.0 + k as f64 * dg;
        n.sin_ends[k] = n.ends[k].sin();
    }
    // The midpoints of the upper half are the lower half's negated, so
    // that they mirror exactly (−π/2 + (k + ½)·dγ rounds differently).
    let half = ACROSS_INTERVALS / 2;
    for k in 0..ACROSS_INTERVALS {
        let m = if k < half {
            -PI / 2.0 + (k as f64 + 0.5) * dg
        } else {
            PI / 2.0 - ((ACROSS_INTERVALS - 1 - k) as f64 + 0.5) * dg
        };
        (n.sin_mid[k], n.cos_mid[k]) = m.sin_cos();
    }
    for k in half..ACROSS_INTERVALS {
        let j = ACROSS_INTERVALS - 1 - k;
        n.mirrored[k] = n.sin_mid[k] == -n.sin_mid[j] && n.cos_mid[k] == n.cos_mid[j];
    }
    n
});

impl HairBsdf {
    /// The fibre of `p`.
    pub fn new(p: HairParams) -> HairBsdf {
        let bm = p.beta_m.clamp(1e-3, 1.0);
        let bn = p.beta_n.clamp(1e-3, 1.0);
        let v0 = (0.726 * bm + 0.812 * bm * bm + 3.7 * bm.powi(20)).powi(2);
        let s = (PI / 8.0).sqrt() * (0.265 * bn + 1.194 * bn * bn + 5.372 * bn.powi(22));
        let mut sin2k = [p.alpha.sin(), 0.0, 0.0];
        let mut cos2k = [p.alpha.cos(), 0.0, 0.0];
        for i in 1..3 {
            sin2k[i] = 2.0 * cos2k[i - 1] * sin2k[i - 1];
            cos2k[i] = cos2k[i - 1] * cos2k[i - 1] - sin2k[i - 1] * sin2k[i - 1];
        }
        HairBsdf {
            mp: [v0, 0.25 * v0, 4.0 * v0, 4.0 * v0].map(Variance::new),
            trimmed: Trimmed::new(s),
            sin2k,
            cos2k,
        }
    }

    /// The fibre's response at offset `h` ∈ [−1, 1] in its own frame: the
    /// fibre along x, `wo` and `wi` unit vectors away from it. Returned as
    /// `Σ_p Mp·Ap·Np`, the radiance scattered toward `wo` per unit of
    /// irradiance arriving from `wi` (perpendicular to its direction),
    /// which is pbrt's `f·|cos θ|`.
    pub fn eval(&self, wo: DVec3, wi: DVec3, h: f64, sigma_a: DVec3) -> DVec3 {
        let (sin_o, cos_o, phi_o) = angles(wo);
        let (sin_i, cos_i, phi_i) = angles(wi);
        let ap = attenuation(&Outgoing::new(sin_o, cos_o), h, sigma_a);
        let tilted = self.tilted(sin_o, cos_o);
        let phi = phi_i - phi_o;
        let mut f = DVec3::ZERO;
        for (p, (ap, &(sin_op, cos_op))) in ap.iter().zip(&tilted).enumerate() {
            let mp = longitudinal(cos_i, cos_op, sin_i, sin_op, &self.mp[p]);
            let np = if p < 3 {
                self.azimuthal(phi, p, h, sin_o, cos_o)
            } else {
                1.0 / (2.0 * PI)
            };
            f += *ap * (mp * np);
        }
        f
    }

    /// [`HairBsdf::eval`] averaged over the fibre's width, h uniform in
    /// [−1, 1]: what an unresolved hair, whole inside its pixel, shows.
    /// For several lights seen from one direction, [`HairBsdf::seen_from`]
    /// once and [`Across::eval`] per light does the same work once.
    pub fn eval_across(&self, wo: DVec3, wi: DVec3, sigma_a: DVec3) -> DVec3 {
        self.seen_from(wo, sigma_a).eval(wi)
    }

    /// The fibre seen along `wo` with absorption `sigma_a`, averaged across
    /// its width: everything of `½∫ Σ_p Mp Ap(h) Np(φ − Φp(h)) dh` that
    /// does not depend on the light. With h = sin γ, on each interval of γ
    /// the weight Ap·cos γ is taken at the midpoint and the exit angle Φp
    /// is linear between the interval's ends, so that `∫ Np dγ` there is a
    /// difference of Np's distribution function over Φp's slope; Mp does
    /// not depend on h and leaves the integral.
    pub fn seen_from(&self, wo: DVec3, sigma_a: DVec3) -> Across<'_> {
        let (sin_o, cos_o, phi_o) = angles(wo);
        let shifted = self.tilted(sin_o, cos_o);
        let nodes = &*ACROSS;
        let out = Outgoing::new(sin_o, cos_o);
        let eta_p = out.eta_p;
        // Φp at the interval ends: 2p γt − 2γo + pπ.
        let gammas_t: [f64; ACROSS_INTERVALS + 1] =
            std::array::from_fn(|k| (nodes.sin_ends[k] / eta_p).clamp(-1.0, 1.0).asin());
        let exits = std::array::from_fn(|k| {
            let (gamma_o, gamma_t) = (nodes.ends[k], gammas_t[k]);
            std::array::from_fn(|p| 2.0 * p as f64 * gamma_t - 2.0 * gamma_o + p as f64 * PI)
        });
        // Ap·cos γ at the midpoints, each mirrored pair's made once.
        let own = |k: usize| {
            let w = 0.5 * nodes.cos_mid[k];
            attenuation(&out, nodes.sin_mid[k], sigma_a).map(|a| a * w)
        };
        let lower: [[DVec3; 4]; ACROSS_INTERVALS / 2] = std::array::from_fn(own);
        let weighted = std::array::from_fn(|k| match k.checked_sub(ACROSS_INTERVALS / 2) {
            None => lower[k],
            Some(_) if nodes.mirrored[k] => lower[ACROSS_INTERVALS - 1 - k],
            Some(_) => own(k),
        });
        // exp(Φp/s) as exp(−2γo/s)·exp(2γt/s)^p·exp(pπ/s): one exp an end,
        // the rest made once per fibre.
        let t = &self.trimmed;
        let scaled = t.factored.then(|| {
            std::array::from_fn(|k| {
                let (o, g) = (t.exit_o[k], (2.0 * gammas_t[k] / t.s).exp());
                [o, o * g * t.turn[1], o * (g * g) * t.turn[2]]
            })
        });
        let dg = PI / ACROSS_INTERVALS as f64;
        let per_slope = std::array::from_fn(|k| {
            let (a, e): (&[f64; 3], &[f64; 3]) = (&exits[k], &exits[k + 1]);
            std::array::from_fn(|p| {
                let slope = e[p] - a[p];
                if slope.abs() > 1e-9 {
                    dg / slope
                } else {
                    f64::NAN
                }
            })
        });
        Across {
            bsdf: self,
            phi_o,
            shifted,
            exits,
            per_slope,
            weighted,
            scaled,
        }
    }

    /// Per lobe, the (sin, cos) of θo tilted by the cuticle for its `Mp`.
    fn tilted(&self, sin_o: f64, cos_o: f64) -> [(f64, f64); 4] {
        let (s, c) = (self.sin2k, self.cos2k);
        // R shifts by −2α, TT by α, TRT by 4α (Marschner's −2α, α, 4α).
        let r = (sin_o * c[1] - cos_o * s[1], (cos_o * c[1] + sin_o * s[1]).abs());
        let tt = (sin_o * c[0] + cos_o * s[0], (cos_o * c[0] - sin_o * s[0]).abs());
        let trt = (sin_o * c[2] + cos_o * s[2], (cos_o * c[2] - sin_o * s[2]).abs());
        [r, tt, trt, (sin_o, cos_o)]
    }

    /// Np for lobe p < 3 at azimuth difference φ.
    fn azimuthal(&self, phi: f64, p: usize, h: f64, sin_o: f64, cos_o: f64) -> f64 {
        let (gamma_o, gamma_t) = gammas(sin_o, cos_o, h);
        let pf = p as f64;
        let exit = 2.0 * pf * gamma_t - 2.0 * gamma_o + pf * PI;
        let mut d = phi - exit;
        // Into [−π, π].
        d = (d + PI).rem_euclid(2.0 * PI) - PI;
        self.trimmed.density(d)
    }
}

/// A direction from (θ, φ) in the fibre frame (fibre along x): θ from the
/// plane normal to the fibre, φ about it from +y.
pub fn fibre_dir(theta: f64, phi: f64) -> DVec3 {
    DVec3::new(theta.sin(), theta.cos() * phi.cos(), theta.cos() * phi.sin())
}

/// The directions of a midpoint rule over the sphere, `nt` in θ and `np` in
/// φ, each with (θ, φ) and its solid angle `cos θ dθ dφ`.
pub fn sphere_midpoints(nt: usize, np: usize) -> impl Iterator<Item = (f64, f64, f64)> {
    let (dt, dp) = (PI / nt as f64, 2.0 * PI / np as f64);
    (0..nt).flat_map(move |i| {
        let theta = -PI / 2.0 + (i as f64 + 0.5) * dt;
        (0..np).map(move |j| (theta, -PI + (j as f64 + 0.5) * dp, theta.cos() * dt * dp))
    })
}

/// (sin θ, cos θ, φ) of a direction in the fibre frame (fibre along x).
fn angles(w: DVec3) -> (f64, f64, f64) {
    let sin = w.x.clamp(-1.0, 1.0);
    (sin, (1.0 - sin * sin).max(0.0).sqrt(), w.z.atan2(w.y))
}

/// γ_o, and γ_t inside the fibre (modified index η').
fn gammas(sin_o: f64, cos_o: f64, h: f64) -> (f64, f64) {
    let eta_p = (ETA * ETA - sin_o * sin_o).max(0.0).sqrt() / cos_o.max(1e-12);
    (h.clamp(-1.0, 1.0).asin(), (h / eta_p).clamp(-1.0, 1.0).asin())
}

/// What [`attenuation`] takes of the direction seen from, whatever the
/// offset h: made once for the 24 offsets a fibre is averaged over.
#[derive(Clone, Copy, Debug)]
struct Outgoing {
    cos_o: f64,
    /// cos θt inside the fibre, held above 0.
    cos_t: f64,
    /// The modified index η'.
    eta_p: f64,
}

impl Outgoing {
    fn new(sin_o: f64, cos_o: f64) -> Outgoing {
        let sin_t = sin_o / ETA;
        let cos_t = (1.0 - sin_t * sin_t).max(0.0).sqrt();
        Outgoing {
            cos_o,
            cos_t: cos_t.max(1e-12),
            eta_p: (ETA * ETA - sin_o * sin_o).max(0.0).sqrt() / cos_o.max(1e-12),
        }
    }
}

/// Ap for p = 0, 1, 2 and the sum of p ≥ 3.
fn attenuation(o: &Outgoing, h: f64, sigma_a: DVec3) -> [DVec3; 4] {
    // cos γt = √(1 − sin² γt), sin γt = h/η' (the root of a product,
    // which keeps its digits as h/η' nears 1): no asin nor cos.
    let sin_gamma_t = (h / o.eta_p).clamp(-1.0, 1.0);
    let cos_gamma_t = ((1.0 - sin_gamma_t) * (1.0 + sin_gamma_t)).max(0.0).sqrt();
    // Transmittance of one pass through the fibre: path length 2 cos γt,
    // lengthened by 1/cos θt along the fibre.
    let t = (-sigma_a * (2.0 * cos_gamma_t / o.cos_t)).exp();
    let cos_gamma_o = (1.0 - h * h).max(0.0).sqrt();
    let f = fresnel(o.cos_o * cos_gamma_o, ETA);
    let a0 = DVec3::splat(f);
    let a1 = t * (1.0 - f) * (1.0 - f);
    let a2 = a1 * t * f;
    let tf = t * f;
    let a3 = a2 * tf / (DVec3::ONE - tf).max(DVec3::splat(1e-12));
    [a0, a1, a2, a3]
}

/// Unpolarized Fresnel reflectance of a dielectric of index `eta` at
/// incidence cosine `cos_i` (from outside).
fn fresnel(cos_i: f64, eta: f64) -> f64 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin_t2 = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin_t2 >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin_t2).sqrt();
    let rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    0.5 * (rs * rs + rp * rp)
}

/// What a lobe's `Mp` takes of its variance v alone, made once per fibre
/// instead of for every light at every shading point: the same values, so
/// the same bits.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Variance {
    v: f64,
    /// 1/v.
    inv: f64,
    /// ln(1/(2v)), for the log form.
    ln_half_inv: f64,
    /// sinh(1/v)·2v, for the direct form.
    denominator: f64,
}

impl Variance {
    fn new(v: f64) -> Variance {
        Variance {
            v,
            inv: 1.0 / v,
            ln_half_inv: (1.0 / (2.0 * v)).ln(),
            denominator: (1.0 / v).sinh() * 2.0 * v,
        }
    }
}

/// The longitudinal lobe of variance v (d'Eon et al. 2011), normalized so
/// that `∫ Mp cos θi dθi = 1`; for small v in log form, where I0 and sinh
/// overflow.
fn longitudinal(cos_i: f64, cos_o: f64, sin_i: f64, sin_o: f64, lobe: &Variance) -> f64 {
    let v = lobe.v;
    let a = cos_i * cos_o / v;
    let b = sin_i * sin_o / v;
    if v <= 0.1 {
        (log_i0(a) - b - lobe.inv + std::f64::consts::LN_2 + lobe.ln_half_inv).exp()
    } else {
        ((-b).exp() * i0(a)) / lobe.denominator
    }
}

/// The modified Bessel function I0, by its series.
fn i0(x: f64) -> f64 {
    let (mut sum, mut term, q) = (1.0, 1.0, x * x / 4.0);
    for i in 1..40 {
        term *= q / (i * i) as f64;
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    sum
}

/// ln I0(x), asymptotic for large x.
fn log_i0(x: f64) -> f64 {
    if x > 12.0 {
        x + 0.5 * (-(2.0 * PI).ln() + (1.0 / x).ln() + 1.0 / (8.0 * x))
    } else {
        i0(x).ln()
    }
}

/// The logistic distribution function of scale s.
fn logistic_cdf(x: f64, s: f64) -> f64 {
    1.0 / (1.0 + (-x / s).exp())
}

/// The logistic of scale s trimmed to [−π, π]: its distribution function
/// at −π, what it holds there, `cdf(π) − cdf(−π)`, and its inverse,
/// made once per fibre.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Trimmed {
    /// The scale.
    s: f64,
    at_minus_pi: f64,
    mass: f64,
    norm: f64,
    /// Whether s is wide enough for the factors of exp(−y/s) to stay
    /// normal numbers: each of them and of their partial products lies
    /// within e^(±8π/s) (the widest entry of `wrap`), held below e^700.
    factored: bool,
    /// exp(2πn/s) for n = −WRAPS..=WRAPS.
    wrap: [f64; 2 * WRAPS as usize + 1],
    /// exp(−2γo/s) at each interval end across the fibre.
    exit_o: [f64; ACROSS_INTERVALS + 1],
    /// exp(pπ/s) for the lobes p = 0, 1, 2.
    turn: [f64; 3],
}

impl Trimmed {
    fn new(s: f64) -> Trimmed {
        let mass = logistic_cdf(PI, s) - logistic_cdf(-PI, s);
        Trimmed {
            s,
            at_minus_pi: logistic_cdf(-PI, s),
            mass,
            norm: 1.0 / mass,
            factored: 8.0 * PI / s < 700.0,
            wrap: std::array::from_fn(|i| (2.0 * PI * (i as i32 - WRAPS) as f64 / s).exp()),
            exit_o: ACROSS.ends.map(|g| (-2.0 * g / s).exp()),
            turn: std::array::from_fn(|p| (p as f64 * PI / s).exp()),
        }
    }
}

/// Which period of 2π holds x: n with x − 2πn in [−π, π).
#[inline]
fn period(x: f64) -> f64 {
    ((x + PI) / (2.0 * PI)).floor()
}

impl Trimmed {
    /// The distribution function of the trimmed logistic repeated with
    /// period 2π, on the whole line: an integer per period plus the
    /// fraction within it, so that differences give the integral of the
    /// wrapped density between any two angles.
    fn periodic_cdf(&self, x: f64) -> f64 {
        let n = period(x);
        let y = x - 2.0 * PI * n;
        self.periodic_cdf_from(n, (-y / self.s).exp())
    }

    /// [`Self::periodic_cdf`] at an x of period n, from exp(−y/s) for
    /// y = x − 2πn, however that was made.
    #[inline]
    fn periodic_cdf_from(&self, n: f64, exp_minus_y: f64) -> f64 {
        n + (1.0 / (1.0 + exp_minus_y) - self.at_minus_pi) * self.norm
    }

    /// The logistic density on [−π, π], renormalized there.
    fn density(&self, x: f64) -> f64 {
        let s = self.s;
        let e = (-x.abs() / s).exp();
        e / (s * (1.0 + e) * (1.0 + e)) / self.mass
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use super::fibre_dir as dir;

    #[test]
    fn the_midpoints_across_the_fibre_mirror_and_their_weights_are_even_in_h() {
        // Each midpoint of the upper half is its mirror's negated to the
        // bit, so its Ap·cos γ is made once for both; and they are still
        // the intervals' midpoints.
        let n = &*ACROSS;
        let half = ACROSS_INTERVALS / 2;
        assert!(n.mirrored[half..].iter().all(|&m| m), "{:?}", n.mirrored);
        assert!(n.mirrored[..half].iter().all(|&m| !m));
        let dg = PI / ACROSS_INTERVALS as f64;
        for k in 0..ACROSS_INTERVALS {
            let m = -PI / 2.0 + (k as f64 + 0.5) * dg;
            assert!((n.sin_mid[k] - m.sin()).abs() < 1e-15, "{k}");
            assert!((n.cos_mid[k] - m.cos()).abs() < 1e-15, "{k}");
        }
        // Ap is even in h, to the bit, at every angle and absorption.
        let sigma = DVec3::new(0.9, 0.3, 0.05);
        for theta in [-1.2, -0.4, 0.0, 0.3, 1.4f64] {
            let o = Outgoing::new(theta.sin(), theta.cos());
            for &h in &n.sin_mid {
                assert_eq!(
                    attenuation(&o, h, sigma),
                    attenuation(&o, -h, sigma),
                    "θ {theta}, h {h}"
                );
            }
        }
    }

    /// ∫ S(wo, wi) cos θi dθi dφi over the sphere for the fibre averaged
    /// over h, by a product rule: midpoints in θ (fine, for narrow lobes)
    /// and φ.
    fn albedo(b: &HairBsdf, wo: DVec3, sigma_a: DVec3) -> DVec3 {
        super::sphere_midpoints(360, 180)
            .map(|(theta, phi, w)| b.eval_across(wo, dir(theta, phi), sigma_a) * w)
            .sum()
    }

    #[test]
    fn white_furnace_without_absorption_for_any_roughness() {
        let mut worst = 0.0f64;
        for &(bm, bn) in &[(0.2, 0.2), (0.3, 0.3), (0.5, 0.8), (0.8, 0.5), (1.0, 1.0)] {
            let b = HairBsdf::new(HairParams {
                beta_m: bm,
                beta_n: bn,
                alpha: 2f64.to_radians(),
            });
            for &theta_o in &[-1.0, -0.3, 0.0, 0.4, 1.2] {
                let a = albedo(&b, dir(theta_o, 0.7), DVec3::ZERO);
                for c in a.to_array() {
                    worst = worst.max((c - 1.0).abs());
                    assert!((c - 1.0).abs() < 1e-2, "β_m {bm}, β_n {bn}, θo {theta_o}: {c}");
                }
            }
        }
        eprintln!("white furnace: largest |albedo − 1| = {worst:.2e}");
    }

    #[test]
    fn absorption_only_removes_energy_and_the_lobe_energies_match_their_integrals() {
        let b = HairBsdf::new(HairParams::DEFAULT);
        let sigma = sigma_a_from_melanin(1.3, 0.0);
        let wo = dir(0.3, 0.2);
        let a = albedo(&b, wo, sigma);
        // Brown hair: less than white, blue absorbed most.
        assert!(a.max_element() < 1.0 && a.min_element() > 0.0, "{a}");
        assert!(a.x > a.y && a.y > a.z, "{a}");
        // Each lobe's energy is its Ap averaged over h (Mp and Np are
        // normalized): integrate lobe by lobe and compare.
        let (sin_o, cos_o) = (0.3f64.sin(), 0.3f64.cos());
        let mut want = DVec3::ZERO;
        let n = 2000;
        for k in 0..n {
            let h = -1.0 + (k as f64 + 0.5) * 2.0 / n as f64;
            let ap = attenuation(&Outgoing::new(sin_o, cos_o), h, sigma);
            want += (ap[0] + ap[1] + ap[2] + ap[3]) / n as f64;
        }
        assert!((a - want).abs().max_element() < 1e-2, "{a} vs {want}");
    }

    #[test]
    fn reciprocity_of_the_width_averaged_fibre_without_tilt() {
        // Chiang's model is reciprocal up to its cuticle tilt and η'
        // approximation; with α = 0 the R lobe is exactly symmetric.
        let b = HairBsdf::new(HairParams {
            beta_m: 0.4,
            beta_n: 0.4,
            alpha: 0.0,
        });
        let sigma = sigma_a_from_melanin(0.5, 0.2);
        for &(to, po, ti, pi) in &[(0.2, 0.1, -0.5, 2.0), (0.7, -1.0, 0.1, 0.4), (-0.3, 2.5, 0.6, -2.0)] {
            let (wo, wi) = (dir(to, po), dir(ti, pi));
            let (f, g) = (b.eval_across(wo, wi, sigma), b.eval_across(wi, wo, sigma));
            // S·cos θi is reciprocal as S(wo, wi) = S(wi, wo).
            let (s1, s2) = (f / ti.cos(), g / to.cos());
            let rel = ((s1 - s2).abs() / (s1.abs() + s2.abs()).max(DVec3::splat(1e-12))).max_element();
            assert!(rel < 0.1, "{s1} vs {s2}");
        }
    }

    #[test]
    fn energy_never_exceeds_one_and_reflectance_drives_colour() {
        let b = HairBsdf::new(HairParams::DEFAULT);
        for &theta_o in &[0.0, 0.8, -1.3] {
            let a = albedo(&b, dir(theta_o, -0.4), DVec3::ZERO);
            assert!(a.max_element() < 1.0 + 1e-2, "{a}");
        }
        // A blond reflectance gives little absorption, black a lot.
        let blond = sigma_a_from_reflectance(DVec3::new(0.8, 0.6, 0.35), 0.3);
        let back = reflectance_from_sigma_a(blond, 0.3);
        assert!(
            (back - DVec3::new(0.8, 0.6, 0.35)).abs().max_element() < 1e-12,
            "{back}"
        );
        let black = sigma_a_from_reflectance(DVec3::splat(0.02), 0.3);
        assert!(blond.max_element() < black.min_element());
        assert!((i0(0.0) - 1.0).abs() < 1e-15 && (i0(1.0) - 1.266_065_877_752_008).abs() < 1e-12);
        assert!((fresnel(1.0, 1.55) - 0.046_52).abs() < 1e-4);
    }

    #[test]
    fn matches_mitsuba_3s_hair_bsdf() {
        // Mitsuba 3.9.1's `hair` BSDF (scalar_rgb, eumelanin 1.3, roughness
        // 0.3 and 0.3, tilt 2°, η 1.55), evaluated by bench/peers/hair_bsdf.py
        // at (θo, φo, θi, φi) with its fibre along y; its offset h comes
        // from the camera direction, h = −cos φo. Mitsuba converts melanin
        // to RGB through its spectral model and works in f32: 1.5 %.
        let mitsuba: [([f64; 4], [f64; 3]); 5] = [
            ([0.3, 1.2, -0.4, 2.5], [0.004_201_973, 0.004_193_018, 0.004_191_809]),
            ([0.1, 0.9, -0.1, -2.0], [0.595_730_9, 0.306_717_7, 0.061_488_33]),
            ([0.5, 1.4, 0.2, -1.0], [4.605_131e-6, 5.510_616e-7, 1.795_955e-8]),
            ([-0.6, 0.6, 0.3, 1.0], [0.001_875_341, 4.715_083e-4, 1.823_147e-5]),
            ([0.0, 1.5, 0.0, 1.57], [0.127_281_3, 0.122_809_8, 0.121_472_0]),
        ];
        let b = HairBsdf::new(HairParams::DEFAULT);
        let sigma = sigma_a_from_melanin(1.3, 0.0);
        for ([to, po, ti, pi], want) in mitsuba {
            let got = b.eval(dir(to, po), dir(ti, pi), -po.cos(), sigma);
            for (g, w) in got.to_array().iter().zip(want) {
                assert!((g / w - 1.0).abs() < 0.015, "{to} {po} {ti} {pi}: {got} vs {want:?}");
            }
        }
    }
}

#[cfg(test)]
mod width_average {
    use super::*;

    /// `eval_across` against a 4,000-point midpoint average of `eval` over
    /// h, at random pairs of directions: the mean relative error over the
    /// pairs (in the green channel, brown hair) and the worst, relative to
    /// the value or 0.01, whichever is larger.
    fn errors(beta: f64) -> (f64, f64) {
        let b = HairBsdf::new(HairParams {
            beta_m: beta,
            beta_n: beta,
            ..HairParams::DEFAULT
        });
        let sigma = sigma_a_from_melanin(1.3, 0.0);
        let mut rng = crate::rng::Rng::keyed(17, 0);
        let dir = |a: f64, p: f64| DVec3::new(a.sin(), a.cos() * p.cos(), a.cos() * p.sin());
        let (mut worst, mut err, mut sum) = (0.0f64, 0.0, 0.0);
        for _ in 0..300 {
            let mut d = || dir((rng.uniform() - 0.5) * 2.5, (rng.uniform() - 0.5) * 2.0 * PI);
            let (wo, wi) = (d(), d());
            let n = 4000;
            let dense: f64 = (0..n)
                .map(|k| b.eval(wo, wi, -1.0 + (k as f64 + 0.5) * 2.0 / n as f64, sigma).y)
                .sum::<f64>()
                / n as f64;
            let got = b.eval_across(wo, wi, sigma).y;
            worst = worst.max((got - dense).abs() / dense.max(1e-2));
            err += (got - dense).abs();
            sum += dense;
        }
        (err / sum, worst)
    }

    #[test]
    fn the_average_across_the_width_matches_a_dense_one() {
        for (beta, mean, worst) in [(0.3, 0.006, 0.15), (0.2, 0.01, 0.4), (0.5, 0.004, 0.05)] {
            let (m, w) = errors(beta);
            assert!(m < mean && w < worst, "β {beta}: mean {m}, worst {w}");
        }
    }
}

#[cfg(test)]
mod factored {
    use super::*;

    /// Across a fibre, the logistic's distribution function taken in
    /// factors (exp(−φ/s)·exp(Φp/s)·exp(2πn/s), the exit factors made
    /// once per direction seen from) against the direct exp(−y/s), at
    /// random directions and absorptions, for roughnesses on both sides of
    /// where the factors would overflow.
    #[test]
    fn the_factored_distribution_function_is_the_direct_one() {
        let dir = |a: f64, p: f64| DVec3::new(a.sin(), a.cos() * p.cos(), a.cos() * p.sin());
        let mut rng = crate::rng::Rng::keyed(5, 0);
        for (beta_n, factored) in [
            (0.1, false),
            (0.15, true),
            (0.25, true),
            (0.3, true),
            (0.6, true),
            (1.0, true),
        ] {
            let b = HairBsdf::new(HairParams {
                beta_n,
                ..HairParams::DEFAULT
            });
            assert_eq!(b.trimmed.factored, factored, "β_n {beta_n}");
            let mut worst = 0.0f64;
            for _ in 0..2000 {
                let mut d = || dir((rng.uniform() - 0.5) * 3.1, (rng.uniform() - 0.5) * 2.0 * PI);
                let (wo, wi) = (d(), d());
                let sigma = sigma_a_from_melanin(3.0 * rng.uniform(), rng.uniform());
                let fast = b.seen_from(wo, sigma);
                let mut direct = b.seen_from(wo, sigma);
                assert_eq!(direct.scaled.is_some(), factored);
                direct.scaled = None;
                let (f, g) = (fast.eval(wi), direct.eval(wi));
                for c in 0..3 {
                    worst = worst.max((f[c] - g[c]).abs() / g[c].abs().max(1e-3));
                }
            }
            // Rounding apart, the two are one function: 2e-12 at worst
            // (β_n = 1, whose wide logistic leaves small differences of
            // its distribution function between interval ends), where
            // pelt's output is f32 and its promise 1e-6.
            assert!(worst < 1e-9, "β_n {beta_n}: worst relative difference {worst:e}");
        }
    }
}
