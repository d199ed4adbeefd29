//! The paper's own figures (Tessendorf 1998, figures 1 and 2 and the text
//! around them), in one table, for every place that holds pelt's beside
//! them: the demo's table, `pelt stats`, the report, and the tests.

/// A range the paper gives, `lo–hi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Low end.
    pub lo: f64,
    /// High end.
    pub hi: f64,
}

impl Range {
    /// Whether `x` lies in `[lo, hi]`.
    pub fn contains(&self, x: f64) -> bool {
        (self.lo..=self.hi).contains(&x)
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}–{}", self.lo, self.hi)
    }
}

/// Mean δα over visible fragments (figure 1).
pub const DALPHA_MEAN: f64 = 0.0027;
/// Spread of δα (figure 1).
pub const DALPHA_SD: f64 = 0.0006;
/// Mean hairs per pixel, n (figure 2).
pub const N_MEAN: f64 = 23.0;
/// Spread of n (figure 2).
pub const N_SD: f64 = 9.96;
/// Hairs per pixel inside the surface.
pub const N_INTERIOR: Range = Range { lo: 30.0, hi: 70.0 };
/// Hairs per pixel at the silhouette, where the surface is seen edge-on.
pub const N_EDGE: Range = Range { lo: 200.0, hi: 470.0 };
/// The RenormalizationFactor of figure 4.
pub const FIGURE4_FACTOR: f64 = 15.0;

/// `0.0027, 0.0006`: the mean and spread of δα as the paper prints them.
pub fn dalpha_text() -> String {
    format!("{DALPHA_MEAN}, {DALPHA_SD}")
}

/// `23, 9.96`: the mean and spread of n.
pub fn n_text() -> String {
    format!("{N_MEAN}, {N_SD}")
}
