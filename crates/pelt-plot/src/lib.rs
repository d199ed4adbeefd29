//! pelt's figures, drawn with `plotters` into RGB buffers: histograms with
//! fitted curves, line plots, and false-colour maps with a colour bar.
//!
//! Figures come back as [`Figure`]s (8-bit RGB); the caller writes them
//! (atomically, through `pelt-io`). Text uses the DejaVu Sans font shipped
//! in `assets/fonts`, so figures look the same on every machine.

#![deny(missing_docs)]
#![forbid(unsafe_code)]

use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

/// An 8-bit RGB image, row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width × height × 3` bytes.
    pub rgb: Vec<u8>,
}

/// Why a figure could not be drawn.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// `plotters` failed, with its reason.
    Draw(String),
    /// There was no data to plot.
    Empty,
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::Draw(m) => write!(f, "cannot draw the figure: {m}"),
            Error::Empty => write!(f, "nothing to plot"),
        }
    }
}

impl std::error::Error for Error {}

const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

fn init_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in and known to parse.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES);
    });
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn draw(width: u32, height: u32, paint: impl FnOnce(&Area) -> Result<(), Error>) -> Result<Figure, Error> {
    init_font();
    let mut rgb = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        paint(&root)?;
        root.present().map_err(err)?;
    }
    Ok(Figure { width, height, rgb })
}

fn err<E: std::fmt::Display>(e: E) -> Error {
    Error::Draw(e.to_string())
}

/// Colour maps for false-colour images.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorMap {
    /// Perceptually uniform, dark to bright (for counts and magnitudes).
    Viridis,
    /// Blue, white, red, symmetric about zero (for signed differences).
    Diverging,
}

impl ColorMap {
    /// The colour at t ∈ [0, 1].
    pub fn at(self, t: f64) -> [u8; 3] {
        let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
        // Piecewise-linear through sample points of each map.
        let stops: &[[f64; 3]] = match self {
            ColorMap::Viridis => &[
                [0.267, 0.005, 0.329],
                [0.283, 0.141, 0.458],
                [0.254, 0.265, 0.530],
                [0.207, 0.372, 0.553],
                [0.164, 0.471, 0.558],
                [0.128, 0.567, 0.551],
                [0.135, 0.659, 0.518],
                [0.267, 0.749, 0.441],
                [0.478, 0.821, 0.3181],
                [0.741, 0.873, 0.150],
                [0.993, 0.906, 0.144],
            ],
            ColorMap::Diverging => &[
                [0.020, 0.188, 0.380],
                [0.263, 0.576, 0.765],
                [0.969, 0.969, 0.969],
                [0.839, 0.376, 0.302],
                [0.404, 0.000, 0.122],
            ],
        };
        let x = t * (stops.len() - 1) as f64;
        let i = (x.floor() as usize).min(stops.len() - 2);
        let f = x - i as f64;
        let c = |k: usize| ((stops[i][k] + (stops[i + 1][k] - stops[i][k]) * f) * 255.0).round() as u8;
        [c(0), c(1), c(2)]
    }
}

/// How values map to colours.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    /// Value at the low end of the colour bar.
    pub min: f64,
    /// Value at the high end.
    pub max: f64,
    /// Logarithmic (values ≤ 0 take the lowest colour).
    pub log: bool,
}

impl Scale {
    fn t(&self, v: f64) -> f64 {
        if self.log {
            let (a, b) = (self.min.max(1e-300).ln(), self.max.max(1e-300).ln());
            if v <= 0.0 || b <= a {
                return 0.0;
            }
            (v.ln() - a) / (b - a)
        } else if self.max > self.min {
            (v - self.min) / (self.max - self.min)
        } else {
            0.0
        }
    }
}

