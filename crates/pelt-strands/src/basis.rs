//! USD's curve bases (`UsdGeomBasisCurves`), evaluated into the polylines
//! pelt rasterizes.
//!
//! A curve is `linear` or `cubic`; a cubic has a `bezier`, `bspline` or
//! `catmullRom` basis, and every curve has a `wrap`: `nonperiodic` (open),
//! `periodic` (closed) or `pinned` (open, and passing through its end
//! points, by phantom points `2P₀ − P₁` and `2Pₙ₋₁ − Pₙ₋₂`). Each cubic
//! segment is converted to its four Bézier control points and evaluated at
//! enough parameters that the polyline departs from the curve by at most
//! [`FLATNESS`] of the segment's length.
//!
//! Attributes follow USD's interpolation modes: `vertex` values are
//! evaluated with the curve's own basis, `varying` (and `faceVarying`)
//! ones linearly between segment ends, `uniform` ones are one per curve,
//! `constant` one for all.

use std::fmt;

/// Largest departure of the polyline from a cubic segment, as a fraction
/// of the segment's control-polygon length: 0.1 %, far below a pixel for
/// any hair that fits in the frame.
pub const FLATNESS: f64 = 1e-3;

/// The most polyline pieces one cubic segment becomes.
pub const MAX_PIECES: usize = 64;

/// `linear` or `cubic`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CurveType {
    /// Straight pieces between control points.
    Linear,
    /// Cubic segments in a [`Basis`].
    Cubic,
}

/// The basis of a cubic curve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Basis {
    /// Four points a segment, the segments sharing end points.
    Bezier,
    /// Uniform cubic B-spline: smooth, not through its points.
    Bspline,
    /// Catmull-Rom: through its inner points.
    CatmullRom,
}

/// How a curve's ends are treated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    /// Open.
    Nonperiodic,
    /// Closed: the last segment returns to the first point.
    Periodic,
    /// Open, through its end points.
    Pinned,
}

/// How an attribute's values map onto a curve set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    /// One value for every curve.
    Constant,
    /// One value a curve.
    Uniform,
    /// One value a segment end, linear in between.
    Varying,
    /// One value a control point, in the curve's basis.
    Vertex,
}

impl Interpolation {
    /// Reads USD's token; `faceVarying` is `varying` on curves.
    pub fn parse(token: &str) -> Option<Interpolation> {
        Some(match token {
            "constant" => Interpolation::Constant,
            "uniform" => Interpolation::Uniform,
            "varying" | "faceVarying" => Interpolation::Varying,
            "vertex" => Interpolation::Vertex,
            _ => return None,
        })
    }
}

impl fmt::Display for Interpolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Interpolation::Constant => "constant",
            Interpolation::Uniform => "uniform",
            Interpolation::Varying => "varying",
            Interpolation::Vertex => "vertex",
        })
    }
}

/// A curve set's type, basis and wrap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CurveKind {
    /// `linear` or `cubic`.
    pub ty: CurveType,
    /// The cubic basis (ignored for linear curves).
    pub basis: Basis,
    /// The end treatment.
    pub wrap: Wrap,
}

impl fmt::Display for CurveKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let wrap = match self.wrap {
            Wrap::Nonperiodic => "nonperiodic",
            Wrap::Periodic => "periodic",
            Wrap::Pinned => "pinned",
        };
        let basis = match self.basis {
            Basis::Bezier => "bezier",
            Basis::Bspline => "bspline",
            Basis::CatmullRom => "catmullRom",
        };
        match self.ty {
            CurveType::Linear => write!(f, "linear {wrap}"),
            CurveType::Cubic => write!(f, "cubic {basis} {wrap}"),
        }
    }
}

impl CurveKind {
    /// Reads USD's `type`, `basis` and `wrap` tokens.
    pub fn parse(ty: &str, basis: &str, wrap: &str) -> Result<CurveKind, String> {
        let ty = match ty {
            "linear" => CurveType::Linear,
            "cubic" => CurveType::Cubic,
            _ => return Err(format!("type is '{ty}': expected linear or cubic")),
        };
        let basis = match basis {
            "bezier" => Basis::Bezier,
            "bspline" => Basis::Bspline,
            "catmullRom" => Basis::CatmullRom,
            _ => return Err(format!("basis is '{basis}': expected bezier, bspline or catmullRom")),
        };
        let wrap = match wrap {
            "nonperiodic" => Wrap::Nonperiodic,
            "periodic" => Wrap::Periodic,
            "pinned" => Wrap::Pinned,
            _ => return Err(format!("wrap is '{wrap}': expected nonperiodic, periodic or pinned")),
        };
        Ok(CurveKind { ty, basis, wrap })
    }

