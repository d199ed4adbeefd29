//! The render's image layers, and how they compose into the final image.
//!
//! The layers are what a render produces and what an EXR file stores, so a
//! saved render can be renormalized again later ([`Layers::compose`]) with
//! exactly the arithmetic of the render itself.

use crate::coverage::PixelRect;
use crate::hide::StandIn;
use crate::renormalize::{over, renormalize_pixel, Model};

/// All per-pixel layers of a render, row-major, f32 as in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct Layers {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Hair layer before renormalization, premultiplied RGBA.
    pub hair: Vec<[f32; 4]>,
    /// The paper's first diagnostic channel: hairs composited per pixel, n.
    pub hair_n: Vec<f32>,
    /// The second: their mean coverage δᾱ.
    pub hair_dalpha: Vec<f32>,
    /// Opaque layer, premultiplied RGBA.
    pub surface: Vec<[f32; 4]>,
    /// Nearest opaque depth, +inf where there is none.
    pub z: Vec<f32>,
    /// Premultiplied background under everything.
    pub background: [f32; 4],
    /// The factor `beauty` was composed with.
    pub renormalization_factor: f64,
    /// The estimator of T `beauty` was composed with.
    pub renormalization_model: Model,
    /// The final image: renormalized hair over surface over background.
    pub beauty: Vec<[f32; 4]>,
    /// The hair layer renormalized per fragment at render time (for the
    /// `fragment` or the `pooled` model), with the factor it was made for.
    pub fragment: Option<FragmentLayer>,
}

/// Why layers cannot be composed as asked.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ComposeError {
    /// The `fragment` model needs its render-time layer, and there is none.
    NoFragmentLayer,
    /// The `fragment` layer was made for another factor.
    FragmentFactor {
        /// The factor it was rendered for.
        rendered: f64,
        /// The factor asked for.
        asked: f64,
    },
}

impl std::fmt::Display for ComposeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ComposeError::NoFragmentLayer => write!(
                f,
                "the fragment model needs its render-time layer, and this file has none: render with --model fragment"
            ),
            ComposeError::FragmentFactor { rendered, asked } => write!(
                f,
                "the fragment model was rendered for RF {rendered}, not {asked}: it needs the fragments, so render \
                 again with --renormalize {asked}"
            ),
        }
    }
}

impl std::error::Error for ComposeError {}

/// A hair layer renormalized per fragment, for one factor.
#[derive(Clone, Debug, PartialEq)]
pub struct FragmentLayer {
    /// The renormalization factor it was made for.
    pub factor: f64,
    /// How each fragment stood in for that many hairs: [`StandIn::Copies`]
    /// for the `fragment` model, [`StandIn::Expected`] for `pooled`.
    pub stand_in: StandIn,
    /// Premultiplied RGBA.
    pub rgba: Vec<[f32; 4]>,
    /// With [`StandIn::Expected`], per pixel, the stand-in coverage its
    /// fragments had beyond 1 (`Σ max(RF·δα − 1, 0)`), which the pooled
    /// model passes on to the neighbours; empty with copies.
    pub excess: Vec<f32>,
}

