//! Particles: the other unresolved object. Each is a disc facing the
//! camera (the silhouette of a small sphere), with a world radius, an
//! albedo, an opacity and a velocity.
//!
//! A [`ParticleSource`] makes particle k from `(seed, k)` alone, as a groom
//! makes hair k, so a source of m particles begins with exactly the n of
//! the same source with count n < m, and `--density K` is a brute-force
//! reference for renormalization. Point files (PLY, CSV) give their points
//! in order; at a density above 1, copy c > 0 of point i lies at a random
//! offset keyed by `(seed, i, c)`.

use std::f64::consts::{PI, TAU};

use glam::DVec3;

use crate::geometry::Surface;
use crate::rng::Rng;
use crate::scene::RadiusDistribution;
use crate::strand::Contrast;

/// One particle at time 0 of the shutter's clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Particle {
    /// Centre, world space, at time 0.
    pub center: DVec3,
    /// World radius.
    pub radius: f64,
    /// Linear albedo.
    pub albedo: DVec3,
    /// Fraction of light it stops where it covers.
    pub opacity: f64,
    /// World velocity, units per unit of time.
    pub velocity: DVec3,
}

/// Where an emitter's particles are.
#[derive(Clone, Debug, PartialEq)]
pub enum Volume {
    /// Uniform in the axis-aligned box.
    Box {
        /// Lower corner.
        min: DVec3,
        /// Upper corner.
        max: DVec3,
    },
    /// Uniform in a ball.
    Ball {
        /// Its centre.
        center: DVec3,
        /// Its radius.
        radius: f64,
    },
    /// Uniform over a surface's area, up to `height` above it.
    Surface {
        /// Index into the world's surfaces.
        surface: usize,
        /// Largest distance along the normal.
        height: f64,
    },
}

/// How radii spread around a median.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadiusLaw {
    /// The median radius, world units.
    pub radius: f64,
    /// The law.
    pub distribution: RadiusDistribution,
    /// Its spread (see [`RadiusDistribution`]).
    pub spread: f64,
}

impl RadiusLaw {
    fn draw(&self, rng: &mut Rng) -> f64 {
        match self.distribution {
            RadiusDistribution::Constant => self.radius,
            RadiusDistribution::Uniform => self.radius * (1.0 + self.spread * rng.symmetric()).max(1e-6),
            RadiusDistribution::Lognormal => self.radius * (self.spread * normal(rng)).exp(),
        }
    }

    /// The largest radius the law gives (for bounds): lognormal draws are
    /// cut at 6σ, which Box–Muller with 53-bit uniforms never exceeds by much.
    pub fn max(&self) -> f64 {
        match self.distribution {
            RadiusDistribution::Constant => self.radius,
            RadiusDistribution::Uniform => self.radius * (1.0 + self.spread),
            RadiusDistribution::Lognormal => self.radius * (8.6 * self.spread).exp(),
        }
    }
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut Rng) -> f64 {
    let u = 1.0 - rng.uniform(); // (0, 1]
    let v = rng.uniform();
    (-2.0 * u.ln()).sqrt() * (TAU * v).cos()
}

/// A uniform point of the unit ball.
fn in_unit_ball(rng: &mut Rng) -> DVec3 {
    let z = rng.symmetric();
    let phi = TAU * rng.uniform();
    let r = rng.uniform().cbrt();
    let s = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(s * phi.cos(), s * phi.sin(), z) * r
}

/// Particles from an emitter.
#[derive(Clone, Debug, PartialEq)]
pub struct Emitted {
    /// Particles at density 1.
    pub count: u64,
    /// Seed of the particles' random streams.
    pub seed: u64,
    /// Where they are.
    pub volume: Volume,
    /// Their radii.
    pub radius: RadiusLaw,
    /// Their albedo.
    pub albedo: DVec3,
    /// Relative per-particle brightness variation.
    pub color_variation: f64,
    /// Their opacity.
    pub opacity: f64,
    /// The velocity field: constant ...
    pub velocity: DVec3,
    /// ... plus a uniform draw from the ball of this radius.
    pub velocity_jitter: f64,
}

