//! Dual scattering (Zinke, Yuksel, Weber and Keyser, *Dual Scattering
//! Approximation for Fast Multiple Scattering in Hair*, 2008): the light
//! that reaches a hair after scattering off other hairs, which single
//! scattering through a deep opacity map leaves out. Dense blond fur lit
//! from the side takes most of its light this way.
//!
//! The approximation splits it in two:
//! - **global**: light that crossed hairs on its way, each passing on the
//!   fraction `a_f` it scatters forward. With the map's optical depth τ
//!   toward the light, the number of hairs crossed is Poisson with mean τ
//!   (the fragments' coverages are the chances a ray hits them), so the
//!   light arriving after one or more forward scatterings is
//!   `d_f·(e^(−τ(1 − a_f)) − e^(−τ))`, against `e^(−τ)` unscattered. A deep
//!   shadow map, which keeps each hair's fragment, gives it exactly,
//!   `d_f·(Π(1 − (1 − a_f)·δα) − Π(1 − δα))`. It is shaded with the fibre's
//!   own lobes (the forward spread of its direction is not modelled).
//! - **local**: light scattered back toward the viewer by the hairs just
//!   around the one shaded, `d_b·f_back`, a lobe of the energy `A_b` of
//!   that series, toward the light's side of the azimuths and a Gaussian
//!   of mean `Δ_b` and deviation `σ_b` along the fibre's longitudinal
//!   half-angle.
//!
//! `a_f`, `a_b` (the fibre's energy scattered into the forward and backward
//! halves of the azimuths, for light arriving at longitudinal angle θ) and
//! the mean and deviation of θ_h in each, `α_f`, `β_f`, `α_b`, `β_b`, are
//! integrated from the fibre ([`crate::hair_bsdf`]) once per fibre, over θ
//! and over σ_a per colour channel (channels are independent given σ_a).
//! `A_b`, `Δ_b` and `σ_b` then follow in closed form (Zinke et al., eqs.
//! 22–25: the series of backscattering between hairs, to third order). The
//! density factors `d_f = d_b = 0.7` are the paper's.

use std::f64::consts::PI;

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use crate::hair_bsdf::{fibre_dir as dir, sphere_midpoints, HairBsdf, HairParams};

/// Zinke et al.'s forward and backward density factors.
pub const DENSITY: f64 = 0.7;

/// Incidence angles tabulated, uniform in θ over (−π/2, π/2).
const THETAS: usize = 16;
/// σ_a values tabulated, uniform in ln(1 + σ_a) up to [`SIGMA_MAX`].
const SIGMAS: usize = 12;
/// Beyond it a fibre passes nothing on forward (e^(−2·30) through it).
const SIGMA_MAX: f64 = 30.0;
/// The quadrature over outgoing directions: midpoints in θ and in φ.
const QUAD_THETA: usize = 48;
const QUAD_PHI: usize = 36;

/// What one fibre scatters, for one incidence angle and one σ_a.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Moments {
    /// Energy into the forward and backward halves of the azimuths.
    a_f: f64,
    a_b: f64,
    /// Mean and deviation of the longitudinal half-angle θ_h in each.
    alpha_f: f64,
    beta_f: f64,
    alpha_b: f64,
    beta_b: f64,
}

impl Moments {
    fn lerp(a: &Moments, b: &Moments, t: f64) -> Moments {
        let l = |x: f64, y: f64| x + (y - x) * t;
        Moments {
            a_f: l(a.a_f, b.a_f),
            a_b: l(a.a_b, b.a_b),
            alpha_f: l(a.alpha_f, b.alpha_f),
            beta_f: l(a.beta_f, b.beta_f),
            alpha_b: l(a.alpha_b, b.alpha_b),
            beta_b: l(a.beta_b, b.beta_b),
        }
    }
}

/// A fibre's dual-scattering tables.
#[derive(Clone, Debug, PartialEq)]
pub struct DualScattering {
    /// `THETAS × SIGMAS`, θ major.
    table: Vec<Moments>,
}

/// The local terms at one incidence angle, per colour channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Local {
    /// The fraction each hair passes on forward.
    pub a_f: DVec3,
    /// Total energy scattered back by the neighbourhood (Zinke's `A_b`).
    pub a_back: DVec3,
    /// Mean longitudinal half-angle of that backscatter (`Δ_b`).
    pub shift: DVec3,
    /// Its deviation (`σ_b`).
    pub width: DVec3,
}

fn theta_of(i: usize) -> f64 {
    -PI / 2.0 + (i as f64 + 0.5) * PI / THETAS as f64
}

fn sigma_of(j: usize) -> f64 {
    ((j as f64 / (SIGMAS - 1) as f64) * SIGMA_MAX.ln_1p()).exp_m1()
}

