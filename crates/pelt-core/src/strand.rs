//! The strand: one hair as the pipeline carries it.
//!
//! A hair source (a groom, or a strand file) grows hair k into a [`Strand`],
//! a world-space polyline with a width and an albedo per vertex, plus the
//! [`Shading`] parameters it is lit with. Shading and projection turn it
//! into [`ShadedVertex`]es, which is all that coverage consumes.
//!
//! This module is the meeting point of groom, imported strands and shade:
//! each of them depends on it, and none on the others.

use glam::{DVec2, DVec3};

/// One hair in world space: a polyline with a width and colour per vertex.
#[derive(Clone, Debug, Default)]
pub struct Strand {
    /// Vertices, root first.
    pub points: Vec<DVec3>,
    /// World-space width at each point.
    pub widths: Vec<f64>,
    /// Linear albedo at each point.
    pub colors: Vec<DVec3>,
    /// World velocity of the whole strand (units per unit of shutter
    /// time): it translates while the shutter is open.
    pub velocity: DVec3,
}

impl Strand {
    /// Empties the strand, keeping its allocations.
    pub fn clear(&mut self) {
        self.points.clear();
        self.widths.clear();
        self.colors.clear();
        self.velocity = DVec3::ZERO;
    }

    /// Unit tangent at vertex i (central difference, one-sided at the ends).
    pub fn tangent(&self, i: usize) -> DVec3 {
        self.view().tangent(i)
    }

    /// The strand, borrowed.
    pub fn view(&self) -> StrandView<'_> {
        StrandView {
            points: &self.points,
            widths: &self.widths,
            colors: &self.colors,
            velocity: self.velocity,
        }
    }
}

/// A [`Strand`] borrowed, from the strand itself or from where it is
/// stored (the render's [`crate::render::strand_cache::StrandCache`]):
/// what shading reads.
#[derive(Clone, Copy, Debug)]
pub struct StrandView<'a> {
    /// Vertices, root first.
    pub points: &'a [DVec3],
    /// World-space width at each point.
    pub widths: &'a [f64],
    /// Linear albedo at each point.
    pub colors: &'a [DVec3],
    /// World velocity of the whole strand.
    pub velocity: DVec3,
}

impl StrandView<'_> {
    /// Unit tangent at vertex i (central difference, one-sided at the ends).
    pub fn tangent(&self, i: usize) -> DVec3 {
        let last = self.points.len() - 1;
        let (a, b) = (i.saturating_sub(1), (i + 1).min(last));
        (self.points[b] - self.points[a]).try_normalize().unwrap_or(DVec3::Y)
    }
}

impl<'a> From<&'a Strand> for StrandView<'a> {
    fn from(s: &'a Strand) -> Self {
        s.view()
    }
}

/// How much of an object's brightness variation is kept: a factor b
/// (1 + v·u for a source's colour variation v, u uniform in [−1, 1]) is
/// made 1 + k(b − 1), whose mean is the same and whose spread is k times
/// as wide. Renormalizing by RF asks for k = √(1/RF), Cook et al. 2007's
/// contrast correction on the variation alone (docs/renormalization.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contrast(Option<f64>);

impl Contrast {
    /// Every factor as it is drawn, bit for bit.
    pub const NONE: Contrast = Contrast(None);

    /// Keeps `k` of the variation; k = 1 is [`Contrast::NONE`].
    pub fn keep(k: f64) -> Self {
        Contrast((k != 1.0).then_some(k))
    }

    /// The k kept (1 for none).
    pub fn kept(self) -> f64 {
        self.0.unwrap_or(1.0)
    }

    /// Brightness factor `b` narrowed.
    #[inline]
    pub fn narrow(self, b: f64) -> f64 {
        match self.0 {
            Some(k) => 1.0 + k * (b - 1.0),
            None => b,
        }
    }
}

/// What a hair's widths and colours are made from, beside its points: a
/// hair source's [`grow_shape`](crate::groom::Groom::grow_shape) returns
/// it and its `dress` makes them, so that a cache may keep the points
/// alone and still give back the grown strand, bit for bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Look {
    /// Source-specific: a groom's clump width factor (its bits), an
    /// imported strand's first vertex in its guide's arrays.
    pub from: u64,
    /// Colour factor (the hair's brightness).
    pub factor: f64,
}

