//! Exact coverage of discs: the area of a disc, or of the half of it
//! beyond a line, inside a pixel square, in closed form.
//!
//! A round hair ends in a hemisphere, which projects to a half-disc beyond
//! its last cross-section (the round cap); a particle is a whole disc. Both
//! are clipped to the pixel as polygons are clipped elsewhere, and the area
//! of a disc inside a convex polygon is a sum over the polygon's edges of
//! the disc's intersection with the triangle (centre, edge), each of which
//! is a triangle, a circular sector, or a sector–triangle–sector run.

use glam::DVec2;

/// z of the 2-D cross product.
#[inline]
fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Signed area of disc(0, r) ∩ triangle(0, a, b), positive when a→b
/// turns counter-clockwise about the centre.
fn disc_triangle(a: DVec2, b: DVec2, r: f64) -> f64 {
    let r2 = r * r;
    let sector = |u: DVec2, v: DVec2| 0.5 * r2 * cross(u, v).atan2(u.dot(v));
    let (ia, ib) = (a.length_squared() <= r2, b.length_squared() <= r2);
    if ia && ib {
        return 0.5 * cross(a, b);
    }
    // Where the segment a + t(b − a) meets the circle.
    let d = b - a;
    let (qa, qb, qc) = (d.length_squared(), 2.0 * a.dot(d), a.length_squared() - r2);
    let disc = qb * qb - 4.0 * qa * qc;
    if qa == 0.0 || disc <= 0.0 {
        return sector(a, b);
    }
    let s = disc.sqrt();
    let (t1, t2) = ((-qb - s) / (2.0 * qa), (-qb + s) / (2.0 * qa));
    if t2 <= 0.0 || t1 >= 1.0 {
        return sector(a, b);
    }
    let p1 = a + d * t1.max(0.0);
    let p2 = a + d * t2.min(1.0);
    let head = if ia { 0.0 } else { sector(a, p1) };
    let tail = if ib { 0.0 } else { sector(p2, b) };
    head + 0.5 * cross(p1, p2) + tail
}

/// Area of disc(`center`, `r`) inside the convex polygon `poly` (either
/// orientation).
pub fn disc_in_polygon(center: DVec2, r: f64, poly: &[DVec2]) -> f64 {
    if r <= 0.0 || poly.len() < 3 {
        return 0.0;
    }
    let n = poly.len();
    let sum: f64 = (0..n)
        .map(|i| disc_triangle(poly[i] - center, poly[(i + 1) % n] - center, r))
        .sum();
    sum.abs()
}

/// The corners of pixel (px, py), counter-clockwise in raster space.
fn pixel_square(px: i32, py: i32) -> [DVec2; 4] {
    let (x, y) = (px as f64, py as f64);
    [
        DVec2::new(x, y),
        DVec2::new(x + 1.0, y),
        DVec2::new(x + 1.0, y + 1.0),
        DVec2::new(x, y + 1.0),
    ]
}

/// Area of disc(`center`, `r`) inside pixel (px, py).
///
/// By inclusion–exclusion over the four half-planes outside the pixel:
/// opposite ones are disjoint and adjacent ones meet in the quadrant
/// beyond a corner, so the area is the disc, less the [`cap`] beyond each
/// edge line, plus the [`quadrant`] part beyond each corner.
pub fn disc_in_pixel(center: DVec2, r: f64, px: i32, py: i32) -> f64 {
    if r.is_nan() || r <= 0.0 {
        return 0.0;
    }
    let d = center - DVec2::new(px as f64, py as f64);
    let (l, rr, t, b) = (d.x, 1.0 - d.x, d.y, 1.0 - d.y);
    let caps = cap(l, r) + cap(rr, r) + cap(t, r) + cap(b, r);
    let corners = quadrant(l, t, r) + quadrant(rr, t, r) + quadrant(l, b, r) + quadrant(rr, b, r);
    (std::f64::consts::PI * r * r - caps + corners).clamp(0.0, 1.0)
}