/// Of `nodes` nodes, the one at or below position `u` (in nodes, clamped
/// to the table) and the fraction toward the next.
fn node(u: f64, nodes: usize) -> (usize, f64) {
    let u = u.clamp(0.0, (nodes - 1) as f64);
    let i = (u as usize).min(nodes - 2);
    (i, u - i as f64)
}

/// The θ node at or below `theta` and the fraction toward the next.
fn grid(theta: f64) -> (usize, f64) {
    node((theta + PI / 2.0) / PI * THETAS as f64 - 0.5, THETAS)
}

/// The σ_a node at or below `sigma` and the fraction toward the next.
fn sigma_grid(sigma: f64) -> (usize, f64) {
    node(sigma.max(0.0).ln_1p() / SIGMA_MAX.ln_1p() * (SIGMAS - 1) as f64, SIGMAS)
}

/// The moments of light arriving from (θ_i, φ = 0), for three σ_a at once
/// (one per channel). By reciprocity the energy a beam from ω_i sends into
/// dω is the fibre's response toward ω_i to light from ω, times dω: the
/// fibre seen from the light, averaged across its width as the light sees
/// it, evaluated in every direction.
fn moments(bsdf: &HairBsdf, theta_i: f64, sigma_a: DVec3) -> [Moments; 3] {
    let seen = bsdf.seen_from(dir(theta_i, 0.0), sigma_a);
    // Per hemisphere (forward, backward): Σ e, Σ e·θh, Σ e·θh².
    let mut sums = [[DVec3::ZERO; 3]; 2];
    for (theta, phi, w) in sphere_midpoints(QUAD_THETA, QUAD_PHI) {
        let th = 0.5 * (theta + theta_i);
        let e = seen.eval(dir(theta, phi)) * w;
        // φ = π goes straight through the fibre: forward.
        let s = &mut sums[usize::from(phi.cos() >= 0.0)];
        s[0] += e;
        s[1] += e * th;
        s[2] += e * (th * th);
    }
    std::array::from_fn(|c| {
        let half = |s: &[DVec3; 3]| {
            let (e, m1, m2) = (s[0][c], s[1][c], s[2][c]);
            if e > 1e-12 {
                let mean = m1 / e;
                (e, mean, (m2 / e - mean * mean).max(0.0).sqrt())
            } else {
                (0.0, 0.0, 0.0)
            }
        };
        let (a_f, alpha_f, beta_f) = half(&sums[0]);
        let (a_b, alpha_b, beta_b) = half(&sums[1]);
        Moments {
            a_f,
            a_b,
            alpha_f,
            beta_f,
            alpha_b,
            beta_b,
        }
    })
}

impl DualScattering {
    /// The tables of the fibre of `params` (`bsdf`), made once per process
    /// for each distinct fibre and kept: a render's hair sources share them.
    pub fn of(params: HairParams, bsdf: &HairBsdf) -> &'static DualScattering {
        type Made = Vec<(HairParams, &'static DualScattering)>;
        static MADE: std::sync::Mutex<Made> = std::sync::Mutex::new(Vec::new());
        let mut made = MADE.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(&(_, d)) = made.iter().find(|(p, _)| *p == params) {
            return d;
        }
        let d: &'static DualScattering = Box::leak(Box::new(DualScattering::new(bsdf)));
        made.push((params, d));
        d
    }

    /// The tables of `bsdf`.
    pub fn new(bsdf: &HairBsdf) -> DualScattering {
        let packs = SIGMAS.div_ceil(3);
        let rows: Vec<Vec<Moments>> = (0..THETAS)
            .into_par_iter()
            .map(|i| {
                let mut row = vec![Moments::default(); packs * 3];
                for k in 0..packs {
                    let s = DVec3::from_array(std::array::from_fn(|c| sigma_of((3 * k + c).min(SIGMAS - 1))));
                    let m = moments(bsdf, theta_of(i), s);
                    row[3 * k..3 * k + 3].copy_from_slice(&m);
                }
                row.truncate(SIGMAS);
                row
            })
            .collect();
        DualScattering { table: rows.concat() }
    }

    /// The fibre's moments at incidence `theta` and absorption `sigma_a`,
    /// interpolated in θ and ln(1 + σ_a).
    fn at(&self, theta: f64, sigma_a: f64) -> Moments {
        let (i, fu) = grid(theta);
        let (j, fv) = sigma_grid(sigma_a);
        let m = |i: usize, j: usize| &self.table[i * SIGMAS + j];
        let lo = Moments::lerp(m(i, j), m(i, j + 1), fv);
        let hi = Moments::lerp(m(i + 1, j), m(i + 1, j + 1), fv);
        Moments::lerp(&lo, &hi, fu)
    }

