//! The figures of a render: the paper's two histograms with their fits,
//! and heat maps of n, δᾱ and the transfer function T.

use pelt_analysis::RenderStats;
use pelt_core::renormalize::transfer;
use pelt_core::Layers;
use pelt_plot::{ColorMap, Curve, Figure, Labels, Marker, Scale, BLUE, GREEN, GREY, ORANGE, RED};

/// Figure 1: δα over all visible fragments, with the fitted Gaussian.
pub fn dalpha_histogram(s: &RenderStats) -> Result<Figure, pelt_plot::Error> {
    let h = &s.dalpha.histogram;
    let counts: Vec<f64> = h.counts.iter().map(|&c| c as f64).collect();
    let width = h.edges[1] - h.edges[0];
    let total = counts.iter().sum::<f64>();
    let fit = &s.fits.dalpha_gaussian;
    let (m, sd) = (fit.distribution.mean, fit.distribution.sd.max(1e-300));
    let x1 = *h.edges.last().unwrap();
    let gauss: Vec<(f64, f64)> = (0..=300)
        .map(|i| {
            let x = x1 * i as f64 / 300.0;
            (
                x,
                total * width * (-(x - m).powi(2) / (2.0 * sd * sd)).exp() / (sd * (std::f64::consts::TAU).sqrt()),
            )
        })
        .collect();
    pelt_plot::histogram(
        &h.edges,
        &counts,
        &[Curve {
            label: format!(
                "Gaussian μ {:.5} σ {:.5} (KS {:.3}, χ²/dof {:.1})",
                m, sd, fit.ks_distance, fit.chi2_per_dof
            ),
            points: gauss,
            color: RED,
        }],
        &[
            Marker {
                label: format!(
                    "paper mean {} (sd {})",
                    pelt_analysis::paper::DALPHA_MEAN,
                    pelt_analysis::paper::DALPHA_SD
                ),
                x: pelt_analysis::paper::DALPHA_MEAN,
                color: GREY,
            },
            Marker {
                label: format!("pelt mean {:.5}", s.dalpha.mean),
                x: s.dalpha.mean,
                color: BLUE,
            },
        ],
        &Labels {
            title: format!("Figure 1: δα of {} visible fragments", s.dalpha.fragments),
            x: "δα (fraction of a pixel covered by one hair)".into(),
            y: "fragments per bin".into(),
        },
    )
}

/// Particles' δα: a disc that lies inside one pixel gives it its whole
/// area, one that straddles a boundary splits it, so the histogram is
/// skewed toward its disc areas, unlike hair's near-Gaussian one.
pub fn particle_dalpha_histogram(s: &RenderStats) -> Option<Result<Figure, pelt_plot::Error>> {
    let p = s.particle_dalpha.as_ref()?;
    let h = &p.histogram;
    let counts: Vec<f64> = h.counts.iter().map(|&c| c as f64).collect();
    Some(pelt_plot::histogram(
        &h.edges,
        &counts,
        &[],
        &[Marker {
            label: format!("mean {:.5} (sd {:.5})", p.mean, p.std),
            x: p.mean,
            color: BLUE,
        }],
        &Labels {
            title: format!("Particles: δα of {} visible fragments", p.fragments),
            x: "δα (fraction of a pixel covered by one particle)".into(),
            y: "fragments per bin".into(),
        },
    ))
}

