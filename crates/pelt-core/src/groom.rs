//! Grooms: hair grown on a surface, one strand per index.
//!
//! [`Groom::grow`] builds hair k from `(seed, k)` alone, so a groom of m
//! hairs begins with exactly the n hairs of the same groom with count n < m.
//! That is what makes `--density K` a brute-force reference for
//! renormalization: the dense render contains the sparse one.

use std::f64::consts::TAU;

use glam::DVec3;

use crate::geometry::{any_perpendicular, Surface};
use crate::rng::Rng;
use crate::strand::{Look, Profile, Shading, Strand};

/// How a groom's hairs are shaped and coloured.
#[derive(Clone, Debug)]
pub struct GroomParams {
    /// Hairs at density 1.
    pub count: u64,
    /// Seed of every hair's random stream.
    pub seed: u64,
    /// Mean hair length, world units.
    pub length: f64,
    /// Relative length variation: `length · (1 + v·u)`, u uniform in [−1, 1].
    pub length_variation: f64,
    /// World-space width at the root.
    pub root_width: f64,
    /// World-space width at the tip.
    pub tip_width: f64,
    /// Polyline segments per hair.
    pub segments: u32,
    /// Unit direction hairs are combed toward, if any.
    pub comb: Option<DVec3>,
    /// 0: along the normal, 1: flat along the comb.
    pub comb_weight: f64,
    /// Random tilt of the root direction, radians.
    pub jitter: f64,
    /// How strongly hair bends toward `gravity_direction`.
    pub gravity: f64,
    /// Unit direction of gravity.
    pub gravity_direction: DVec3,
    /// Curl radius as a fraction of the hair length.
    pub curl: f64,
    /// Curl turns over the hair's length.
    pub curl_turns: f64,
    /// Linear albedo at the root.
    pub root_color: DVec3,
    /// Linear albedo at the tip.
    pub tip_color: DVec3,
    /// Relative per-hair brightness variation.
    pub color_variation: f64,
    /// Clump cell edge (world units); 0 for none.
    pub clump_size: f64,
    /// Width factor spread shared by the hairs of a clump.
    pub clump_width_variation: f64,
    /// How far (0 to 1) the hairs of a clump draw together toward its
    /// cell's centre line, growing as t² from root to tip.
    pub clump: f64,
    /// How the hairs are lit.
    pub shading: Shading,
    /// Their cross-section.
    pub profile: Profile,
    /// World velocity of every hair, for motion blur.
    pub velocity: DVec3,
}

/// Hair grown on one surface.
#[derive(Clone, Debug)]
pub struct Groom {
    /// Its name in messages and statistics.
    pub name: String,
    /// Index into the world's surfaces.
    pub surface: usize,
    /// How its hairs look.
    pub params: GroomParams,
}

impl Groom {
    /// Grows hair `k` into `out`.
    pub fn grow(&self, surface: &Surface, k: u64, out: &mut Strand) {
        let look = self.grow_shape(surface, k, out);
        self.dress(look, out.points.len(), out);
    }

    /// Hair `k`'s points into `out` (its other fields cleared), and what
    /// [`Groom::dress`] makes the rest from.
    pub fn grow_shape(&self, surface: &Surface, k: u64, out: &mut Strand) -> Look {
        let p = &self.params;
        let mut rng = Rng::keyed(p.seed, k);
        let root = surface.sample([rng.uniform(), rng.uniform(), rng.uniform()]);
        let n = root.normal;

        let mut dir = n;
        if let Some(comb) = p.comb {
            if let Some(along) = (comb - n * n.dot(comb)).try_normalize() {
                dir = n.lerp(along, p.comb_weight).try_normalize().unwrap_or(along);
            }
        }
        // Tilt by up to `jitter` radians, uniform over the cap's area.
        let e1 = any_perpendicular(dir);
        let e2 = dir.cross(e1);
        let tilt = p.jitter * rng.uniform().sqrt();
        let azimuth = TAU * rng.uniform();
        dir = dir * tilt.cos() + (e1 * azimuth.cos() + e2 * azimuth.sin()) * tilt.sin();

        let length = p.length * (1.0 + p.length_variation * rng.symmetric()).max(0.05);
        // Hairs rooted in one clump cell share a width factor.
        let clump = if p.clump_size > 0.0 && p.clump_width_variation > 0.0 {
            let c = (root.position / p.clump_size).floor();
            let key = crate::rng::mix64(c.x as i64 as u64)
                ^ crate::rng::mix64((c.y as i64 as u64).rotate_left(21))
                ^ crate::rng::mix64((c.z as i64 as u64).rotate_left(42));
            1.0 + p.clump_width_variation * Rng::keyed(p.seed ^ 0xc1c1, key).symmetric()
        } else {
            1.0
        };
        // Geometric clumping: the offset that draws this hair's tip toward
        // the centre of its clump cell, across the surface (along it, the
        // hair keeps its length).
        let pull = if p.clump_size > 0.0 && p.clump > 0.0 {
            let centre = ((root.position / p.clump_size).floor() + DVec3::splat(0.5)) * p.clump_size;
            let to = centre - root.position;
            (to - n * n.dot(to)) * p.clump
        } else {
            DVec3::ZERO
        };
        let brightness = (1.0 + p.color_variation * rng.symmetric()).max(0.0);
        let phase = TAU * rng.uniform();
        let (c1, c2) = {
            let a = any_perpendicular(dir);
            (a, dir.cross(a))
        };

        out.clear();
        let segs = p.segments as usize;
        let step = length / segs as f64;
        let mut spine = root.position;
        let mut d = dir;
        for i in 0..=segs {
            let t = i as f64 / segs as f64;
            if i > 0 {
                d = (d + p.gravity_direction * (p.gravity / segs as f64))
                    .try_normalize()
                    .unwrap_or(d);
                spine += d * step;
            }
            // Curl: a helix about the initial direction whose radius ramps
            // up from the root, so the root stays on the surface.
            let radius = p.curl * length * (t / 0.25).min(1.0);
            let angle = TAU * p.curl_turns * t + phase;
            let offset = (c1 * angle.cos() + c2 * angle.sin() - c1 * phase.cos() - c2 * phase.sin()) * radius;
            out.points.push(if p.clump > 0.0 {
                spine + offset + pull * (t * t)
            } else {
                spine + offset
            });
        }
        Look {
            from: clump.to_bits(),
            factor: brightness,
        }
    }

