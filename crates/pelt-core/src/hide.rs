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

/// A hair fragment kept for compositing (depth > 0, as in front of the
/// camera). Compact (24 bytes): a dense render holds millions of these per
/// tile, kept by pixel, so its pixel is where it is kept.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fragment {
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
    composite_ordered(&*fragments)
}

/// The paper's recurrence over fragments already in compositing order.
pub fn composite_ordered<'f>(fragments: impl IntoIterator<Item = &'f Fragment>) -> HairPixel {
    let mut p = HairPixel::default();
    for f in fragments {
        let [r, g, b] = f.color.map(|c| c as f64);
        p.add(f.dalpha as f64, DVec3::new(r, g, b));
    }
    p
}

/// Scratch space that orders a pixel's fragments far to near, as
/// [`far_to_near_key`] does, for pixels deep in hair.
///
/// A tile hands over each pixel's fragments in generation order. Their
/// place in it then breaks ties as the hair number does, and one 8-byte
/// key per fragment, its depth above its place, sorts them: a sort of
/// integers, whose result is the fragments' places, where they are then
/// read, instead of a sort of 24-byte fragments that computes two keys a
/// comparison (a dense pixel holds hundreds). Fragments in any other
/// order are sorted by the key itself.
#[derive(Default)]
pub struct FarToNear {
    keys: Vec<u64>,
    spare: Vec<u64>,
    order: Vec<u32>,
}

/// Pixels of at least this many fragments are ordered by a radix sort
/// of their depths, smaller ones by comparisons.
const RADIX_FROM: usize = 96;

/// Sorts `keys` by their upper 32 bits, stably: a least-significant-digit
/// radix sort, a byte a pass, skipping a byte every key shares (a pixel's
/// depths mostly share their exponent). Stable, it keeps the lower bits'
/// order among equal upper bits: keys made in increasing order of their
/// lower bits come out in the order of the whole keys.
fn radix_sort_upper(keys: &mut Vec<u64>, spare: &mut Vec<u64>) {
    let n = keys.len();
    let mut counts = [[0u32; 256]; 4];
    for &k in keys.iter() {
        let upper = (k >> 32) as u32;
        for (byte, c) in counts.iter_mut().enumerate() {
            c[(upper >> (8 * byte)) as usize & 255] += 1;
        }
    }
    spare.clear();
    spare.resize(n, 0);
    for (byte, c) in counts.iter_mut().enumerate() {
        let digit = |k: u64| ((k >> (32 + 8 * byte)) & 255) as usize;
        if c[digit(keys[0])] as usize == n {
            continue; // one digit for every key: the pass would move nothing
        }
        let mut sum = 0;
        for x in c.iter_mut() {
            (*x, sum) = (sum, sum + *x);
        }
        for &k in keys.iter() {
            let d = digit(k);
            spare[c[d] as usize] = k;
            c[d] += 1;
        }
        std::mem::swap(keys, spare);
    }
}

impl FarToNear {
    /// The fragments' places, far to near.
    pub fn order(&mut self, fragments: &[Fragment]) -> &[u32] {
        self.order_of(fragments, |f| f)
    }

    /// The places of `items`, far to near by the fragment each holds.
    pub fn order_of<T>(&mut self, items: &[T], fragment: impl Fn(&T) -> &Fragment) -> &[u32] {
        self.order.clear();
        let in_generation_order =
            items.len() <= u32::MAX as usize && items.windows(2).all(|w| fragment(&w[0]).hair < fragment(&w[1]).hair);
        if in_generation_order {
            self.keys.clear();
            self.keys.extend(
                items
                    .iter()
                    .enumerate()
                    .map(|(k, f)| ((!fragment(f).depth.to_bits() as u64) << 32) | k as u64),
            );
            if items.len() >= RADIX_FROM {
                radix_sort_upper(&mut self.keys, &mut self.spare);
            } else {
                self.keys.sort_unstable();
            }
            self.order.extend(self.keys.iter().map(|&k| k as u32));
        } else {
            self.order.extend(0..items.len() as u32);
            self.order
                .sort_unstable_by_key(|&k| far_to_near_key(fragment(&items[k as usize])));
        }
        &self.order
    }
}