    /// Segments of a curve of `n` control points, or `None` when `n` is
    /// too few for the basis.
    pub fn segments(&self, n: usize) -> Option<usize> {
        match (self.ty, self.basis, self.wrap) {
            (CurveType::Linear, _, Wrap::Periodic) => (n >= 3).then_some(n),
            (CurveType::Linear, _, _) => (n >= 2).then(|| n - 1),
            // Bézier points past the last whole segment are left unused
            // (see `unused`), as USD's renderers leave them.
            (CurveType::Cubic, Basis::Bezier, Wrap::Periodic) => (n >= 3).then_some(n / 3),
            (CurveType::Cubic, Basis::Bezier, _) => (n >= 4).then(|| (n - 1) / 3),
            (CurveType::Cubic, _, Wrap::Periodic) => (n >= 3).then_some(n),
            (CurveType::Cubic, _, Wrap::Pinned) => (n >= 2).then(|| n - 1),
            (CurveType::Cubic, _, Wrap::Nonperiodic) => (n >= 4).then(|| n - 3),
        }
    }

    /// Control points of a curve of `n` that no whole Bézier segment uses
    /// (a well-formed curve has `3k + 1`, or `3k` closed).
    pub fn unused(&self, n: usize) -> usize {
        match (self.ty, self.basis, self.wrap) {
            (CurveType::Cubic, Basis::Bezier, Wrap::Periodic) if n >= 3 => n % 3,
            (CurveType::Cubic, Basis::Bezier, _) if n >= 4 => (n - 1) % 3,
            _ => 0,
        }
    }

    /// How many `varying` values a curve of `segments` segments has.
    pub fn varying_values(&self, segments: usize) -> usize {
        if self.wrap == Wrap::Periodic {
            segments
        } else {
            segments + 1
        }
    }

    /// How many `varying` values a curve of `n` control points takes in
    /// its primvars, whether or not it has enough points to be drawn.
    pub fn varying_count(&self, n: usize) -> usize {
        self.segments(n)
            .map_or(n.saturating_sub(3).max(1), |s| self.varying_values(s))
    }

    /// Segment `s` of a cubic curve of `n` control points as its four
    /// Bézier points, where `p(i)` is control point `i` (of any number of
    /// channels: positions, widths, colours).
    fn bezier<const C: usize>(&self, s: usize, n: usize, p: &dyn Fn(usize) -> [f64; C]) -> [[f64; C]; 4] {
        let pinned = self.wrap == Wrap::Pinned && self.basis != Basis::Bezier;
        // Control point i of the curve, with the phantom points of a
        // pinned curve at -1 and n, and indices taken mod n when closed.
        let at = |i: isize| -> [f64; C] {
            if pinned && i < 0 {
                return lin(p(0), p(1), 2.0, -1.0);
            }
            if pinned && i >= n as isize {
                return lin(p(n - 1), p(n - 2), 2.0, -1.0);
            }
            p((i.rem_euclid(n as isize)) as usize)
        };
        let first = match (self.basis, pinned) {
            (Basis::Bezier, _) => 3 * s as isize,
            (_, true) => s as isize - 1,
            (_, false) => s as isize,
        };
        let q = [at(first), at(first + 1), at(first + 2), at(first + 3)];
        match self.basis {
            Basis::Bezier => q,
            // The uniform B-spline segment's Bézier points.
            Basis::Bspline => [
                comb(&[(q[0], 1.0 / 6.0), (q[1], 4.0 / 6.0), (q[2], 1.0 / 6.0)]),
                comb(&[(q[1], 2.0 / 3.0), (q[2], 1.0 / 3.0)]),
                comb(&[(q[1], 1.0 / 3.0), (q[2], 2.0 / 3.0)]),
                comb(&[(q[1], 1.0 / 6.0), (q[2], 4.0 / 6.0), (q[3], 1.0 / 6.0)]),
            ],
            // Catmull-Rom with tangents (Pᵢ₊₁ − Pᵢ₋₁)/2.
            Basis::CatmullRom => [
                q[1],
                comb(&[(q[1], 1.0), (q[2], 1.0 / 6.0), (q[0], -1.0 / 6.0)]),
                comb(&[(q[2], 1.0), (q[3], -1.0 / 6.0), (q[1], 1.0 / 6.0)]),
                q[2],
            ],
        }
    }
}

