//! Hiding: which hair fragments count in a pixel, and in what order they
//! are composited.
//!
//! A fragment counts for the fraction of the pixel where it is in front of
//! the opaque surfaces ([`crate::zbuffer::ZBuffer::visible_fraction`]); its
//! δα is scaled by that fraction. The kept fragments of a pixel are then
//! ordered by [`Hiding`] and composited with the paper's equations.

use glam::DVec3;

use crate::composite::HairPixel;

crate::named_enum! {
    /// How kept hair fragments are ordered within a pixel before compositing.
    pub enum Hiding: "hiding", default Depth {
        /// Far to near, so that the last hair composited is the nearest.
        Depth = "depth",
        /// Generation order, as the paper's equations literally read.
        Unordered = "unordered",
        /// Near to far, each hair counting only for the part of its
        /// coverage that nearer hairs leave uncovered: the exact overlap of
        /// their outlines in the pixel ([`crate::overlap`]).
        Exact = "exact",
    }
}

/// A hair fragment kept for compositing (depth > 0, as in front of the camera). Compact (28 bytes): a dense
/// render holds millions of these per tile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fragment {
    /// Pixel index within its tile.
    pub pixel: u32,
    /// Global hair number: the generation order.
    pub hair: u32,
    /// Depth along the view axis.
    pub depth: f32,
    /// Visible coverage: δα times the visible fraction.
    pub dalpha: f32,
    /// Linear radiance δi.
    pub color: [f32; 3],
}

/// The sort key that orders fragments far to near, ties by generation
/// order. Depths are positive, so their f32 bits order like their values.
#[inline]
pub fn far_to_near_key(f: &Fragment) -> u64 {
    ((!f.depth.to_bits() as u64) << 32) | f.hair as u64
}

/// Orders one pixel's fragments and composites them with the paper's
/// recurrence.
///
/// `Depth` goes far to near, so the last hair composited is the nearest
/// (ties broken by generation order, so the result never depends on the
/// input order). `Unordered` goes in generation order, as the paper's
/// equations literally read. (`Exact` needs the fragments' outlines: see
/// [`crate::overlap`]; here it orders as `Depth`.)
pub fn composite_pixel(fragments: &mut [Fragment], hiding: Hiding) -> HairPixel {
    match hiding {
        Hiding::Depth | Hiding::Exact => fragments.sort_unstable_by_key(far_to_near_key),
        Hiding::Unordered => fragments.sort_unstable_by_key(|f| f.hair),
    }
    let mut p = HairPixel::default();
    for f in fragments.iter() {
        let [r, g, b] = f.color.map(|c| c as f64);
        p.add(f.dalpha as f64, DVec3::new(r, g, b));
    }
    p
}

/// The fragments of a pixel, already ordered by [`composite_pixel`],
/// composited again with each standing for `rf` hairs at its depth:
/// δα → 1 − (1 − δα)^rf (the `fragment` renormalization model).
pub fn composite_extrapolated<'f>(fragments: impl IntoIterator<Item = &'f Fragment>, rf: f64) -> HairPixel {
    let mut p = HairPixel::default();
    for f in fragments {
        let [r, g, b] = f.color.map(|c| c as f64);
        p.add(crate::renormalize::mean_alpha(f.dalpha as f64, rf), DVec3::new(r, g, b));
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frag(hair: u32, depth: f32, dalpha: f32, color: [f32; 3]) -> Fragment {
        Fragment {
            pixel: 0,
            hair,
            depth,
            dalpha,
            color,
        }
    }

    #[test]
    fn depth_order_puts_the_nearest_hair_last() {
        // Hair 0 is red and near, hair 1 is blue and far.
        let near_red = frag(0, 1.0, 0.5, [1.0, 0.0, 0.0]);
        let far_blue = frag(1, 2.0, 0.5, [0.0, 0.0, 1.0]);

        let d = composite_pixel(&mut [near_red, far_blue], Hiding::Depth);
        // Blue first, then red over it: red 0.5, blue 0.5 · 0.5.
        assert_eq!(d.color, DVec3::new(0.5, 0.0, 0.25));
        assert_eq!(d.alpha, 0.75);

        let u = composite_pixel(&mut [far_blue, near_red], Hiding::Unordered);
        // Generation order: red first, then blue over it.
        assert_eq!(u.color, DVec3::new(0.25, 0.0, 0.5));
        assert_eq!(u.alpha, 0.75);
        assert_eq!((d.n, u.n), (2, 2));
    }

    #[test]
    fn extrapolation_equals_compositing_the_copies() {
        // Each fragment standing for 3 hairs at its depth is the same as
        // compositing 3 copies of it in a row.
        let mut frags = [frag(0, 1.0, 0.1, [1.0, 0.0, 0.0]), frag(1, 2.0, 0.2, [0.0, 0.0, 1.0])];
        composite_pixel(&mut frags, Hiding::Depth);
        let e = composite_extrapolated(&frags, 3.0);
        let mut copies = HairPixel::default();
        for f in &frags {
            for _ in 0..3 {
                copies.add(f.dalpha as f64, DVec3::from_array(f.color.map(|c| c as f64)));
            }
        }
        assert!((e.alpha - copies.alpha).abs() < 1e-12);
        assert!((e.color - copies.color).abs().max_element() < 1e-12);
    }

    #[test]
    fn order_of_input_does_not_matter() {
        let a = frag(3, 1.5, 0.2, [0.3, 0.2, 0.1]);
        let b = frag(7, 1.5, 0.4, [0.1, 0.9, 0.1]);
        let c = frag(5, 0.5, 0.1, [0.5, 0.5, 0.5]);
        for hiding in [Hiding::Depth, Hiding::Unordered, Hiding::Exact] {
            let x = composite_pixel(&mut [a, b, c], hiding);
            let y = composite_pixel(&mut [c, b, a], hiding);
            assert_eq!(x, y);
        }
    }
}