/// Particles read from a point file and placed in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportedPoints {
    /// Centres at time 0, world space.
    pub positions: Vec<DVec3>,
    /// Radius per point (world units).
    pub radii: Vec<f32>,
    /// Albedo per point, or one for all.
    pub albedo: Vec<[f32; 3]>,
    /// Opacity per point, or one for all.
    pub opacity: Vec<f32>,
    /// Velocity per point (world units), or one for all.
    pub velocity: Vec<[f32; 3]>,
    /// Copies at density > 1 lie within this distance of their point.
    pub spread: f64,
    /// Seed of the copies' offsets and of the brightness variation.
    pub seed: u64,
    /// Relative per-particle brightness variation.
    pub color_variation: f64,
    /// Added to every velocity (the scene's `velocity_jitter`).
    pub velocity_jitter: f64,
}

/// `v[i]`, or `v[0]` when the attribute is one for all.
fn per_point<T: Copy>(v: &[T], i: usize) -> T {
    v[if v.len() == 1 { 0 } else { i }]
}

fn f3(a: [f32; 3]) -> DVec3 {
    DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

/// Where particles come from, and what they emit.
#[derive(Clone, Debug, PartialEq)]
pub enum ParticleKind {
    /// An emitter.
    Emitted(Emitted),
    /// A point file.
    Points(ImportedPoints),
}

/// A named set of particles.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleSource {
    /// Its name in messages and statistics.
    pub name: String,
    /// Emitter or file.
    pub kind: ParticleKind,
    /// Radiance each particle emits, added to what it reflects.
    pub emission: DVec3,
}

impl ParticleSource {
    /// Particles at density 1.
    pub fn count(&self) -> u64 {
        match &self.kind {
            ParticleKind::Emitted(e) => e.count,
            ParticleKind::Points(p) => p.positions.len() as u64,
        }
    }

    /// Particle `k`, from `(seed, k)` alone.
    pub fn particle(&self, surfaces: &[Surface], k: u64) -> Particle {
        self.particle_with(surfaces, k, Contrast::NONE)
    }

    /// [`ParticleSource::particle`] with its brightness variation narrowed
    /// by `contrast`, as renormalization narrows it.
    pub fn particle_with(&self, surfaces: &[Surface], k: u64, contrast: Contrast) -> Particle {
        match &self.kind {
            ParticleKind::Emitted(e) => {
                let mut rng = Rng::keyed(e.seed, k);
                let center = match &e.volume {
                    Volume::Box { min, max } => {
                        let u = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform());
                        *min + (*max - *min) * u
                    }
                    Volume::Ball { center, radius } => *center + in_unit_ball(&mut rng) * *radius,
                    Volume::Surface { surface, height } => {
                        let s = surfaces[*surface].sample([rng.uniform(), rng.uniform(), rng.uniform()]);
                        s.position + s.normal * (height * rng.uniform())
                    }
                };
                let radius = e.radius.draw(&mut rng);
                let brightness = contrast.narrow((1.0 + e.color_variation * rng.symmetric()).max(0.0));
                let velocity = e.velocity + in_unit_ball(&mut rng) * e.velocity_jitter;
                Particle {
                    center,
                    radius,
                    albedo: e.albedo * brightness,
                    opacity: e.opacity,
                    velocity,
                }
            }
            ParticleKind::Points(p) => {
                let n = p.positions.len() as u64;
                let (i, copy) = ((k % n) as usize, k / n);
                let mut rng = Rng::keyed2(p.seed, i as u64, copy);
                let offset = if copy == 0 {
                    DVec3::ZERO
                } else {
                    in_unit_ball(&mut rng) * p.spread
                };
                let brightness = contrast.narrow((1.0 + p.color_variation * rng.symmetric()).max(0.0));
                let jitter = in_unit_ball(&mut rng) * p.velocity_jitter;
                Particle {
                    center: p.positions[i] + offset,
                    radius: per_point(&p.radii, i) as f64,
                    albedo: f3(per_point(&p.albedo, i)) * brightness,
                    opacity: per_point(&p.opacity, i) as f64,
                    velocity: f3(per_point(&p.velocity, i)) + jitter,
                }
            }
        }
    }

    /// World bounds of every particle's centre at time 0, padded by the
    /// largest radius (for framing).
    pub fn bounds(&self, surfaces: &[Surface]) -> (DVec3, DVec3) {
        let (lo, hi, r) = match &self.kind {
            ParticleKind::Emitted(e) => {
                let (lo, hi) = match &e.volume {
                    Volume::Box { min, max } => (*min, *max),
                    Volume::Ball { center, radius } => (*center - *radius, *center + *radius),
                    Volume::Surface { surface, height } => {
                        let (lo, hi) = surfaces[*surface].bounds();
                        (lo - *height, hi + *height)
                    }
                };
                (lo, hi, e.radius.max())
            }
            ParticleKind::Points(p) => {
                let (lo, hi) = crate::geometry::point_bounds(&p.positions);
                let r = p.radii.iter().fold(0.0f32, |a, &b| a.max(b)) as f64;
                (lo - p.spread, hi + p.spread, r)
            }
        };
        (lo - r, hi + r)
    }
}

