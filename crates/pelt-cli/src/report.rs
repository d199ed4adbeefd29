//! The HTML report: one self-contained page (images inlined as data URIs,
//! no script from elsewhere) that opens from the file system.

use std::fmt::Write as _;
use std::path::Path;

use base64::Engine as _;
use pelt_analysis::{paper, RenderStats};
use pelt_core::renormalize::Model;
use pelt_core::Layers;
use pelt_plot::Figure;

use crate::figures::{dalpha_histogram, heat_maps, n_histogram, particle_dalpha_histogram, shadow_map_figures};
use crate::{write_failed, Failure};

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn png_bytes(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().expect("in-memory PNG");
        w.write_image_data(rgb).expect("in-memory PNG");
    }
    out
}

fn data_uri(png: &[u8]) -> String {
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    )
}

fn figure_uri(f: &Figure) -> String {
    data_uri(&png_bytes(f.width, f.height, &f.rgb))
}

fn render_uri(layers: &Layers) -> String {
    let rgb: Vec<u8> = layers
        .beauty
        .iter()
        .flat_map(|p| [p[0], p[1], p[2]].map(pelt_io::linear_to_srgb8))
        .collect();
    data_uri(&png_bytes(layers.width, layers.height, &rgb))
}

/// Writes the figures as PNG files into `dir`: the two histograms, and the
/// heat maps when layers are given.
pub fn write_plots(dir: &Path, stats: &RenderStats, layers: Option<(&Layers, f64)>) -> Result<Vec<Figure>, Failure> {
    std::fs::create_dir_all(dir).map_err(|e| write_failed(dir, e))?;
    let mut figs = vec![dalpha_histogram(stats)?, n_histogram(stats)?];
    let mut names = vec!["fig1_dalpha.png", "fig2_n.png"];
    if let Some((l, rf)) = layers {
        figs.extend(heat_maps(l, rf)?);
        names.extend(["heat_n.png", "heat_dalpha.png", "heat_transfer.png"]);
    }
    // Last, so the others keep their places.
    if let Some(f) = particle_dalpha_histogram(stats) {
        figs.push(f?);
        names.push("fig1_particle_dalpha.png");
    }
    for (f, name) in figs.iter().zip(names) {
        let p = dir.join(name);
        crate::write_figure(&p, f)?;
    }
    Ok(figs)
}

/// A cell holding one of the report's figures, tagged with the statistics
/// key it shows, so that a reader (or a test) can check it.
fn cell(key: &str, value: f64, shown: String) -> String {
    format!("<td data-key=\"{key}\" data-value=\"{value:e}\">{shown}</td>")
}

/// What the report shows of a render besides its statistics.
pub struct Images<'a> {
    /// The render without renormalization.
    pub plain: &'a Layers,
    /// The factor the renormalized image is shown at.
    pub rf: f64,
    /// The render renormalized with `rf`.
    pub renormalized: &'a Layers,
    /// Each light's deep opacity map, where it cast shadows.
    pub shadow_maps: &'a pelt_core::shadow::Maps,
}

