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

    /// Places a point as a strand file gives it (f32).
    #[inline]
    pub fn apply_file(&self, p: [f32; 3]) -> DVec3 {
        self.apply(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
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
///
/// The file's own numbers are kept (f32, as strand files hold them) and
/// placed in the world as each hair is grown, by the same arithmetic in the
/// same order as placing them all at once would be: the same bits, in 12
/// bytes a point (28 with the file's widths and colours) where placed
/// points, widths and colours took 56. A file of millions of strands then
/// takes a quarter to a half of the memory, and of the bytes read once per
/// tile a hair touches.
#[derive(Clone, Debug)]
pub struct ImportedStrands {
    /// Its name in messages and statistics.
    pub name: String,
    /// Guide points as the file gives them.
    pub points: Vec<[f32; 3]>,
    /// Where they go in the world.
    pub placement: Placement,
    /// Guide g is `points[offsets[g]..offsets[g + 1]]`.
    pub offsets: Vec<usize>,
    /// Each point's world width before the taper.
    pub widths: Widths,
    /// Width at the tip is `1 − taper` of the root's, linearly along the
    /// guide's points.
    pub taper: f64,
    /// Each point's linear albedo.
    pub colors: Colors,
    /// Bounds of the placed guide points.
    pub guide_bounds: (DVec3, DVec3),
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

/// Where an imported strand's widths come from.
#[derive(Clone, Debug, PartialEq)]
pub enum Widths {
    /// One world width for every point (the scene's `width`).
    Uniform(f64),
    /// The file's, each times `length_scale`, then times `width_scale`.
    File {
        /// Per point, in the file's units.
        widths: Vec<f32>,
        /// The placement's [`Placement::length_scale`].
        length_scale: f64,
        /// The scene's `width_scale`.
        width_scale: f64,
    },
}

impl Widths {
    /// Point k's world width before the taper.
    #[inline]
    pub fn at(&self, k: usize) -> f64 {
        match self {
            Widths::Uniform(w) => *w,
            Widths::File {
                widths,
                length_scale,
                width_scale,
            } => widths[k] as f64 * length_scale * width_scale,
        }
    }
}

/// Where an imported strand's colours come from.
#[derive(Clone, Debug, PartialEq)]
pub enum Colors {
    /// From `root` at the root to `tip` at the tip (the scene's
    /// `root_color` and `tip_color`, or the default albedo at both ends).
    Graded {
        /// At the root.
        root: DVec3,
        /// At the tip.
        tip: DVec3,
    },
    /// The file's, per point, negatives taken as 0.
    File(Vec<[f32; 3]>),
    /// One albedo for every point (pelt's default, when neither the file
    /// nor the scene gives one).
    Uniform(DVec3),
}

/// The parameter of point `i` of a guide of `n` points: 0 at the root, 1
/// at the tip.
#[inline]
fn along(i: usize, n: usize) -> f64 {
    i as f64 / (n - 1).max(1) as f64
}

impl ImportedStrands {
    /// Point k of the file, placed in the world.
    #[inline]
    fn point(&self, k: usize) -> DVec3 {
        let p = self.points[k];
        self.placement.apply_file(p)
    }

    /// Point k's width and albedo, point i of a guide of n.
    #[inline]
    fn width_and_color(&self, k: usize, i: usize, n: usize) -> (f64, DVec3) {
        let t = along(i, n);
        let width = self.widths.at(k) * (1.0 - self.taper * t);
        let color = match &self.colors {
            Colors::Graded { root, tip } => root.lerp(*tip, t),
            Colors::File(c) => DVec3::new(c[k][0] as f64, c[k][1] as f64, c[k][2] as f64).max(DVec3::ZERO),
            Colors::Uniform(c) => *c,
        };
        (width, color)
    }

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
        out.clear();
        out.points.extend((a..z).map(|k| self.point(k)));
        let pts = &mut out.points;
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
        if offset != DVec3::ZERO {
            // Arc-length fraction along the guide, for the tip spread.
            let total: f64 = pts.windows(2).map(|w| (w[1] - w[0]).length()).sum::<f64>().max(1e-300);
            let (mut run, mut prev) = (0.0, pts[0]);
            for (i, p) in pts.iter_mut().enumerate() {
                let guide = *p;
                if i > 0 {
                    run += (guide - prev).length();
                }
                prev = guide;
                let t = run / total;
                *p = guide + offset * (1.0 + self.follow.tip_spread * t);
            }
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
            let (width, color) = self.width_and_color(a + i, i, n);
            out.widths.push(width);
            out.colors.push(color * look.factor);
        }
    }

    /// Bounds of the guides, padded by the follow hairs' reach.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let pad = DVec3::splat(if self.follow.count > 0 {
            self.follow.radius * (1.0 + self.follow.tip_spread)
        } else {
            0.0
        });
        let (lo, hi) = self.guide_bounds;
        (lo - pad, hi + pad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_guides(follow: u32) -> ImportedStrands {
        let points = vec![[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0]];
        ImportedStrands {
            name: "t".into(),
            points,
            placement: Placement::new(DVec3::ONE, DVec3::ZERO, DVec3::ZERO),
            offsets: vec![0, 2, 4],
            widths: Widths::Uniform(0.01),
            taper: 0.0,
            colors: Colors::Uniform(DVec3::ONE),
            guide_bounds: (DVec3::ZERO, DVec3::new(1.0, 2.0, 0.0)),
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
    fn a_guide_is_grown_from_the_files_numbers_placed_tapered_and_coloured() {
        // Three points, placed by a scale, a turn and a move; the file's
        // widths scaled by the placement's length scale and the scene's
        // width scale, then tapered; the file's colours, negatives as 0.
        let placement = Placement::new(DVec3::new(2.0, 2.0, 2.0), DVec3::new(0.0, 0.0, 90.0), DVec3::Z);
        let s = ImportedStrands {
            points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
            placement,
            offsets: vec![0, 3],
            widths: Widths::File {
                widths: vec![0.5, 0.25, 0.125],
                length_scale: placement.length_scale(),
                width_scale: 0.1,
            },
            taper: 0.5,
            colors: Colors::File(vec![[0.2, -0.1, 0.4], [0.3, 0.3, 0.3], [1.0, 0.0, 0.5]]),
            guide_bounds: (DVec3::ZERO, DVec3::ONE),
            ..two_guides(0)
        };
        let mut h = Strand::default();
        s.grow(0, &mut h);
        let want = [DVec3::Z, DVec3::new(0.0, 2.0, 1.0), DVec3::new(-2.0, 2.0, 1.0)];
        for (got, want) in h.points.iter().zip(want) {
            assert!((*got - want).length() < 1e-12, "{got} against {want}");
        }
        for (i, (w, file)) in h.widths.iter().zip([0.5, 0.25, 0.125]).enumerate() {
            let want = file * 2.0 * 0.1 * (1.0 - 0.5 * i as f64 / 2.0);
            assert!((w - want).abs() < 1e-15, "width {i}: {w} against {want}");
        }
        assert_eq!(h.colors[0], DVec3::new(0.2f32 as f64, 0.0, 0.4f32 as f64));
        assert_eq!(h.colors[2], DVec3::new(1.0, 0.0, 0.5));
        // The scene's colours instead: graded root to tip.
        let graded = ImportedStrands {
            colors: Colors::Graded {
                root: DVec3::ZERO,
                tip: DVec3::ONE,
            },
            ..s
        };
        graded.grow(0, &mut h);
        assert_eq!(h.colors, vec![DVec3::ZERO, DVec3::splat(0.5), DVec3::ONE]);
    }

    #[test]
    fn placement_scales_rotates_then_translates() {
        let p = Placement::new(DVec3::splat(2.0), DVec3::new(0.0, 0.0, 90.0), DVec3::new(0.0, 0.0, 1.0));
        let q = p.apply(DVec3::X);
        assert!((q - DVec3::new(0.0, 2.0, 1.0)).length() < 1e-12);
        assert!((p.length_scale() - 2.0).abs() < 1e-12);
    }
}