    /// The local terms for light arriving at longitudinal angle `theta`
    /// (sin θ = the light's component along the fibre) with absorption
    /// `sigma_a`.
    pub fn local(&self, theta: f64, sigma_a: DVec3) -> Local {
        let per: [(f64, f64, f64, f64); 3] = std::array::from_fn(|c| {
            let m = self.at(theta, sigma_a[c]);
            let af = m.a_f.min(0.999);
            let (af2, ab) = (af * af, m.a_b);
            let ab2 = ab * ab;
            let ab3 = ab2 * ab;
            let q = 1.0 - af2;
            // Eqs. 22–25: backscattering once (A1) and three times (A3)
            // among hairs, each pass in and out forward-scattered.
            let a_back = ab * af2 / q + ab3 * af2 / (q * q * q);
            let shift =
                m.alpha_b * (1.0 - 2.0 * ab2 / (q * q)) + m.alpha_f * (2.0 * q * q + 4.0 * af2 * ab2) / (q * q * q);
            let (bf2, bb2) = (m.beta_f * m.beta_f, m.beta_b * m.beta_b);
            let den = ab + ab3 * (2.0 * m.beta_f + 3.0 * m.beta_b);
            let width = if den > 1e-12 {
                (1.0 + DENSITY * af2) * (ab * (2.0 * bf2 + bb2).sqrt() + ab3 * (2.0 * bf2 + 3.0 * bb2).sqrt()) / den
            } else {
                m.beta_b
            };
            (m.a_f, a_back, shift, width.max(1e-3))
        });
        Local {
            a_f: DVec3::from_array(per.map(|p| p.0)),
            a_back: DVec3::from_array(per.map(|p| p.1)),
            shift: DVec3::from_array(per.map(|p| p.2)),
            width: DVec3::from_array(per.map(|p| p.3)),
        }
    }
}

impl Local {
    /// The neighbourhood's backscatter toward `wo` of light from `wi` (both
    /// unit, away from the fibre, in its frame: fibre along x), in the
    /// fibre's units (radiance per unit irradiance from `wi`, `f·cos θi`):
    /// Zinke et al.'s `f_back = 2·A_b·g(θ_h − Δ_b, σ_b²) / (π cos² θ_d)`
    /// (their eq. 19), over the azimuths toward the light. As written, its
    /// energy `∫ f cos θo dω` is `4·A_b` (2/π over π of azimuth, and a unit
    /// Gaussian in θ_h is two in θo); the paper's comparison with path
    /// tracing was made with it, and so is pelt's (BENCHMARKS.md).
    pub fn back(&self, wo: DVec3, wi: DVec3) -> DVec3 {
        let (theta_o, theta_i) = (wo.x.clamp(-1.0, 1.0).asin(), wi.x.clamp(-1.0, 1.0).asin());
        // Toward the light's side: (1 + cos Δφ)/2 holds as much as the
        // paper's uniform back half of the azimuths, without the seam its
        // edge draws across a lit groom.
        let (po, pi) = (DVec2::new(wo.y, wo.z), DVec2::new(wi.y, wi.z));
        let cos_phi = po.dot(pi) / (po.length() * pi.length()).max(1e-12);
        let side = 0.5 * (1.0 + cos_phi.clamp(-1.0, 1.0));
        let th = 0.5 * (theta_o + theta_i);
        let cos_d = (0.5 * (theta_o - theta_i)).cos().max(1e-2);
        let g = |c: usize| {
            let (s, d) = (self.width[c], th - self.shift[c]);
            (-0.5 * d * d / (s * s)).exp() / (s * (2.0 * PI).sqrt())
        };
        self.a_back * DVec3::new(g(0), g(1), g(2)) * (2.0 * side * theta_i.cos() / (PI * cos_d * cos_d))
    }

    /// Of irradiance `e` with transmittance `t` (the map's, 1 without one),
    /// the part that reached the fibre after forward scattering through
    /// other hairs: `d_f·(t^(1 − a_f) − t)` times `e`.
    pub fn forward(&self, e: DVec3, t: f64) -> DVec3 {
        self.forward_through(e, t, None)
    }