/// Writes `dir/index.html` and `dir/stats.json`.
pub fn write_report(
    dir: &Path,
    title: &str,
    command: &str,
    stats: &RenderStats,
    images: Images,
) -> Result<(), Failure> {
    let Images {
        plain,
        rf,
        renormalized,
        shadow_maps,
    } = images;
    let figs = write_plots(dir, stats, Some((plain, rf)))?;
    let stats_path = dir.join("stats.json");
    pelt_io::write_json(&stats_path, stats)?;
    let s = stats;
    let mut h = String::new();
    let _ = write!(
        h,
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body {{ font-family: "DejaVu Sans", Helvetica, Arial, sans-serif; margin: 24px auto; padding: 0 32px; max-width: 1500px; box-sizing: border-box; color: #222; }}
h1 {{ font-size: 24px; }} h2 {{ font-size: 19px; margin-top: 32px; border-bottom: 1px solid #ccc; }}
figure {{ display: inline-block; margin: 8px; vertical-align: top; }} figcaption {{ font-size: 13px; color: #555; max-width: 560px; }}
img {{ max-width: 100%; }} table {{ border-collapse: collapse; margin: 8px 0; font-size: 14px; }}
td, th {{ border: 1px solid #ccc; padding: 4px 8px; text-align: left; }} th {{ background: #f3f3f3; }}
.holds {{ color: #1a7f37; font-weight: bold; }} .warn {{ color: #b35900; font-weight: bold; }}
code {{ background: #f6f6f6; padding: 2px 4px; }}
</style></head>
<body>
<h1>{title}</h1>
<p>{hairs} hairs, {w}×{hh} pixels, hiding <code>{hiding}</code>, {frags} visible fragments.</p>
<p>Command: <code id="command">{command}</code></p>
<h2>The render, without and with renormalization</h2>
<figure><img alt="render without renormalization" src="{r0}"><figcaption>No renormalization (RF 1).</figcaption></figure>
<figure><img alt="render with renormalization" src="{r1}"><figcaption>Renormalized with RF {rf} ({model} model): the same hairs, standing for {rf} times as many.</figcaption></figure>
"#,
        title = escape(title),
        hairs = s.hairs,
        w = s.width,
        hh = s.height,
        hiding = s.hiding.name(),
        frags = s.dalpha.fragments,
        command = escape(command),
        r0 = render_uri(plain),
        r1 = render_uri(renormalized),
        rf = rf,
        model = renormalized.renormalization_model.name(),
    );
    let _ = write!(h, "<h2>The paper's figures beside pelt's</h2>\n<table id=\"figures\"><tr><th>figure</th><th>paper</th><th>pelt</th></tr>\n");
    let rows = [
        (
            "mean δα",
            paper::DALPHA_MEAN.to_string(),
            "dalpha.mean",
            s.dalpha.mean,
            format!("{:.5}", s.dalpha.mean),
        ),
        (
            "spread of δα",
            paper::DALPHA_SD.to_string(),
            "dalpha.std",
            s.dalpha.std,
            format!("{:.5}", s.dalpha.std),
        ),
        (
            "mean n",
            paper::N_MEAN.to_string(),
            "n.mean",
            s.n.summary.mean,
            format!("{:.1}", s.n.summary.mean),
        ),
        (
            "spread of n",
            paper::N_SD.to_string(),
            "n.std",
            s.n.summary.std,
            format!("{:.2}", s.n.summary.std),
        ),
        (
            "n in interior pixels, 10th percentile",
            format!("{} (of {})", paper::N_INTERIOR.lo, paper::N_INTERIOR),
            "regions.interior.p10",
            s.regions.interior.p10 as f64,
            s.regions.interior.p10.to_string(),
        ),
        (
            "n in interior pixels, 90th percentile",
            format!("{} (of {})", paper::N_INTERIOR.hi, paper::N_INTERIOR),
            "regions.interior.p90",
            s.regions.interior.p90 as f64,
            s.regions.interior.p90.to_string(),
        ),
        (
            "n in edge pixels, 10th percentile",
            format!("{} (of {})", paper::N_EDGE.lo, paper::N_EDGE),
            "regions.edge.p10",
            s.regions.edge.p10 as f64,
            s.regions.edge.p10.to_string(),
        ),
        (
            "n in edge pixels, 90th percentile",
            format!("{} (of {})", paper::N_EDGE.hi, paper::N_EDGE),
            "regions.edge.p90",
            s.regions.edge.p90 as f64,
            s.regions.edge.p90.to_string(),
        ),
    ];
    for (name, paper, key, value, shown) in rows {
        let _ = writeln!(h, "<tr><td>{name}</td><td>{paper}</td>{}</tr>", cell(key, value, shown));
    }
    h.push_str("</table>\n<p>Interior: pixels fully covered by the surface, more than 2 pixels from its silhouette. Silhouette: partly covered pixels, and covered pixels beside empty ones, where the surface is seen edge-on.</p>\n");

    h.push_str("<h2>Histograms and fits</h2>\n");
    let _ = writeln!(
        h,
        "<figure><img alt=\"figure 1, the histogram of δα\" src=\"{}\"><figcaption>Figure 1: δα over visible fragments. The paper's δα is about Gaussian with mean {}, spread {}.</figcaption></figure>",
        figure_uri(&figs[0]),
        paper::DALPHA_MEAN,
        paper::DALPHA_SD
    );
    let _ = writeln!(
        h,
        "<figure><img alt=\"figure 2, the histogram of n\" src=\"{}\"><figcaption>Figure 2: hairs per pixel. The paper's n is nearly Poisson or log-normal, mean {}, spread {}.</figcaption></figure>",
        figure_uri(&figs[1]),
        paper::N_MEAN,
        paper::N_SD
    );
    h.push_str("<table id=\"fits\"><tr><th>fit</th><th>parameters</th><th>KS distance</th><th>χ² per degree of freedom</th></tr>\n");
    for f in s.fits.rows() {
        let params: Vec<String> = f.parameters.iter().map(|p| format!("{p:.5}")).collect();
        let _ = writeln!(
            h,
            "<tr><td>{}, {}</td><td>{}</td><td>{:.4}</td><td>{:.3} ({} dof)</td></tr>",
            f.quantity,
            f.family,
            params.join(", "),
            f.ks_distance,
            f.chi2_per_dof,
            f.dof
        );
    }
    h.push_str("</table>\n");

    h.push_str("<h2>Heat maps</h2>\n");
    for (f, cap) in figs[2..].iter().zip([
        "Hairs per pixel (log scale). Edges, where the surface is seen edge-on, hold many more hairs than the interior.",
        "Mean coverage per hair, the second diagnostic channel.",
        "The transfer function applied to each pixel: near RF where hair is sparse, near 1 where it saturates.",
    ]) {
        let _ = writeln!(h, "<figure><img alt=\"{cap}\" src=\"{}\"><figcaption>{cap}</figcaption></figure>", figure_uri(f));
    }
    if shadow_maps.iter().any(Option::is_some) {
        h.push_str("<h2>Shadows: each light's deep opacity (or deep shadow) map</h2>\n");
        for (i, map) in shadow_maps.iter().enumerate() {
            let Some(map) = map else { continue };
            let figs = shadow_map_figures(i + 1, map)?;
            let _ = writeln!(
                h,
                "<figure><img alt=\"light {n}'s opacity map, first quarter of its layers\" src=\"{}\"><figcaption>Light {n}, seen from the light \
                 ({r}² texels, {l} {kept}): the opacity 1 − e<sup>−τ</sup> of the hair within the first quarter of the {kept} behind \
                 each texel's first hair, what the outer hair takes from the light.</figcaption></figure>\n\
                 <figure><img alt=\"light {n}'s opacity map, all layers\" src=\"{}\"><figcaption>Light {n}: through all the hair, \
                 the shadow the whole groom casts{renorm}.</figcaption></figure>",
                figure_uri(&figs[0]),
                figure_uri(&figs[1]),
                n = i + 1,
                r = map.resolution(),
                l = map.layers(),
                kept = map.layers_named(),
                renorm = if map.factor() != 1.0 {
                    format!(", each fragment standing for {} hairs", map.factor())
                } else {
                    String::new()
                },
            );
        }
    }
    if let (Some(p), Some(f)) = (&s.particle_dalpha, figs.get(5)) {
        let _ = writeln!(
            h,
            "<h2>Particles</h2>\n<p>{} particles, {} visible fragments, δα mean \
             <span data-key=\"particle_dalpha.mean\" data-value=\"{:e}\">{:.5}</span>, sd \
             <span data-key=\"particle_dalpha.std\" data-value=\"{:e}\">{:.5}</span>.</p>\n\
             <figure><img alt=\"the histogram of particle δα\" src=\"{}\"><figcaption>Particles' δα: a disc \
             inside one pixel gives it its whole area, one across a boundary splits it, so unlike hair's the \
             histogram is skewed toward the disc areas.</figcaption></figure>",
            s.particles,
            p.fragments,
            p.mean,
            p.mean,
            p.std,
            p.std,
            figure_uri(f)
        );
    }

    h.push_str("<h2>The paper's assumptions, checked</h2>\n<table id=\"assumptions\"><tr><th>assumption</th><th>measure</th><th>value</th><th>threshold</th><th>verdict</th><th>reason</th></tr>\n");
    for c in &s.assumptions {
        let _ = writeln!(
            h,
            "<tr><td><b>{}</b>: {}</td><td>{}</td><td data-key=\"assumption.{}\" data-value=\"{:e}\">{:.4}</td><td>{}</td><td class=\"{}\">{}</td><td>{}</td></tr>",
            escape(c.assumption.name()),
            escape(c.assumption.statement()),
            escape(c.assumption.measure()),
            escape(c.assumption.name()),
            c.value,
            c.value,
            c.threshold,
            if c.holds() { "holds" } else { "warn" },
            c.verdict,
            escape(&c.reason)
        );
    }
    h.push_str("</table>\n");
    let json = serde_json::to_string(stats)
        .expect("statistics serialize")
        .replace("</", "<\\/");
    let _ = write!(
        h,
        r#"<script type="application/json" id="stats">{json}</script>
<script>
// Self-check, for readers and for the test: how many images decoded.
window.addEventListener("load", function () {{
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) if (imgs[i].complete && imgs[i].naturalWidth > 0) ok++;
  document.body.setAttribute("data-images", ok + "/" + imgs.length);
}});
</script>
</body></html>
"#
    );
    let index = dir.join("index.html");
    pelt_io::write_atomic(&index, |f| std::io::Write::write_all(f, h.as_bytes()))
        .map_err(|e| write_failed(&index, e))?;
    Ok(())
}

/// The layers composed for the report's second render: the render's own
/// factor, or the paper's 15 when it rendered without renormalization.
pub fn renormalized_for_report(layers: &Layers, rf: f64, model: Model) -> (Layers, f64) {
    let mut l = layers.clone();
    let (rf, model) = if rf == 1.0 { (15.0, Model::Paper) } else { (rf, model) };
    if l.compose(rf, model).is_err() {
        l.compose(rf, Model::Paper)
            .expect("the paper model needs no extra layer");
    }
    (l, rf)
}
