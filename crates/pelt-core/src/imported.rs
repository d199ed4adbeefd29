//! Imported strands: hair read from a file, as a hair source beside grooms.
//!
//! Guides come from a strand file (`pelt-strands`), placed by the scene's
//! transform. Follow hairs, which TressFX projects ask for, are grown
//! around each guide: follow hair k of guide g depends only on
//! `(seed, g, k)`. Hair numbering interleaves guides first — hair h is
//! follow `h / G` of guide `h % G`, follow 0 being the guide itself — so a
//! larger count (`--density`) only ever adds hairs.

use std::f64::consts::TAU;

use glam::{DMat3, DVec3};

use crate::geometry::any_perpendicular;
use crate::rng::Rng;
use crate::strand::{Look, Profile, Shading, Strand};

/// An affine placement: scale, then rotate, then translate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// Per-axis scale (negative mirrors).
    pub scale: DVec3,
    /// Rotation matrix (applied after scaling).
    pub rotation: DMat3,
    /// Translation, applied last.
    pub translate: DVec3,
}

impl Placement {
    /// Rotation from XYZ Euler angles in degrees: about x, then y, then z.
    pub fn new(scale: DVec3, rotate_degrees: DVec3, translate: DVec3) -> Self {
        let r = rotate_degrees * (std::f64::consts::PI / 180.0);
        let rotation = DMat3::from_rotation_z(r.z) * DMat3::from_rotation_y(r.y) * DMat3::from_rotation_x(r.x);
        Placement {
            scale,
            rotation,
            translate,
        }
    }

    /// Places a point of the file in the world.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.rotation * (p * self.scale) + self.translate
    }

    /// Places a vector of the file (a velocity): scaled and turned, not moved.
    pub fn apply_vector(&self, v: DVec3) -> DVec3 {
        self.rotation * (v * self.scale)
    }

    /// How lengths scale on average: widths follow this.
    pub fn length_scale(&self) -> f64 {
        (self.scale.x * self.scale.y * self.scale.z).abs().cbrt()
    }
}

/// Follow hairs grown around each guide.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Follow {
    /// Follow hairs per guide at density 1.
    pub count: u32,
    /// Offsets are uniform over a disc of this radius at the root.
    pub radius: f64,
    /// The offset grows to `radius · (1 + tip_spread)` at the tip.
    pub tip_spread: f64,
}

/// Strands from a file, ready to render.
#[derive(Clone, Debug)]
pub struct ImportedStrands {
    /// Its name in messages and statistics.
    pub name: String,
    /// Guide points in world space.
    pub points: Vec<DVec3>,
    /// Guide g is `points[offsets[g]..offsets[g + 1]]`.
    pub offsets: Vec<usize>,
    /// World width per point.
    pub widths: Vec<f64>,
    /// Linear albedo per point.
    pub colors: Vec<DVec3>,
    /// Follow hairs grown around each guide.
    pub follow: Follow,
    /// Relative per-hair brightness variation.
    pub color_variation: f64,
    /// Seed of the follow hairs' random streams.
    pub seed: u64,
    /// How the hairs are lit.
    pub shading: Shading,
    /// Their cross-section.
    pub profile: Profile,
    /// World velocity of every strand, for motion blur.
    pub velocity: DVec3,
}