    /// As [`Self::forward`], with `through` the transmittance when each hair
    /// crossed passes on `a_f` of what it meets, where the map knows it
    /// fragment by fragment ([`crate::shadow::DeepOpacityMap::seen_forward`]):
    /// `d_f·(through − t)` times `e`.
    pub fn forward_through(&self, e: DVec3, t: f64, through: Option<DVec3>) -> DVec3 {
        if let Some(through) = through {
            return e * (through - DVec3::splat(t)).max(DVec3::ZERO) * DENSITY;
        }
        if t >= 1.0 {
            return DVec3::ZERO;
        }
        let t = t.max(1e-300);
        let ln_t = t.ln();
        let through = DVec3::from_array(self.a_f.to_array().map(|af| ((1.0 - af.min(1.0)) * ln_t).exp() - t));
        e * through * DENSITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hair_bsdf::sigma_a_from_melanin;

    #[test]
    fn without_absorption_a_hair_scatters_all_it_receives_forward_or_back() {
        let b = HairBsdf::new(HairParams::DEFAULT);
        for &theta in &[-1.2, -0.4, 0.0, 0.3, 1.0] {
            let m = moments(&b, theta, DVec3::ZERO);
            let total = m[0].a_f + m[0].a_b;
            assert!((total - 1.0).abs() < 2e-2, "θ {theta}: a_f + a_b = {total}");
            // Forward is TT's, the larger share at normal incidence.
            if theta == 0.0 {
                assert!(m[0].a_f > m[0].a_b, "{m:?}");
            }
        }
    }

    #[test]
    fn absorption_takes_the_forward_share_first() {
        let b = HairBsdf::new(HairParams::DEFAULT);
        let clear = moments(&b, 0.2, DVec3::ZERO)[0];
        let brown = moments(&b, 0.2, sigma_a_from_melanin(1.3, 0.0))[0];
        assert!(brown.a_f < 0.5 * clear.a_f, "{brown:?} vs {clear:?}");
        // R, reflected at the cuticle, is not absorbed: most of the back
        // share stays.
        assert!(brown.a_b > 0.3 * clear.a_b, "{brown:?} vs {clear:?}");
    }

    #[test]
    fn the_tables_interpolate_their_own_nodes() {
        let b = HairBsdf::new(HairParams::DEFAULT);
        let d = DualScattering::new(&b);
        let (theta, sigma) = (theta_of(5), sigma_of(4));
        let direct = moments(&b, theta, DVec3::splat(sigma))[0];
        let table = d.at(theta, sigma);
        assert!((direct.a_f - table.a_f).abs() < 1e-12 && (direct.beta_b - table.beta_b).abs() < 1e-12);
    }

    #[test]
    fn the_backscatter_lobe_holds_four_times_its_energy_as_the_paper_writes_it() {
        // A narrow lobe about the mirror cone at normal incidence, where
        // cos θo = cos θ_d: ∫ f cos θo dω = 2/π · π · ∫ g(θ_h) dθo · A_b.
        let local = Local {
            a_f: DVec3::ZERO,
            a_back: DVec3::new(0.1, 0.2, 0.3),
            shift: DVec3::new(0.0, 0.02, -0.03),
            width: DVec3::splat(0.04),
        };
        let wi = dir(0.0, 0.0);
        let sum: DVec3 = sphere_midpoints(2000, 200)
            .map(|(theta, phi, w)| local.back(dir(theta, phi), wi) * (theta.cos() * w))
            .sum();
        for c in 0..3 {
            let want = 4.0 * local.a_back[c];
            assert!((sum[c] - want).abs() < 1e-2 * want, "channel {c}: {} vs {want}", sum[c]);
        }
        // Nothing toward the light's far side.
        assert_eq!(local.back(dir(0.0, PI), wi), DVec3::ZERO);
    }

    #[test]
    fn the_backscatter_of_real_fibres_is_a_fraction_of_what_arrives() {
        let b = HairBsdf::new(HairParams::DEFAULT);
        let d = DualScattering::new(&b);
        let mut last = f64::INFINITY;
        for eu in [0.3, 1.3, 8.0] {
            let l = d.local(0.2, sigma_a_from_melanin(eu, 0.0));
            // Melanin absorbs blue most: less is passed on and sent back.
            assert!(l.a_f.x >= l.a_f.y && l.a_f.y >= l.a_f.z, "eumelanin {eu}: {l:?}");
            assert!(
                l.a_back.x >= l.a_back.y && l.a_back.y >= l.a_back.z,
                "eumelanin {eu}: {l:?}"
            );
            assert!(
                l.a_back.x > 0.0 && l.a_back.x < 0.5 && l.a_back.x < last,
                "eumelanin {eu}: {l:?}"
            );
            last = l.a_back.x;
        }
    }

    #[test]
    fn forward_light_is_what_the_poisson_crossings_pass_on() {
        let local = Local {
            a_f: DVec3::new(0.0, 0.5, 1.0),
            a_back: DVec3::ZERO,
            shift: DVec3::ZERO,
            width: DVec3::ONE,
        };
        let tau: f64 = 2.0;
        let f = local.forward(DVec3::ONE, (-tau).exp());
        // Σ_{k≥1} P(k; τ) a_f^k = e^(−τ(1 − a_f)) − e^(−τ).
        assert!(f.x.abs() < 1e-15);
        assert!((f.y - DENSITY * ((-1.0f64).exp() - (-2.0f64).exp())).abs() < 1e-12);
        assert!((f.z - DENSITY * (1.0 - (-2.0f64).exp())).abs() < 1e-12);
        assert_eq!(local.forward(DVec3::ONE, 1.0), DVec3::ZERO);
    }
}