/// How each kept fragment of a pixel stands for RF hairs when the pixel is
/// composited again at render time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StandIn {
    /// RF copies of the hair at its depth, δα → 1 − (1 − δα)^RF: the
    /// `fragment` model, exact where eq. 6's repetition holds literally.
    Copies,
    /// The dense pixel's expectation when hairs are placed as a Poisson
    /// process, δα → min(RF·δα, 1): the `pooled` model's per-pixel layer.
    ///
    /// Why linear: the dense pixel holds the sparse fragments plus
    /// (RF − 1)× as many new ones from the same distribution. What lies in
    /// front of a depth z transmits, on average, `exp(−RF·λ_z·δ̄_z)` (λ_z the
    /// mean count in front, δ̄_z their mean δα), and the sparse fragments in
    /// front, a Poisson sample of λ_z, estimate that without bias by
    /// `Π (1 − RF·δα_j)`, since `E[Π (1 − x_j)] = exp(−λ E[x])`. Each sparse
    /// fragment also stands for RF − 1 new ones at its depth and colour
    /// (Mecke's formula), so the whole pixel is the recurrence with
    /// δα → RF·δα. The power form of [`StandIn::Copies`] is the same to
    /// first order and biased low (Jensen) beyond it. Where RF·δα > 1 the
    /// unbiased factor would be negative; it is held at 0 (an opaque
    /// stand-in), and what it would have added beyond that is kept as the
    /// pixel's excess ([`StandIn::excess`]), which the pooled model passes
    /// on to the neighbours.
    Expected,
}

impl StandIn {
    /// The coverage a fragment of coverage `dalpha` stands in with.
    pub fn dalpha(self, dalpha: f64, rf: f64) -> f64 {
        match self {
            StandIn::Copies => crate::renormalize::mean_alpha(dalpha, rf),
            StandIn::Expected => (rf * dalpha).min(1.0),
        }
    }

    /// The stand-in coverage beyond 1 that [`StandIn::dalpha`] drops:
    /// `max(RF·δα − 1, 0)` for [`StandIn::Expected`], nothing for copies.
    pub fn excess(self, dalpha: f64, rf: f64) -> f64 {
        match self {
            StandIn::Copies => 0.0,
            StandIn::Expected => (rf * dalpha - 1.0).max(0.0),
        }
    }
}

/// The fragments of a pixel, already ordered by [`composite_pixel`],
/// composited again with each standing for `rf` hairs at its depth, as
/// `stand_in` says; and the stand-in coverage beyond 1 they dropped
/// ([`StandIn::excess`]).
pub fn composite_extrapolated<'f>(
    fragments: impl IntoIterator<Item = &'f Fragment>,
    rf: f64,
    stand_in: StandIn,
) -> (HairPixel, f64) {
    let (mut p, mut excess) = (HairPixel::default(), 0.0);
    for f in fragments {
        let [r, g, b] = f.color.map(|c| c as f64);
        p.add(stand_in.dalpha(f.dalpha as f64, rf), DVec3::new(r, g, b));
        excess += stand_in.excess(f.dalpha as f64, rf);
    }
    (p, excess)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn far_to_near_orders_as_the_key_does() {
        // Ties in depth, in generation order and shuffled, and deep pixels:
        // the same order as sorting by the key, in every case.
        let mut order = FarToNear::default();
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as u32
        };
        for n in [0usize, 1, 2, 3, 17, RADIX_FROM - 1, RADIX_FROM, 300, 2000] {
            for shuffled in [false, true] {
                let mut frags: Vec<Fragment> = (0..n)
                    .map(|k| frag(10 * k as u32 + next() % 7, 1.0 + (next() % 5) as f32, 0.1, [0.5; 3]))
                    .collect();
                if shuffled {
                    for k in (1..n).rev() {
                        frags.swap(k, next() as usize % (k + 1));
                    }
                }
                let mut want = frags.clone();
                want.sort_unstable_by_key(far_to_near_key);
                let got: Vec<Fragment> = order.order(&frags).iter().map(|&k| frags[k as usize]).collect();
                assert_eq!(got, want, "{n} fragments, shuffled: {shuffled}");
            }
        }
    }

    fn frag(hair: u32, depth: f32, dalpha: f32, color: [f32; 3]) -> Fragment {
        Fragment {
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
        let (e, excess) = composite_extrapolated(&frags, 3.0, StandIn::Copies);
        assert_eq!(excess, 0.0);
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