fn lin<const C: usize>(a: [f64; C], b: [f64; C], wa: f64, wb: f64) -> [f64; C] {
    std::array::from_fn(|c| wa * a[c] + wb * b[c])
}

fn comb<const C: usize>(terms: &[([f64; C], f64)]) -> [f64; C] {
    std::array::from_fn(|c| terms.iter().map(|(v, w)| v[c] * w).sum())
}

fn bezier_at<const C: usize>(b: &[[f64; C]; 4], t: f64) -> [f64; C] {
    let u = 1.0 - t;
    let w = [u * u * u, 3.0 * u * u * t, 3.0 * u * t * t, t * t * t];
    std::array::from_fn(|c| (0..4).map(|k| b[k][c] * w[k]).sum())
}

/// Euclidean distance.
pub(crate) fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Pieces a Bézier segment needs: a uniform split into m pieces departs
/// from the curve by at most ¾·max‖second difference‖/m², which must stay
/// within [`FLATNESS`] of the control polygon's length.
fn pieces(b: &[[f64; 3]; 4]) -> usize {
    let length = dist(b[0], b[1]) + dist(b[1], b[2]) + dist(b[2], b[3]);
    // ‖a − 2m + c‖
    let d2 = |a: [f64; 3], m: [f64; 3], c: [f64; 3]| dist(lin(a, c, 1.0, 1.0), lin(m, m, 2.0, 0.0));
    let bend = d2(b[0], b[1], b[2]).max(d2(b[1], b[2], b[3]));
    // Straight or degenerate (and NaN-safe: the points are checked finite).
    if length <= 0.0 || bend <= 0.0 || length.is_nan() || bend.is_nan() {
        return 1;
    }
    ((0.75 * bend / (FLATNESS * length)).sqrt().ceil() as usize).clamp(1, MAX_PIECES)
}

/// One curve's control points and vertex-rate attributes; the varying,
/// uniform and constant ones are passed as per-segment-end values.
pub struct Curve<'a> {
    /// Its control points.
    pub points: &'a [[f64; 3]],
    /// A `vertex` width per control point, or the width at each segment
    /// end (`varying`, length [`CurveKind::varying_values`]), or one.
    pub widths: Option<Rate<'a, 1>>,
    /// Colours, at the same rates.
    pub colors: Option<Rate<'a, 3>>,
}

/// Values of an attribute on one curve.
#[derive(Clone, Copy)]
pub enum Rate<'a, const C: usize> {
    /// One value a control point.
    Vertex(&'a [[f64; C]]),
    /// One value a segment end.
    Varying(&'a [[f64; C]]),
    /// One value for the curve.
    Constant([f64; C]),
}

/// A polyline evaluated from a curve, with its attributes at each point.
#[derive(Debug, Default, PartialEq)]
pub struct Polyline {
    /// Points along the curve.
    pub points: Vec<[f64; 3]>,
    /// Width at each point, when the curve has widths.
    pub widths: Vec<f64>,
    /// Colour at each point, when it has colours.
    pub colors: Vec<[f64; 3]>,
}

impl<const C: usize> Rate<'_, C> {
    fn at(&self, kind: &CurveKind, n: usize, segments: usize, s: usize, t: f64, pieces: &[[f64; C]; 4]) -> [f64; C] {
        match self {
            Rate::Vertex(_) if kind.ty == CurveType::Cubic => bezier_at(pieces, t),
            Rate::Vertex(v) => {
                // Linear curves: vertex and varying are the same rate.
                let (a, b) = (v[s % n], v[(s + 1) % n]);
                lin(a, b, 1.0 - t, t)
            }
            Rate::Varying(v) => {
                let m = kind.varying_values(segments);
                let (a, b) = (v[s % m], v[(s + 1) % m]);
                lin(a, b, 1.0 - t, t)
            }
            Rate::Constant(c) => *c,
        }
    }

    fn control(&self, i: usize) -> [f64; C] {
        match self {
            Rate::Vertex(v) => v[i],
            _ => [0.0; C],
        }
    }
}