/// A false-colour image of `values` (`width × height`, row-major) with a
/// titled colour bar carrying the scale's labelled ticks.
pub fn heat_map(
    width: u32,
    height: u32,
    values: &[f64],
    scale: Scale,
    cmap: ColorMap,
    title: &str,
    unit: &str,
) -> Result<Figure, Error> {
    let (left, top, bar, right) = (10u32, 36u32, 22u32, 90u32);
    let fw = left + width + 20 + bar + right;
    let fh = top + height + 14;
    draw(fw, fh, |root| {
        root.draw(&Text::new(title.to_string(), (left as i32, 8), (FONT, 18).into_font()))
            .map_err(err)?;
        for y in 0..height {
            for x in 0..width {
                let c = cmap.at(scale.t(values[(y * width + x) as usize]));
                root.draw_pixel(((left + x) as i32, (top + y) as i32), &RGBColor(c[0], c[1], c[2]))
                    .map_err(err)?;
            }
        }
        // The colour bar, top = max.
        let bx = (left + width + 20) as i32;
        for y in 0..height {
            let t = 1.0 - y as f64 / (height.max(2) - 1) as f64;
            let c = cmap.at(t);
            root.draw(&Rectangle::new(
                [(bx, (top + y) as i32), (bx + bar as i32, (top + y + 1) as i32)],
                RGBColor(c[0], c[1], c[2]).filled(),
            ))
            .map_err(err)?;
        }
        root.draw(&Rectangle::new(
            [(bx, top as i32), (bx + bar as i32, (top + height) as i32)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?;
        for (t, v) in bar_ticks(scale) {
            let y = (top as f64 + (1.0 - t) * (height as f64 - 1.0)) as i32;
            root.draw(&PathElement::new(
                vec![(bx + bar as i32, y), (bx + bar as i32 + 5, y)],
                BLACK,
            ))
            .map_err(err)?;
            root.draw(&Text::new(
                format_tick(v),
                (bx + bar as i32 + 8, y - 6),
                (FONT, 13).into_font(),
            ))
            .map_err(err)?;
        }
        root.draw(&Text::new(
            unit.to_string(),
            (bx, (top - 16) as i32),
            (FONT, 13).into_font(),
        ))
        .map_err(err)?;
        Ok(())
    })
}

/// A tick label: short, with an exponent where needed.
pub fn format_tick(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if (1.0..1e5).contains(&a) && v.fract() == 0.0 {
        // Whole numbers read as such: 1, 10, 200, not 1.00 or 10.00.
        format!("{v:.0}")
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.4}")
    }
}

/// A curve or marker drawn over a histogram.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// (x, y) points, drawn as a line.
    pub points: Vec<(f64, f64)>,
    /// Line colour.
    pub color: RGBColor,
}

/// A vertical reference line, labelled.
#[derive(Clone, Debug)]
pub struct Marker {
    /// Legend text.
    pub label: String,
    /// Where the vertical line stands.
    pub x: f64,
    /// Line colour.
    pub color: RGBColor,
}

/// Common palette.
pub const BLUE: RGBColor = RGBColor(31, 119, 180);
/// Palette colour (Tableau 10).
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
/// Palette colour (Tableau 10).
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
/// Palette colour (Tableau 10).
pub const RED: RGBColor = RGBColor(214, 39, 40);
/// Palette colour (Tableau 10).
pub const PURPLE: RGBColor = RGBColor(148, 103, 189);
/// A neutral grey for reference lines.
pub const GREY: RGBColor = RGBColor(110, 110, 110);

/// Axis labels and title of a chart.
#[derive(Clone, Debug, Default)]
pub struct Labels {
    /// Title above the plot.
    pub title: String,
    /// x-axis label.
    pub x: String,
    /// y-axis label.
    pub y: String,
}

/// Ticks of a colour bar as (position in [0, 1], value). A log scale gets
/// round values, 1, 2 and 5 times powers of ten, where at least three fit
/// its range; otherwise, and on a linear scale, five even steps.
fn bar_ticks(scale: Scale) -> Vec<(f64, f64)> {
    if scale.log && scale.min > 0.0 && scale.max > scale.min {
        let (l0, l1) = (scale.min.ln(), scale.max.ln());
        let mut round = Vec::new();
        let mut e = scale.min.log10().floor() as i32;
        while e as f64 <= scale.max.log10().ceil() {
            for m in [1.0, 2.0, 5.0] {
                let v = m * 10f64.powi(e);
                if v >= scale.min * (1.0 - 1e-9) && v <= scale.max * (1.0 + 1e-9) {
                    round.push(((v.ln() - l0) / (l1 - l0), v));
                }
            }
            e += 1;
        }
        if round.len() > 7 {
            // Many decades: powers of ten alone.
            round.retain(|(_, v)| (v.log10() - v.log10().round()).abs() < 1e-9);
        }
        if round.len() >= 3 {
            return round;
        }
        return (0..=4)
            .map(|k| {
                let t = k as f64 / 4.0;
                (t, (l0 + t * (l1 - l0)).exp())
            })
            .collect();
    }
    (0..=4)
        .map(|k| {
            let t = k as f64 / 4.0;
            (t, scale.min + t * (scale.max - scale.min))
        })
        .collect()
}

/// A histogram (`edges.len() == counts.len() + 1`) with curves and markers.
pub fn histogram(
    edges: &[f64],
    counts: &[f64],
    curves: &[Curve],
    markers: &[Marker],
    labels: &Labels,
) -> Result<Figure, Error> {
    let (x0, x1) = (edges[0], *edges.last().unwrap());
    let ymax = counts
        .iter()
        .copied()
        .chain(curves.iter().flat_map(|c| c.points.iter().map(|p| p.1)))
        .fold(0.0f64, f64::max);
    // Headroom for the legend in the upper right, so it never covers the
    // peak: about 20 px per entry of a plot some 340 px high.
    let entries = 1 + curves.len() + markers.len();
    let ymax = 1.05 * ymax / (1.0 - ((20 * entries + 20) as f64 / 340.0).min(0.6));
    draw(720, 440, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(&labels.title, (FONT, 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, 0.0..ymax.max(1e-12))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(&labels.x)
            .y_desc(&labels.y)
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 15))
            .x_label_formatter(&|v| format_tick(*v))
            .y_label_formatter(&|v| format_tick(*v))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(
                counts.iter().enumerate().map(|(i, &c)| {
                    Rectangle::new([(edges[i], 0.0), (edges[i + 1], c)], RGBColor(160, 190, 220).filled())
                }),
            )
            .map_err(err)?
            .label("measured")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], RGBColor(160, 190, 220).filled()));
        for c in curves {
            let color = c.color;
            chart
                .draw_series(LineSeries::new(c.points.iter().copied(), color.stroke_width(2)))
                .map_err(err)?
                .label(&c.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], color.stroke_width(2)));
        }
        for m in markers {
            let color = m.color;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(m.x, 0.0), (m.x, ymax)],
                    color.stroke_width(2),
                )))
                .map_err(err)?
                .label(&m.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
        Ok(())
    })
}