/// Area of disc(0, r) beyond a line at signed distance `d` from its
/// centre (positive: the centre is on the near side).
pub fn cap(d: f64, r: f64) -> f64 {
    if d >= r {
        0.0
    } else if d <= -r {
        std::f64::consts::PI * r * r
    } else {
        r * r * (d / r).acos() - d * (r * r - d * d).sqrt()
    }
}

/// Area of disc(0, r) in the quadrant beyond a corner that lies `a` and
/// `b` from the centre along the two axes pointing away from the pixel
/// (positive: the centre is on the pixel's side of that edge line): the
/// part outside both edge lines.
///
/// In the frame where the quadrant is `{x ≥ a, y ≥ b}`: with the corner
/// inside the disc, the part is the right triangle from the corner to the
/// circle's points `(√(r² − b²), b)` and `(a, √(r² − a²))`, plus the
/// circular segment between them, `½r²(φ − sin φ)` with
/// `φ = acos(a/r) − asin(b/r)`. The products of the two roots cancel,
/// leaving `ab − ½(b√(r² − b²) + a√(r² − a²)) + ½r²φ`: a sum of terms in
/// one distance each, which [`crate::motion`] integrates over time in
/// closed form. With the corner outside, the part is empty, one cap, or
/// the disc less two caps.
pub fn quadrant(a: f64, b: f64, r: f64) -> f64 {
    if a >= r || b >= r {
        return 0.0;
    }
    let r2 = r * r;
    if a * a + b * b >= r2 {
        // The corner is outside the disc: the lines cut off disjoint caps.
        return match (a > 0.0, b > 0.0) {
            (true, true) => 0.0,
            (false, true) => cap(b, r),
            (true, false) => cap(a, r),
            (false, false) => (std::f64::consts::PI * r2 - cap(-a, r) - cap(-b, r)).max(0.0),
        };
    }
    let (xb, ya) = ((r2 - b * b).max(0.0).sqrt(), (r2 - a * a).max(0.0).sqrt());
    // The arc from (xb, b) counter-clockwise to (a, ya); no wrap is needed,
    // as acos(a/r) > asin(b/r) exactly when the corner is inside.
    let phi = (a / r).clamp(-1.0, 1.0).acos() - (b / r).clamp(-1.0, 1.0).asin();
    (a * b - 0.5 * (b * xb + a * ya) + 0.5 * r2 * phi).max(0.0)
}

/// Area of a half-disc of radius `r`: a round tip's, where its disc lies
/// wholly inside one pixel.
#[inline]
pub fn half_disc_area(r: f64) -> f64 {
    0.5 * std::f64::consts::PI * r * r
}

/// Area inside pixel (px, py) of the half of disc(`center`, `r`) on the
/// side of the line through `center` that `toward` (unit) points to: a
/// round cap beyond a ribbon's end.
pub fn half_disc_in_pixel(center: DVec2, r: f64, toward: DVec2, px: i32, py: i32) -> f64 {
    // The pixel square cut by the half-plane (x − c)·toward ≥ 0: convex,
    // at most five corners.
    let sq = pixel_square(px, py);
    let mut cut = [DVec2::ZERO; 5];
    let mut m = 0;
    for i in 0..4 {
        let (p, q) = (sq[i], sq[(i + 1) % 4]);
        let (sp, sq_) = ((p - center).dot(toward), (q - center).dot(toward));
        if sp >= 0.0 {
            cut[m] = p;
            m += 1;
        }
        if (sp >= 0.0) != (sq_ >= 0.0) {
            cut[m] = p + (q - p) * (sp / (sp - sq_));
            m += 1;
        }
    }
    disc_in_polygon(center, r, &cut[..m])
}