/// How a hair source's strands are lit, shared by grooms and imported
/// strands alike: the Kajiya-Kay parameters, or a physically based fibre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Diffuse weight k_d.
    pub diffuse: f64,
    /// Specular weight k_s.
    pub specular: f64,
    /// Specular exponent p.
    pub exponent: f64,
    /// Colour of the specular highlight.
    pub specular_color: DVec3,
    /// With `shading = "hair"`: the fibre, which replaces Kajiya-Kay.
    pub fiber: Option<Fiber>,
}

/// A physically based hair fibre ([`crate::hair_bsdf`]) and its absorption.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fiber {
    /// Roughness and cuticle tilt.
    pub params: crate::hair_bsdf::HairParams,
    /// The fibre, precomputed from `params`.
    pub bsdf: crate::hair_bsdf::HairBsdf,
    /// σ_a from melanin; `None`: from each vertex's colour, taken as the
    /// fibre's reflectance (Chiang et al. 2016).
    pub sigma_a: Option<DVec3>,
    /// Light scattered between hairs ([`crate::dual_scattering`]); `None`:
    /// single scattering only.
    pub dual: Option<&'static crate::dual_scattering::DualScattering>,
}

impl Shading {
    /// Diffuse only, weight 1: a plain strand for tests.
    #[cfg(test)]
    pub(crate) const MATTE: Shading = Shading {
        diffuse: 1.0,
        specular: 0.0,
        exponent: 1.0,
        specular_color: DVec3::ONE,
        fiber: None,
    };
}

crate::named_enum! {
    /// The shading model of hair.
    pub enum ShadingModel: "shading model", default KajiyaKay {
        /// Kajiya-Kay's diffuse and specular cone (the paper's).
        KajiyaKay = "kajiya-kay",
        /// The physically based fibre: R, TT, TRT and the rest
        /// (Marschner; d'Eon; Chiang), averaged across the hair's width.
        Hair = "hair",
    }
}

crate::named_enum! {
    /// Melanin presets of the `hair` shading model.
    pub enum MelaninPreset: "melanin preset", default Brown {
        /// Eumelanin 8.
        Black = "black",
        /// Eumelanin 1.3.
        Brown = "brown",
        /// Eumelanin 0.3.
        Blond = "blond",
        /// Eumelanin 0.3, pheomelanin 1.3.
        Red = "red",
    }
}

impl MelaninPreset {
    /// (eumelanin, pheomelanin) concentrations.
    pub fn concentrations(self) -> (f64, f64) {
        match self {
            MelaninPreset::Black => (8.0, 0.0),
            MelaninPreset::Brown => (1.3, 0.0),
            MelaninPreset::Blond => (0.3, 0.0),
            MelaninPreset::Red => (0.3, 1.3),
        }
    }
}

crate::named_enum! {
    /// The cross-section hair is drawn with.
    pub enum Profile: "hair profile", default Ribbon {
        /// A flat ribbon facing the camera, `width · f / z` wide on screen,
        /// cut square at the tip: the paper's hair.
        Ribbon = "ribbon",
        /// A round hair: its silhouette's exact width on screen,
        /// `width · f / (z · √(1 − n_z²))` with n the unit normal of the
        /// plane through the eye and the hair, and a hemispherical tip,
        /// which projects to a half-disc beyond the last cross-section.
        Round = "round",
    }
}

/// A strand vertex after shading and projection: what coverage consumes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadedVertex {
    /// Raster position, pixels.
    pub xy: DVec2,
    /// Distance along the viewing axis.
    pub depth: f64,
    /// Ribbon width on screen, pixels.
    pub width: f64,
    /// Fraction of the ribbon that is opaque: 1 for hair as it is; lower
    /// where a compensation widens hair and keeps its coverage.
    pub opacity: f64,
    /// Linear radiance δi.
    pub color: DVec3,
    /// Raster displacement while the shutter is open (close − open); the
    /// other fields hold at the middle of the shutter. Zero at rest.
    pub motion: DVec2,
}

impl ShadedVertex {
    /// How far from its centre line the ribbon can reach at this vertex
    /// over the shutter: its width, plus its motion's length when it moves
    /// (the root skipped at rest, which is nearly every vertex).
    #[inline]
    pub fn reach(&self) -> f64 {
        if self.motion == DVec2::ZERO {
            self.width
        } else {
            self.width + self.motion.length()
        }
    }

    /// Whether the vertex moves less than [`crate::motion::STILL`] pixels.
    #[inline]
    pub fn is_still(&self) -> bool {
        self.motion == DVec2::ZERO || self.motion.length() < crate::motion::STILL
    }
}