/// Line plots of several series, optionally on log axes.
pub fn lines(series: &[Curve], log_x: bool, log_y: bool, labels: &Labels) -> Result<Figure, Error> {
    let pts = || series.iter().flat_map(|s| s.points.iter().copied());
    let fold = |f: fn(f64, f64) -> f64, init: f64, sel: fn((f64, f64)) -> f64, log: bool| {
        pts()
            .map(sel)
            .filter(|v| v.is_finite() && (!log || *v > 0.0))
            .fold(init, f)
    };
    let (mut x0, mut x1) = (
        fold(f64::min, f64::INFINITY, |p| p.0, log_x),
        fold(f64::max, f64::NEG_INFINITY, |p| p.0, log_x),
    );
    let (mut y0, mut y1) = (
        fold(f64::min, f64::INFINITY, |p| p.1, log_y),
        fold(f64::max, f64::NEG_INFINITY, |p| p.1, log_y),
    );
    if !(x0.is_finite() && x1.is_finite() && y0.is_finite() && y1.is_finite()) {
        return Err(Error::Empty);
    }
    if log_x {
        (x0, x1) = (x0 / 1.3, x1 * 1.3);
    } else {
        let pad = 0.05 * (x1 - x0).max(1e-12);
        (x0, x1) = (x0 - pad, x1 + pad);
    }
    if log_y {
        (y0, y1) = (y0 / 1.5, y1 * 1.5);
    } else {
        let pad = 0.08 * (y1 - y0).max(1e-12);
        (y0, y1) = ((y0 - pad).min(0.0), y1 + pad);
    }
    draw(720, 460, |root| {
        let mut builder = ChartBuilder::on(root);
        builder
            .caption(&labels.title, (FONT, 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(70);
        macro_rules! body {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(&labels.x)
                    .y_desc(&labels.y)
                    .label_style((FONT, 13))
                    .axis_desc_style((FONT, 15))
                    .x_label_formatter(&|v| format_tick(*v))
                    .y_label_formatter(&|v| format_tick(*v))
                    .draw()
                    .map_err(err)?;
                for s in series {
                    let color = s.color;
                    let pts: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .copied()
                        .filter(|p| (!log_x || p.0 > 0.0) && (!log_y || p.1 > 0.0))
                        .collect();
                    chart
                        .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                        .map_err(err)?
                        .label(&s.label)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], color.stroke_width(2)));
                    chart
                        .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))
                        .map_err(err)?;
                }
                chart
                    .configure_series_labels()
                    .label_font((FONT, 13))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .position(SeriesLabelPosition::UpperLeft)
                    .draw()
                    .map_err(err)?;
            }};
        }
        match (log_x, log_y) {
            (false, false) => body!(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?),
            (true, false) => body!(builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1).map_err(err)?),
            (false, true) => body!(builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale()).map_err(err)?),
            (true, true) => body!(builder
                .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                .map_err(err)?),
        }
        Ok(())
    })
}