/// Fraction of pixel (px, py) inside `inside`, on an n × n grid: the
/// brute force that the exact coverages are tested against.
#[cfg(test)]
pub(crate) fn supersampled(inside: impl Fn(DVec2) -> bool, px: i32, py: i32, n: usize) -> f64 {
    let mut hits = 0usize;
    for j in 0..n {
        for i in 0..n {
            let p = DVec2::new(
                px as f64 + (i as f64 + 0.5) / n as f64,
                py as f64 + (j as f64 + 0.5) / n as f64,
            );
            hits += inside(p) as usize;
        }
    }
    hits as f64 / (n * n) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_disc_summed_over_pixels_is_pi_r_squared() {
        for (c, r) in [
            (DVec2::new(5.3, 4.7), 0.03),
            (DVec2::new(5.5, 5.5), 0.5),
            (DVec2::new(7.21, 6.98), 2.37),
            (DVec2::new(10.0, 10.0), 1.0),
        ] {
            let mut sum = 0.0;
            for py in -5..25 {
                for px in -5..25 {
                    sum += disc_in_pixel(c, r, px, py);
                }
            }
            assert!((sum - PI * r * r).abs() <= 1e-9 * PI * r * r, "r {r}: {sum}");
        }
    }

    #[test]
    fn a_disc_in_a_pixel_matches_supersampling() {
        for (c, r) in [
            (DVec2::new(3.3, 2.8), 0.7),
            (DVec2::new(3.02, 3.97), 0.2),
            (DVec2::new(2.5, 3.5), 1.9),
        ] {
            for py in 0..7 {
                for px in 0..7 {
                    let exact = disc_in_pixel(c, r, px, py);
                    let brute = supersampled(|p| (p - c).length_squared() <= r * r, px, py, 1024);
                    assert!((exact - brute).abs() < 2e-5, "({px}, {py}) r {r}: {exact} vs {brute}");
                }
            }
        }
    }

    #[test]
    fn a_half_disc_is_half_and_matches_supersampling() {
        let (c, r) = (DVec2::new(4.4, 3.6), 1.3);
        // Not a rational slope, which a regular grid would alias.
        let toward = DVec2::new(0.613, -0.79).normalize();
        let mut sum = 0.0;
        for py in 0..9 {
            for px in 0..9 {
                let exact = half_disc_in_pixel(c, r, toward, px, py);
                sum += exact;
                let brute = supersampled(
                    |p| (p - c).length_squared() <= r * r && (p - c).dot(toward) >= 0.0,
                    px,
                    py,
                    1024,
                );
                assert!((exact - brute).abs() < 2e-5, "({px}, {py}): {exact} vs {brute}");
            }
        }
        assert!((sum - 0.5 * PI * r * r).abs() < 1e-9, "{sum}");
    }

    #[test]
    fn a_pixel_inside_the_disc_is_covered_whole() {
        assert!((disc_in_pixel(DVec2::new(0.5, 0.5), 5.0, 0, 0) - 1.0).abs() < 1e-12);
        assert!(disc_in_pixel(DVec2::new(10.5, 0.5), 1.0, 0, 0).abs() < 1e-15);
    }
}

#[cfg(test)]
mod inclusion_exclusion_tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn the_closed_form_pixel_area_matches_the_polygon_form() {
        // Two independent forms: caps and quadrants against the sum over
        // the square's edges of disc ∩ triangle.
        let mut rng = Rng::keyed(3, 4);
        for _ in 0..20_000 {
            let r = 10f64.powf(-2.0 + 3.0 * rng.uniform());
            let c = DVec2::new(-1.5 + 4.0 * rng.uniform(), -1.5 + 4.0 * rng.uniform());
            let a = disc_in_pixel(c, r, 0, 0);
            let b = disc_in_polygon(c, r, &pixel_square(0, 0));
            assert!((a - b).abs() < 1e-12 * (1.0 + r * r), "c {c} r {r}: {a} vs {b}");
        }
    }
}
