//! `pelt demo`: the paper's example, figures 3 and 4, with its statistics
//! printed beside the paper's.

use std::path::{Path, PathBuf};

use pelt_analysis::paper;
use pelt_core::renormalize::Model;
use pelt_core::{RenderOptions, SceneFile, World};

use crate::{check_output, init_threads, render_world, stats_json, write_failed, write_outputs, Common, Failure};

/// The built-in scene; the same file ships as `scenes/paper.toml`.
pub const PAPER_SCENE: &str = include_str!("../../../scenes/paper.toml");

/// The paper's RenormalizationFactor for figure 4.
pub const PAPER_FACTOR: f64 = paper::FIGURE4_FACTOR;

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Folder for the EXRs, PNGs and statistics.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Skip the HTML report (and the density-2 render it needs).
    #[arg(long)]
    no_report: bool,
    #[command(flatten)]
    common: Common,
}

pub fn run(a: DemoArgs) -> Result<(), Failure> {
    init_threads(&a.common);
    std::fs::create_dir_all(&a.out).map_err(|e| write_failed(&a.out, e))?;
    let scene = SceneFile::parse(Path::new("scenes/paper.toml"), PAPER_SCENE.to_string())?;
    let world = World::build(&scene)?;
    check_output(&a.out.join("x"))?;

    // One render serves both figures: renormalization only rescales the
    // hair layer, so figure 4 is figure 3's layers composed with RF = 15,
    // bit for bit what a second render with that factor gives.
    let options = RenderOptions {
        renormalization_factor: Some(1.0),
        max_memory: a.common.max_memory(),
        ..Default::default()
    };
    let (mut r, seconds) = render_world(&world, options, a.common.quiet)?;
    if !a.no_report {
        crate::add_ensemble_check(&world, options, &mut r, a.common.quiet)?;
    }
    let fig3 = a.out.join("fig3.exr");
    write_outputs(&r.render.layers, &fig3, Some(&a.out.join("fig3.png")))?;
    let stats3 = stats_json(&r, seconds);
    pelt_io::write_json(&a.out.join("fig3.stats.json"), &stats3)?;
    let beauty3 = r.render.layers.beauty.clone();

    r.render.layers.compose(PAPER_FACTOR, Model::Paper)?;
    r.stats.renormalization_factor = PAPER_FACTOR;
    write_outputs(&r.render.layers, &a.out.join("fig4.exr"), Some(&a.out.join("fig4.png")))?;
    pelt_io::write_json(&a.out.join("fig4.stats.json"), &stats_json(&r, seconds))?;

    // Figure 3 beside figure 4, with a 4-pixel gap.
    let (w, h) = (r.render.layers.width as usize, r.render.layers.height as usize);
    let gap = 4;
    let sw = 2 * w + gap;
    let mut side = vec![[1.0f32, 1.0, 1.0, 1.0]; sw * h];
    for y in 0..h {
        side[y * sw..y * sw + w].copy_from_slice(&beauty3[y * w..(y + 1) * w]);
        side[y * sw + w + gap..(y + 1) * sw].copy_from_slice(&r.render.layers.beauty[y * w..(y + 1) * w]);
    }
    if !a.no_report {
        // The layers are composed with RF 15 by now: the report's second render.
        crate::write_render_report(&a.out, "pelt demo: the paper's example", &r)?;
    }
    let side_path = a.out.join("fig3_fig4.png");
    pelt_io::write_png_rgb(&side_path, sw as u32, h as u32, &side)?;

    // The same pelt lit as a lighter would: shadows from both lights and
    // the hair as a fibre, renormalized to the paper's factor.
    let lit = lit(scene);
    let lit_world = World::build(&lit)?;
    let (l, lit_seconds) = render_world(
        &lit_world,
        RenderOptions {
            renormalization_factor: Some(PAPER_FACTOR),
            max_memory: a.common.max_memory(),
            ..Default::default()
        },
        a.common.quiet,
    )?;
    let lit_path = a.out.join("lit.png");
    write_outputs(&l.render.layers, &a.out.join("lit.exr"), Some(&lit_path))?;

    if !a.common.quiet {
        let s = &r.stats;
        println!(
            "pelt demo: the paper's example, {} hairs on a NURBS patch, {}x{} pixels",
            s.hairs, s.width, s.height
        );
        println!("rendered in {seconds:.2} s, {} visible fragments", s.dalpha.fragments);
        println!();
        let rows = [
            (
                "mean δα and its spread",
                paper::dalpha_text(),
                format!("{:.4}, {:.4}", s.dalpha.mean, s.dalpha.std),
            ),
            (
                "mean n and its spread",
                paper::n_text(),
                format!("{:.1}, {:.2}", s.n.summary.mean, s.n.summary.std),
            ),
            (
                "n in interior pixels",
                paper::N_INTERIOR.to_string(),
                format!(
                    "{}–{} (p10–p90), median {}",
                    s.regions.interior.p10, s.regions.interior.p90, s.regions.interior.p50
                ),
            ),
            (
                "n in edge pixels",
                paper::N_EDGE.to_string(),
                format!(
                    "{}–{} (p10–p90), median {}, on the silhouette; {}–{} within 2 px",
                    s.regions.silhouette.p10,
                    s.regions.silhouette.p90,
                    s.regions.silhouette.p50,
                    s.regions.edge.p10,
                    s.regions.edge.p90
                ),
            ),
        ];
        print_table(
            &["Figure", "Paper", "pelt"],
            &rows.map(|(a, b, c)| [a.to_string(), b, c]),
        );
        println!();
        println!("figure 3 (no renormalization): {}", a.out.join("fig3.png").display());
        println!(
            "figure 4 (RenormalizationFactor {PAPER_FACTOR}): {}",
            a.out.join("fig4.png").display()
        );
        println!("side by side: {}", side_path.display());
        println!(
            "lit, with shadows and the hair fibre, RF {PAPER_FACTOR} ({lit_seconds:.2} s): {}",
            lit_path.display()
        );
        if !a.no_report {
            println!("report: {}", a.out.join("index.html").display());
            for c in &s.assumptions {
                println!(
                    "  {}: {} ({:.4} against {}): {}",
                    c.assumption, c.verdict, c.value, c.threshold, c.reason
                );
            }
        }
    }
    Ok(())
}