    /// The widths, colours and velocity of a strand of `n` points that
    /// [`Groom::grow_shape`] grew, into `out` (its points are left alone).
    pub fn dress(&self, look: Look, n: usize, out: &mut Strand) {
        let p = &self.params;
        let clump = f64::from_bits(look.from);
        let segs = n.saturating_sub(1);
        out.widths.clear();
        out.colors.clear();
        out.velocity = p.velocity;
        for i in 0..n {
            let t = i as f64 / segs as f64;
            out.widths
                .push((p.root_width + (p.tip_width - p.root_width) * t) * clump);
            out.colors.push(p.root_color.lerp(p.tip_color, t) * look.factor);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Shape, Sphere};

    fn groom() -> (Surface, Groom) {
        let s = Surface::new(
            "ball".into(),
            [0.5; 3],
            Shape::Sphere(Sphere {
                center: DVec3::ZERO,
                radius: 1.0,
                tessellation: 16,
            }),
        );
        let params = GroomParams {
            count: 100,
            seed: 9,
            length: 0.5,
            length_variation: 0.0,
            root_width: 0.01,
            tip_width: 0.002,
            segments: 6,
            comb: None,
            comb_weight: 0.0,
            jitter: 0.0,
            gravity: 0.0,
            gravity_direction: -DVec3::Y,
            curl: 0.0,
            curl_turns: 2.0,
            root_color: DVec3::ONE,
            tip_color: DVec3::ZERO,
            color_variation: 0.0,
            clump_size: 0.0,
            clump: 0.0,
            clump_width_variation: 0.0,
            shading: Shading::MATTE,
            profile: Profile::Ribbon,
            velocity: DVec3::ZERO,
        };
        (
            s,
            Groom {
                name: "g".into(),
                surface: 0,
                params,
            },
        )
    }

    #[test]
    fn straight_hair_grows_along_the_normal_with_its_length() {
        let (s, g) = groom();
        let mut h = Strand::default();
        g.grow(&s, 3, &mut h);
        assert_eq!(h.points.len(), 7);
        let root = h.points[0];
        assert!((root.length() - 1.0).abs() < 1e-12);
        let tip = *h.points.last().unwrap();
        assert!((tip - root * 1.5).length() < 1e-9, "{tip} {root}");
        assert!((h.widths[6] - 0.002).abs() < 1e-15);
        assert_eq!(h.colors[6], DVec3::ZERO);
    }

    #[test]
    fn clumping_draws_tips_to_their_cell_centre_and_keeps_roots() {
        let (s, mut g) = groom();
        g.params.clump_size = 0.5;
        let (mut plain, mut clumped) = (Strand::default(), Strand::default());
        let mut shrink = Vec::new();
        for k in 0..200 {
            g.params.clump = 0.0;
            g.grow(&s, k, &mut plain);
            g.params.clump = 0.8;
            g.grow(&s, k, &mut clumped);
            let root = plain.points[0];
            assert_eq!(clumped.points[0], root, "the root stays on the surface");
            let n = root.normalize();
            let centre = ((root / 0.5).floor() + DVec3::splat(0.5)) * 0.5;
            // Distance to the centre across the surface (normal part removed).
            let across = |p: DVec3| {
                let d = centre - p;
                (d - n * n.dot(d)).length()
            };
            let (tp, tc) = (*plain.points.last().unwrap(), *clumped.points.last().unwrap());
            // Exactly 20 % of the way left at the tip (t = 1, clump 0.8).
            assert!(
                (across(tc) - 0.2 * across(tp)).abs() < 1e-9,
                "{} {}",
                across(tc),
                across(tp)
            );
            shrink.push(across(tc) / across(tp).max(1e-12));
        }
        assert!(shrink.iter().all(|&r| r < 0.2 + 1e-6));
    }

    #[test]
    fn hair_k_depends_only_on_seed_and_k() {
        let (s, g) = groom();
        let (mut a, mut b) = (Strand::default(), Strand::default());
        g.grow(&s, 42, &mut a);
        let mut other = g.clone();
        other.params.count = 1_000_000;
        other.grow(&s, 42, &mut b);
        assert_eq!(a.points, b.points);
        g.grow(&s, 43, &mut b);
        assert_ne!(a.points, b.points);
    }

    #[test]
    fn gravity_bends_toward_its_direction() {
        let (s, mut g) = groom();
        g.params.gravity = 1.0;
        let mut h = Strand::default();
        for k in 0..20 {
            g.grow(&s, k, &mut h);
            let spine = *h.points.last().unwrap() - h.points[0];
            let straight = h.points[0] * 0.5;
            assert!(spine.y < straight.y + 1e-12);
        }
    }
}