/// Evaluates one curve into a polyline; `segments` is
/// [`CurveKind::segments`] of its point count, which the caller has
/// checked, and every rate's length matches it.
pub fn evaluate(kind: &CurveKind, segments: usize, curve: &Curve<'_>) -> Polyline {
    let n = curve.points.len();
    let mut out = Polyline::default();
    let mut push = |p: [f64; 3], s: usize, t: f64, wb: &[[f64; 1]; 4], cb: &[[f64; 3]; 4]| {
        out.points.push(p);
        if let Some(w) = &curve.widths {
            out.widths.push(w.at(kind, n, segments, s, t, wb)[0]);
        }
        if let Some(c) = &curve.colors {
            out.colors.push(c.at(kind, n, segments, s, t, cb));
        }
    };
    let zero1 = [[0.0; 1]; 4];
    let zero3 = [[0.0; 3]; 4];
    if kind.ty == CurveType::Linear {
        for s in 0..segments {
            push(curve.points[s], s, 0.0, &zero1, &zero3);
        }
        // The end of the last segment: the last point, or the first again when closed.
        push(curve.points[segments % n], segments - 1, 1.0, &zero1, &zero3);
        return out;
    }
    for s in 0..segments {
        let b = kind.bezier(s, n, &|i| curve.points[i]);
        let wb = match &curve.widths {
            Some(w @ Rate::Vertex(_)) => kind.bezier(s, n, &|i| w.control(i)),
            _ => zero1,
        };
        let cb = match &curve.colors {
            Some(c @ Rate::Vertex(_)) => kind.bezier(s, n, &|i| c.control(i)),
            _ => zero3,
        };
        let m = pieces(&b);
        let last = s + 1 == segments;
        for j in 0..m + usize::from(last) {
            let t = j as f64 / m as f64;
            push(bezier_at(&b, t), s, t, &wb, &cb);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kind(ty: &str, basis: &str, wrap: &str) -> CurveKind {
        CurveKind::parse(ty, basis, wrap).unwrap()
    }

    #[test]
    fn segment_counts_follow_usd() {
        let bez = kind("cubic", "bezier", "nonperiodic");
        assert_eq!(bez.segments(4), Some(1));
        assert_eq!(bez.segments(7), Some(2));
        assert_eq!(bez.segments(3), None);
        assert_eq!((bez.segments(6), bez.unused(6)), (Some(1), 2));
        assert_eq!(bez.unused(7), 0);
        assert_eq!(kind("cubic", "bezier", "periodic").segments(6), Some(2));
        assert_eq!(kind("cubic", "bspline", "nonperiodic").segments(5), Some(2));
        assert_eq!(kind("cubic", "bspline", "nonperiodic").segments(3), None);
        assert_eq!(kind("cubic", "catmullRom", "periodic").segments(4), Some(4));
        assert_eq!(kind("cubic", "bspline", "pinned").segments(2), Some(1));
        assert_eq!(kind("cubic", "bspline", "pinned").segments(1), None);
        assert_eq!(kind("linear", "bezier", "periodic").segments(4), Some(4));
        assert_eq!(kind("linear", "bezier", "nonperiodic").segments(2), Some(1));
        assert_eq!(kind("cubic", "bspline", "nonperiodic").varying_values(2), 3);
        assert_eq!(kind("cubic", "bspline", "periodic").varying_values(4), 4);
        assert!(CurveKind::parse("quadratic", "bezier", "nonperiodic").is_err());
    }

    fn eval(k: &CurveKind, points: &[[f64; 3]]) -> Polyline {
        let s = k.segments(points.len()).unwrap();
        evaluate(
            k,
            s,
            &Curve {
                points,
                widths: None,
                colors: None,
            },
        )
    }

    /// Distance from `p` to the nearest point of the polyline.
    fn to_polyline(p: [f64; 3], line: &[[f64; 3]]) -> f64 {
        line.windows(2)
            .map(|w| {
                let d = lin(w[1], w[0], 1.0, -1.0);
                let e = lin(p, w[0], 1.0, -1.0);
                let dd: f64 = d.iter().map(|x| x * x).sum();
                let t = (d.iter().zip(e).map(|(a, b)| a * b).sum::<f64>() / dd).clamp(0.0, 1.0);
                dist(p, lin(w[0], d, 1.0, t))
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn bezier_passes_through_its_end_points_and_stays_within_flatness() {
        let pts = [[0.0, 0.0, 0.0], [1.0, 2.0, 0.0], [3.0, 2.0, 1.0], [4.0, 0.0, 0.0]];
        let k = kind("cubic", "bezier", "nonperiodic");
        let line = eval(&k, &pts);
        assert_eq!(line.points[0], pts[0]);
        assert_eq!(*line.points.last().unwrap(), pts[3]);
        // Dense samples of the exact curve lie within the flatness bound.
        let length = dist(pts[0], pts[1]) + dist(pts[1], pts[2]) + dist(pts[2], pts[3]);
        let worst = (0..=1000)
            .map(|i| to_polyline(bezier_at(&pts, i as f64 / 1000.0), &line.points))
            .fold(0.0, f64::max);
        assert!(worst <= FLATNESS * length, "{worst} > {}", FLATNESS * length);
        assert!(worst > 0.05 * FLATNESS * length, "not over-tessellated: {worst}");
    }

    #[test]
    fn bspline_and_catmull_rom_match_their_closed_forms() {
        let pts = [
            [0.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [2.0, -1.0, 0.5],
            [3.0, 0.5, 0.0],
            [4.0, 0.0, 1.0],
        ];
        // Uniform B-spline: B(t) = Σ Nᵢ(t) Pᵢ with the standard weights;
        // at a knot (t = 0) the point is (P₀ + 4P₁ + P₂)/6.
        let bs = eval(&kind("cubic", "bspline", "nonperiodic"), &pts);
        let knot = comb(&[(pts[0], 1.0 / 6.0), (pts[1], 4.0 / 6.0), (pts[2], 1.0 / 6.0)]);
        assert!(dist(bs.points[0], knot) < 1e-12);
        // Mid-segment of the first span, directly from the basis functions.
        let t: f64 = 0.5;
        let w = [
            (1.0 - t).powi(3) / 6.0,
            (3.0 * t.powi(3) - 6.0 * t * t + 4.0) / 6.0,
            (-3.0 * t.powi(3) + 3.0 * t * t + 3.0 * t + 1.0) / 6.0,
            t.powi(3) / 6.0,
        ];
        let mid = comb(&[(pts[0], w[0]), (pts[1], w[1]), (pts[2], w[2]), (pts[3], w[3])]);
        assert!(to_polyline(mid, &bs.points) < 1e-3 * 4.0);
        // Catmull-Rom passes through its inner points.
        let cr = eval(&kind("cubic", "catmullRom", "nonperiodic"), &pts);
        for p in &pts[1..4] {
            assert!(cr.points.iter().any(|q| dist(*p, *q) < 1e-12), "{p:?}");
        }
        // Pinned: through the end points too.
        for basis in ["bspline", "catmullRom"] {
            let pinned = eval(&kind("cubic", basis, "pinned"), &pts);
            assert!(dist(pinned.points[0], pts[0]) < 1e-12, "{basis}");
            assert!(dist(*pinned.points.last().unwrap(), pts[4]) < 1e-12, "{basis}");
        }
    }

    #[test]
    fn periodic_curves_close() {
        let square = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let lin = eval(&kind("linear", "bezier", "periodic"), &square);
        assert_eq!(lin.points.len(), 5);
        assert_eq!(lin.points[0], lin.points[4]);
        let bs = eval(&kind("cubic", "bspline", "periodic"), &square);
        assert!(dist(bs.points[0], *bs.points.last().unwrap()) < 1e-12);
    }

    #[test]
    fn vertex_widths_follow_the_basis_and_varying_ones_are_linear() {
        let pts = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]];
        let k = kind("cubic", "bezier", "nonperiodic");
        let w = [[1.0], [1.0], [0.0], [0.0]];
        let line = evaluate(
            &k,
            1,
            &Curve {
                points: &pts,
                widths: Some(Rate::Vertex(&w)),
                colors: Some(Rate::Varying(&[[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])),
            },
        );
        for (p, (wd, c)) in line.points.iter().zip(line.widths.iter().zip(&line.colors)) {
            let t = p[0] / 3.0; // a straight Bézier with evenly spaced points is linear in t
            let exact = bezier_at(&[[1.0], [1.0], [0.0], [0.0]], t)[0];
            assert!((wd - exact).abs() < 1e-12);
            assert!((c[0] - (1.0 - t)).abs() < 1e-12 && (c[2] - t).abs() < 1e-12);
        }
    }
}