#[cfg(test)]
mod tick_tests {
    use super::*;

    #[test]
    fn log_bars_get_round_ticks() {
        let t = bar_ticks(Scale {
            min: 1.0,
            max: 300.0,
            log: true,
        });
        let v: Vec<f64> = t.iter().map(|p| p.1).collect();
        // Eight round values over 2.5 decades: the powers of ten alone.
        assert_eq!(v, vec![1.0, 10.0, 100.0]);
        assert!(t.iter().all(|p| (0.0..=1.0).contains(&p.0)));
        let narrow = bar_ticks(Scale {
            min: 3.1,
            max: 4.2,
            log: true,
        });
        assert_eq!(narrow.len(), 5, "too few round values: even steps");
        let few = bar_ticks(Scale {
            min: 1.5,
            max: 60.0,
            log: true,
        });
        assert_eq!(
            few.iter().map(|p| p.1).collect::<Vec<_>>(),
            vec![2.0, 5.0, 10.0, 20.0, 50.0]
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_maps_hit_their_ends() {
        assert_eq!(ColorMap::Viridis.at(0.0), [68, 1, 84]);
        assert_eq!(ColorMap::Viridis.at(1.0), [253, 231, 37]);
        assert_eq!(ColorMap::Diverging.at(0.5), [247, 247, 247]);
        assert_eq!(ColorMap::Viridis.at(f64::NAN), ColorMap::Viridis.at(0.0));
    }

    #[test]
    fn heat_map_puts_values_where_they_belong() {
        // A 2x1 image: low on the left, high on the right.
        let f = heat_map(
            2,
            1,
            &[0.0, 1.0],
            Scale {
                min: 0.0,
                max: 1.0,
                log: false,
            },
            ColorMap::Viridis,
            "t",
            "u",
        )
        .unwrap();
        let px = |x: u32, y: u32| {
            let i = ((y * f.width + x) * 3) as usize;
            [f.rgb[i], f.rgb[i + 1], f.rgb[i + 2]]
        };
        assert_eq!(px(10, 36), ColorMap::Viridis.at(0.0));
        assert_eq!(px(11, 36), ColorMap::Viridis.at(1.0));
    }

    #[test]
    fn log_scale_maps_decades_evenly() {
        let s = Scale {
            min: 1.0,
            max: 100.0,
            log: true,
        };
        assert!((s.t(10.0) - 0.5).abs() < 1e-12);
        assert_eq!(s.t(0.0), 0.0);
    }

    #[test]
    fn charts_draw() {
        let h = histogram(
            &[0.0, 1.0, 2.0],
            &[3.0, 5.0],
            &[Curve {
                label: "fit".into(),
                points: vec![(0.0, 1.0), (2.0, 4.0)],
                color: RED,
            }],
            &[Marker {
                label: "paper".into(),
                x: 1.5,
                color: GREY,
            }],
            &Labels {
                title: "T".into(),
                x: "x".into(),
                y: "y".into(),
            },
        )
        .unwrap();
        assert_eq!(h.rgb.len(), (h.width * h.height * 3) as usize);
        assert!(h.rgb.iter().any(|&c| c != 255));
        let l = lines(
            &[Curve {
                label: "a".into(),
                points: vec![(1.0, 0.1), (10.0, 0.01)],
                color: BLUE,
            }],
            true,
            true,
            &Labels::default(),
        )
        .unwrap();
        assert!(l.rgb.iter().any(|&c| c != 255));
    }
}