impl Layers {
    /// width × height.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Copies every layer's pixels inside `rect` from `other`, a render of
    /// the same frame and settings (typically of other tiles, with
    /// [`crate::RenderOptions::tiles`]). Pasting each tile from the render
    /// that owns it gives the whole render, bit for bit.
    pub fn paste(&mut self, other: &Layers, rect: PixelRect) -> Result<(), String> {
        if (self.width, self.height) != (other.width, other.height) {
            return Err(format!(
                "cannot paste a {}x{} render into a {}x{} one",
                other.width, other.height, self.width, self.height
            ));
        }
        let same_factor = self.renormalization_factor.to_bits() == other.renormalization_factor.to_bits();
        let fragment_factor = |l: &Layers| l.fragment.as_ref().map(|f| (f.factor.to_bits(), f.stand_in));
        if !same_factor
            || self.renormalization_model != other.renormalization_model
            || fragment_factor(self) != fragment_factor(other)
            || self.background.map(f32::to_bits) != other.background.map(f32::to_bits)
        {
            return Err("cannot paste layers composed with another factor, model or background".into());
        }
        let (w, h) = (self.width as i32, self.height as i32);
        if !(0 <= rect.x0 && rect.x0 <= rect.x1 && rect.x1 <= w && 0 <= rect.y0 && rect.y0 <= rect.y1 && rect.y1 <= h) {
            return Err(format!(
                "rectangle ({}, {})..({}, {}) is outside the {w}x{h} image",
                rect.x0, rect.y0, rect.x1, rect.y1
            ));
        }
        fn rows<T: Copy>(dst: &mut [T], src: &[T], w: usize, r: PixelRect) {
            for y in r.y0 as usize..r.y1 as usize {
                let span = y * w + r.x0 as usize..y * w + r.x1 as usize;
                dst[span.clone()].copy_from_slice(&src[span]);
            }
        }
        let wu = w as usize;
        rows(&mut self.hair, &other.hair, wu, rect);
        rows(&mut self.hair_n, &other.hair_n, wu, rect);
        rows(&mut self.hair_dalpha, &other.hair_dalpha, wu, rect);
        rows(&mut self.surface, &other.surface, wu, rect);
        rows(&mut self.z, &other.z, wu, rect);
        rows(&mut self.beauty, &other.beauty, wu, rect);
        if let (Some(a), Some(b)) = (self.fragment.as_mut(), other.fragment.as_ref()) {
            rows(&mut a.rgba, &b.rgba, wu, rect);
            if a.excess.len() == b.excess.len() && !a.excess.is_empty() {
                rows(&mut a.excess, &b.excess, wu, rect);
            }
        }
        Ok(())
    }

    /// Recomposes `beauty` with renormalization factor `rf` and `model`.
    /// The `fragment` model needs its render-time layer, made for `rf`.
    pub fn compose(&mut self, rf: f64, model: Model) -> Result<(), ComposeError> {
        if model == Model::Fragment && rf != 1.0 {
            match self.fragment.as_ref().filter(|f| f.stand_in == StandIn::Copies) {
                Some(f) if f.factor == rf => {}
                Some(f) => {
                    return Err(ComposeError::FragmentFactor {
                        rendered: f.factor,
                        asked: rf,
                    })
                }
                None => return Err(ComposeError::NoFragmentLayer),
            }
        }
        self.renormalization_factor = rf;
        self.renormalization_model = model;
        let hair = self.renormalized_hair();
        self.beauty = (0..self.pixel_count())
            .map(|i| over(hair[i], over(self.surface[i], self.background)))
            .collect();
        Ok(())
    }

    /// The hair layer after renormalization with the current factor.
    pub fn renormalized_hair(&self) -> Vec<[f32; 4]> {
        let rf = self.renormalization_factor;
        let made_for = |kind: StandIn| self.fragment.as_ref().filter(|f| f.stand_in == kind && f.factor == rf);
        let layer = |kind: StandIn| made_for(kind).map(|f| f.rgba.as_slice());
        if self.renormalization_model == Model::Fragment {
            if let Some(f) = layer(StandIn::Copies) {
                return f.to_vec();
            }
        }
        if self.renormalization_model == Model::Pooled {
            return crate::pooled::pooled(
                crate::pooled::Sparse {
                    hair: &self.hair,
                    n: &self.hair_n,
                    dalpha: &self.hair_dalpha,
                    expected: layer(StandIn::Expected),
                    excess: made_for(StandIn::Expected).map(|f| f.excess.as_slice()),
                },
                self.width as usize,
                self.height as usize,
                rf,
            );
        }
        (0..self.pixel_count())
            .map(|i| {
                renormalize_pixel(
                    self.hair[i],
                    self.hair_n[i],
                    self.hair_dalpha[i],
                    self.renormalization_factor,
                    self.renormalization_model,
                )
            })
            .collect()
    }
}
