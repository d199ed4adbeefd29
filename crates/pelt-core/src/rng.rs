//! Counter-based random numbers.
//!
//! Every random choice a hair makes is drawn from a stream keyed by
//! `(seed, hair index)`, never from a shared generator. That is what makes
//! hair k identical whatever the hair count, the tile it lands in, or the
//! thread that grows it.

/// SplitMix64's finaliser: a bijective 64-bit mixer with good avalanche.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A small deterministic generator (SplitMix64) for one hair's stream.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// The stream of item `index` under `seed`. Distinct `(seed, index)`
    /// pairs give unrelated streams.
    pub fn keyed(seed: u64, index: u64) -> Self {
        Rng {
            state: mix64(seed ^ mix64(index.wrapping_add(0x9e37_79b9_7f4a_7c15))),
        }
    }

    /// A stream keyed by a further sub-index, e.g. follow hair `k` of guide `g`.
    pub fn keyed2(seed: u64, a: u64, b: u64) -> Self {
        Rng::keyed(mix64(seed ^ 0x5851_f42d_4c95_7f2d).wrapping_add(a), b)
    }

    #[inline]
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix64(self.state)
    }

    /// Uniform in [0, 1), with 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [-1, 1).
    #[inline]
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_has_the_moments_of_u01() {
        let mut r = Rng::keyed(7, 3);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
            s += u;
            s2 += u * u;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "var {var}");
    }

    #[test]
    fn streams_depend_only_on_their_key() {
        let a: Vec<u64> = (0..4).map(|_| Rng::keyed(1, 5).next_u64()).collect();
        assert!(a.iter().all(|&x| x == a[0]));
        assert_ne!(Rng::keyed(1, 5).next_u64(), Rng::keyed(1, 6).next_u64());
        assert_ne!(Rng::keyed(1, 5).next_u64(), Rng::keyed(2, 5).next_u64());
    }
}