/// Figure 2: hairs per pixel n, with Poisson and log-normal fits.
pub fn n_histogram(s: &RenderStats) -> Result<Figure, pelt_plot::Error> {
    let h = &s.n.histogram;
    let counts: Vec<f64> = h.counts.iter().map(|&c| c as f64).collect();
    let width = h.edges[1] - h.edges[0];
    let total = counts.iter().sum::<f64>();
    let (p, l) = (&s.fits.n_poisson, &s.fits.n_lognormal);
    let x1 = *h.edges.last().unwrap();
    let poisson: Vec<(f64, f64)> = (1..=x1.ceil() as u64)
        .map(|k| {
            (
                k as f64,
                total * width * pelt_analysis::fits::poisson_pmf(k, p.distribution.lambda),
            )
        })
        .collect();
    let (mu, sigma) = (l.distribution.mu, l.distribution.sigma.max(1e-12));
    let lognormal: Vec<(f64, f64)> = (1..=400)
        .map(|i| {
            let x = x1 * i as f64 / 400.0;
            let pdf =
                (-(x.ln() - mu).powi(2) / (2.0 * sigma * sigma)).exp() / (x * sigma * (std::f64::consts::TAU).sqrt());
            (x, total * width * pdf)
        })
        .collect();
    pelt_plot::histogram(
        &h.edges,
        &counts,
        &[
            Curve {
                label: format!(
                    "Poisson λ {:.1} (KS {:.3}, χ²/dof {:.3e})",
                    p.distribution.lambda, p.ks_distance, p.chi2_per_dof
                ),
                points: poisson,
                color: ORANGE,
            },
            Curve {
                label: format!(
                    "log-normal μ {mu:.3} σ {sigma:.3} (KS {:.3}, χ²/dof {:.1})",
                    l.ks_distance, l.chi2_per_dof
                ),
                points: lognormal,
                color: GREEN,
            },
        ],
        &[
            Marker {
                label: format!("paper mean {}", pelt_analysis::paper::N_MEAN),
                x: pelt_analysis::paper::N_MEAN,
                color: GREY,
            },
            Marker {
                label: format!("pelt mean {:.1}", s.n.summary.mean),
                x: s.n.summary.mean,
                color: BLUE,
            },
        ],
        &Labels {
            title: format!("Figure 2: hairs per pixel over {} pixels with hair", s.n.summary.pixels),
            x: "n (hairs composited in a pixel)".into(),
            y: "pixels per bin".into(),
        },
    )
}

/// Heat maps of n, δᾱ and T at factor `rf` (the paper's model).
pub fn heat_maps(layers: &Layers, rf: f64) -> Result<[Figure; 3], pelt_plot::Error> {
    let (w, h) = (layers.width, layers.height);
    let n: Vec<f64> = layers.hair_n.iter().map(|&x| x as f64).collect();
    let nmax = n.iter().copied().fold(1.0, f64::max);
    let d: Vec<f64> = layers.hair_dalpha.iter().map(|&x| x as f64).collect();
    let mut sorted: Vec<f64> = d.iter().copied().filter(|&x| x > 0.0).collect();
    sorted.sort_by(f64::total_cmp);
    let dmax = sorted
        .get((sorted.len() as f64 * 0.99) as usize)
        .copied()
        .unwrap_or(1e-3)
        .max(1e-9);
    let t: Vec<f64> = (0..n.len())
        .map(|i| if n[i] > 0.0 { transfer(d[i], n[i], rf) } else { 0.0 })
        .collect();
    Ok([
        pelt_plot::heat_map(
            w,
            h,
            &n,
            Scale {
                min: 1.0,
                max: nmax,
                log: true,
            },
            ColorMap::Viridis,
            "hairs per pixel, n",
            "n",
        )?,
        pelt_plot::heat_map(
            w,
            h,
            &d,
            Scale {
                min: 0.0,
                max: dmax,
                log: false,
            },
            ColorMap::Viridis,
            "mean coverage per hair, δᾱ",
            "δᾱ",
        )?,
        pelt_plot::heat_map(
            w,
            h,
            &t,
            Scale {
                min: 1.0,
                max: rf.max(1.0 + 1e-9),
                log: false,
            },
            ColorMap::Viridis,
            &format!("transfer function T = ⟨α_m⟩/⟨α_n⟩, RF {rf}"),
            "T",
        )?,
    ])
}

/// A light's deep opacity map, seen from the light: the opacity of the hair
/// within the first quarter of its layers (of its kept fragments, for a
/// deep shadow map), and through all of them (the whole shadow the groom
/// casts), one figure each.
pub fn shadow_map_figures(
    light: usize,
    map: &pelt_core::shadow::DeepOpacityMap,
) -> Result<[Figure; 2], pelt_plot::Error> {
    let res = map.resolution() as u32;
    let quarter = (map.layers() / 4).max(1);
    let scale = Scale {
        min: 0.0,
        max: 1.0,
        log: false,
    };
    Ok([
        pelt_plot::heat_map(
            res,
            res,
            &map.opacity(quarter),
            scale,
            ColorMap::Viridis,
            &format!(
                "light {light}: opacity through the first {quarter} of {} {}",
                map.layers(),
                map.layers_named()
            ),
            "1 − e^(−τ)",
        )?,
        pelt_plot::heat_map(
            res,
            res,
            &map.opacity(map.layers()),
            scale,
            ColorMap::Viridis,
            &format!("light {light}: opacity through all the hair"),
            "1 − e^(−τ)",
        )?,
    ])
}