impl ImportedStrands {
    /// Number of guide strands in the file.
    pub fn guides(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Hairs at density 1: the guides and their follow hairs.
    pub fn count(&self) -> u64 {
        self.guides() as u64 * (1 + self.follow.count as u64)
    }

    /// Grows hair `h` into `out`.
    pub fn grow(&self, h: u64, out: &mut Strand) {
        let look = self.grow_shape(h, out);
        self.dress(look, out.points.len(), out);
    }

    /// Hair `h`'s points into `out` (its other fields cleared), and what
    /// [`ImportedStrands::dress`] makes the rest from.
    pub fn grow_shape(&self, h: u64, out: &mut Strand) -> Look {
        let g = (h % self.guides() as u64) as usize;
        let k = h / self.guides() as u64;
        let (a, z) = (self.offsets[g], self.offsets[g + 1]);
        let pts = &self.points[a..z];
        out.clear();
        let mut rng = Rng::keyed2(self.seed, g as u64, k);
        let brightness = (1.0 + self.color_variation * rng.symmetric()).max(0.0);
        let offset = if k == 0 {
            DVec3::ZERO
        } else {
            // A point of the disc perpendicular to the root's direction.
            let t = (pts[1] - pts[0]).try_normalize().unwrap_or(DVec3::Y);
            let e1 = any_perpendicular(t);
            let e2 = t.cross(e1);
            let (r, phi) = (self.follow.radius * rng.uniform().sqrt(), TAU * rng.uniform());
            (e1 * phi.cos() + e2 * phi.sin()) * r
        };
        if offset == DVec3::ZERO {
            // The guide itself: no spread to grade along it.
            out.points.extend_from_slice(pts);
            return Look {
                from: a as u64,
                factor: brightness,
            };
        }
        // Arc-length fraction along the guide, for the tip spread.
        let total: f64 = pts.windows(2).map(|w| (w[1] - w[0]).length()).sum::<f64>().max(1e-300);
        let mut run = 0.0;
        for (i, &p) in pts.iter().enumerate() {
            if i > 0 {
                run += (p - pts[i - 1]).length();
            }
            let t = run / total;
            out.points.push(p + offset * (1.0 + self.follow.tip_spread * t));
        }
        Look {
            from: a as u64,
            factor: brightness,
        }
    }

    /// The widths, colours and velocity of a strand of `n` points that
    /// [`ImportedStrands::grow_shape`] grew, into `out` (its points are
    /// left alone).
    pub fn dress(&self, look: Look, n: usize, out: &mut Strand) {
        let a = look.from as usize;
        out.widths.clear();
        out.colors.clear();
        out.velocity = self.velocity;
        for i in 0..n {
            out.widths.push(self.widths[a + i]);
            out.colors.push(self.colors[a + i] * look.factor);
        }
    }

    /// Bounds of the guides, padded by the follow hairs' reach.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let pad = DVec3::splat(if self.follow.count > 0 {
            self.follow.radius * (1.0 + self.follow.tip_spread)
        } else {
            0.0
        });
        let (lo, hi) = crate::geometry::point_bounds(&self.points);
        (lo - pad, hi + pad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_guides(follow: u32) -> ImportedStrands {
        let points = vec![DVec3::ZERO, DVec3::Y, DVec3::X, DVec3::X + DVec3::Y * 2.0];
        ImportedStrands {
            name: "t".into(),
            points,
            offsets: vec![0, 2, 4],
            widths: vec![0.01; 4],
            colors: vec![DVec3::ONE; 4],
            follow: Follow {
                count: follow,
                radius: 0.1,
                tip_spread: 1.0,
            },
            color_variation: 0.0,
            seed: 5,
            shading: Shading::MATTE,
            profile: Profile::Ribbon,
            velocity: DVec3::ZERO,
        }
    }

    #[test]
    fn guides_come_first_then_followers() {
        let s = two_guides(3);
        assert_eq!(s.count(), 8);
        let mut h = Strand::default();
        s.grow(1, &mut h);
        assert_eq!(h.points, vec![DVec3::X, DVec3::X + DVec3::Y * 2.0]);
        // A follower of guide 0: its root within the radius, perpendicular
        // to the guide, and its tip offset twice as far (tip_spread 1).
        s.grow(2, &mut h);
        let root = h.points[0];
        assert!(root.length() <= 0.1 + 1e-12 && root.y.abs() < 1e-12);
        let tip_offset = h.points[1] - DVec3::Y;
        assert!((tip_offset - root * 2.0).length() < 1e-12);
    }

    #[test]
    fn follow_hairs_depend_only_on_seed_guide_and_index() {
        let (a, b) = (two_guides(3), two_guides(40));
        let (mut x, mut y) = (Strand::default(), Strand::default());
        for h in 0..8 {
            a.grow(h, &mut x);
            b.grow(h, &mut y);
            assert_eq!(x.points, y.points);
        }
    }

    #[test]
    fn placement_scales_rotates_then_translates() {
        let p = Placement::new(DVec3::splat(2.0), DVec3::new(0.0, 0.0, 90.0), DVec3::new(0.0, 0.0, 1.0));
        let q = p.apply(DVec3::X);
        assert!((q - DVec3::new(0.0, 2.0, 1.0)).length() < 1e-12);
        assert!((p.length_scale() - 2.0).abs() < 1e-12);
    }
}