/// The paper's scene with every light casting shadows and every groom
/// shaded as a fibre, its colours taken as the fibre's reflectance. The
/// lights are twice as bright: a fibre that conserves energy, in its own
/// shadow, reflects much less than Kajiya-Kay's unshadowed weights, and it
/// leaves out the light scattered from hair to hair.
fn lit(mut scene: SceneFile) -> SceneFile {
    let twice = |i: pelt_core::scene::NonNegative| pelt_core::scene::NonNegative(2.0 * i.get());
    for l in &mut scene.desc.distant_light {
        (l.shadows, l.intensity) = (true, twice(l.intensity));
    }
    for l in &mut scene.desc.point_light {
        (l.shadows, l.intensity) = (true, twice(l.intensity));
    }
    for g in &mut scene.desc.groom {
        g.shading = pelt_core::strand::ShadingModel::Hair;
    }
    scene
}

/// Prints a Markdown table with padded columns.
fn print_table<const N: usize>(header: &[&str; N], rows: &[[String; N]]) {
    let width = |c: usize| {
        rows.iter()
            .map(|r| r[c].chars().count())
            .chain([header[c].chars().count()])
            .max()
            .unwrap_or(0)
    };
    let widths: Vec<usize> = (0..N).map(width).collect();
    let line = |cells: Vec<String>| {
        let padded: Vec<String> = cells
            .iter()
            .zip(&widths)
            .map(|(c, &w)| format!("{c}{}", " ".repeat(w - c.chars().count())))
            .collect();
        println!("| {} |", padded.join(" | "));
    };
    line(header.iter().map(|s| s.to_string()).collect());
    line(widths.iter().map(|&w| "-".repeat(w)).collect());
    for r in rows {
        line(r.to_vec());
    }
}