/// The mean spacing of `n` points spread over the box `(lo, hi)`: the
/// default `spread` of a point file's copies. Flat boxes count only
/// their extended axes.
pub fn mean_spacing(lo: DVec3, hi: DVec3, n: usize) -> f64 {
    let e = (hi - lo).max(DVec3::ZERO);
    let diag = e.length();
    if n == 0 || diag <= 0.0 || !diag.is_finite() {
        return 0.0;
    }
    let axes: Vec<f64> = e.to_array().into_iter().filter(|&x| x > 1e-9 * diag).collect();
    let measure: f64 = axes.iter().product();
    (measure / n as f64).powf(1.0 / axes.len() as f64)
}

/// Mean radiance of a diffuse sphere's disc, per unit albedo and
/// irradiance, at phase angle α (light and eye directions from the
/// particle, `cos_phase = l·e`): `(2/3π)(sin α + (π − α) cos α)`. It is
/// 2/3 seen from the light, 0 from behind, and it scatters all it
/// receives: ∫ over directions of it equals π, as a flat Lambertian
/// surface's `cos` does.
pub fn lambert_sphere_phase(cos_phase: f64) -> f64 {
    let c = cos_phase.clamp(-1.0, 1.0);
    let a = c.acos();
    2.0 / (3.0 * PI) * (a.sin() + (PI - a) * c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sphere_phase_law_conserves_energy() {
        assert!((lambert_sphere_phase(1.0) - 2.0 / 3.0).abs() < 1e-15);
        assert!(lambert_sphere_phase(-1.0).abs() < 1e-15);
        // ∫ Φ dΩ over the sphere of view directions = π (the π-less
        // convention of `Lighting::lambert`, where a flat surface facing
        // the light returns albedo · E).
        let n = 200_000;
        let integral: f64 = (0..n)
            .map(|i| {
                let a = PI * (i as f64 + 0.5) / n as f64;
                lambert_sphere_phase(a.cos()) * a.sin() * TAU * PI / n as f64
            })
            .sum();
        assert!((integral - PI).abs() < 1e-6, "{integral}");
    }

    fn emitter(volume: Volume, radius: RadiusLaw) -> ParticleSource {
        ParticleSource {
            name: "p".into(),
            kind: ParticleKind::Emitted(Emitted {
                count: 20_000,
                seed: 9,
                volume,
                radius,
                albedo: DVec3::ONE,
                color_variation: 0.5,
                opacity: 1.0,
                velocity: DVec3::new(1.0, 0.0, 0.0),
                velocity_jitter: 0.5,
            }),
            emission: DVec3::ZERO,
        }
    }

    /// An emitter filling a ball with discs of lognormal radii.
    fn ball_emitter(center: DVec3, radius: f64) -> ParticleSource {
        let law = RadiusLaw {
            radius: 0.01,
            distribution: RadiusDistribution::Lognormal,
            spread: 0.3,
        };
        emitter(Volume::Ball { center, radius }, law)
    }

    #[test]
    fn a_particles_brightness_variation_is_narrowed_as_asked_and_nothing_else() {
        let ball = ball_emitter(DVec3::ZERO, 1.0);
        let k = 15f64.sqrt().recip();
        for i in 0..500 {
            let (p, q) = (ball.particle(&[], i), ball.particle_with(&[], i, Contrast::keep(k)));
            // Albedo 1: the albedo is the brightness factor.
            assert!((q.albedo.x - (1.0 + k * (p.albedo.x - 1.0))).abs() < 1e-15);
            assert_eq!(Particle { albedo: p.albedo, ..q }, p);
            assert_eq!(ball.particle_with(&[], i, Contrast::keep(1.0)), p);
        }
    }

    #[test]
    fn emitters_fill_their_volume_uniformly_and_depend_only_on_k() {
        let ball = ball_emitter(DVec3::new(1.0, 2.0, 3.0), 2.0);
        let n = 20_000;
        let ps: Vec<Particle> = (0..n).map(|k| ball.particle(&[], k)).collect();
        // Uniform in a ball: E|x − c|² = 3R²/5; all inside.
        let m2: f64 = ps
            .iter()
            .map(|p| (p.center - DVec3::new(1.0, 2.0, 3.0)).length_squared())
            .sum::<f64>()
            / n as f64;
        assert!((m2 - 0.6 * 4.0).abs() < 0.05, "{m2}");
        assert!(ps
            .iter()
            .all(|p| (p.center - DVec3::new(1.0, 2.0, 3.0)).length() <= 2.0));
        // Lognormal radii: the median is `radius`, E ln r = ln radius, sd 0.3.
        let logs: Vec<f64> = ps.iter().map(|p| (p.radius / 0.01).ln()).collect();
        let mean = logs.iter().sum::<f64>() / n as f64;
        let sd = (logs.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!(mean.abs() < 0.01 && (sd - 0.3).abs() < 0.01, "{mean} {sd}");
        // Velocity: constant plus a ball of 0.5, whose mean is 0.
        let vx = ps.iter().map(|p| p.velocity.x).sum::<f64>() / n as f64;
        assert!((vx - 1.0).abs() < 0.01, "{vx}");
        assert!(ps.iter().all(|p| (p.velocity - DVec3::X).length() <= 0.5 + 1e-12));
        // Particle k is the same whatever else is drawn.
        assert_eq!(ball.particle(&[], 1234), ps[1234]);
    }

    #[test]
    fn point_copies_stay_within_their_spread() {
        let src = ParticleSource {
            name: "f".into(),
            kind: ParticleKind::Points(ImportedPoints {
                positions: vec![DVec3::ZERO, DVec3::X],
                radii: vec![0.1],
                albedo: vec![[1.0, 0.5, 0.25]],
                opacity: vec![1.0],
                velocity: vec![[0.0; 3]],
                spread: 0.2,
                seed: 1,
                color_variation: 0.0,
                velocity_jitter: 0.0,
            }),
            emission: DVec3::ZERO,
        };
        assert_eq!(src.particle(&[], 0).center, DVec3::ZERO);
        assert_eq!(src.particle(&[], 1).center, DVec3::X);
        for k in 2..200 {
            let p = src.particle(&[], k);
            let home = if k % 2 == 0 { DVec3::ZERO } else { DVec3::X };
            assert!((p.center - home).length() <= 0.2 + 1e-12);
            assert_eq!(p.albedo, DVec3::new(1.0, 0.5, 0.25));
        }
    }

    #[test]
    fn mean_spacing_counts_only_extended_axes() {
        assert!((mean_spacing(DVec3::ZERO, DVec3::splat(2.0), 8) - 1.0).abs() < 1e-12);
        assert!((mean_spacing(DVec3::ZERO, DVec3::new(2.0, 2.0, 0.0), 16) - 0.5).abs() < 1e-12);
        assert_eq!(mean_spacing(DVec3::ZERO, DVec3::ZERO, 5), 0.0);
    }
}
