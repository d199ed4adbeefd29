//! `pelt`: the command line. A thin layer over `pelt-core` and `pelt-io`.

mod demo;
mod figures;
mod progress;
mod report;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};
use pelt_analysis::RenderStats;
use pelt_core::compensation::Compensation;
use pelt_core::hide::Hiding;
use pelt_core::names::NamedEnum;
use pelt_core::renormalize::Model;
use pelt_core::scene::{NonNegative, Positive};
use pelt_core::{render, InputError, Render, RenderOptions, World};

/// Renders hair, fur and other unresolved objects with exact coverage and
/// Tessendorf's renormalization.
#[derive(Parser)]
#[command(name = "pelt", version, about = "Renders hair, fur and other unresolved objects with exact coverage and Tessendorf's renormalization.", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene to a layered OpenEXR file.
    Render(RenderArgs),
    /// Recompose a saved render with another renormalization factor.
    Renormalize(RenormalizeArgs),
    /// Render the paper's example (figures 3 and 4) and compare its statistics.
    Demo(demo::DemoArgs),
    /// Read a strand file (.hair, .tfx, .obj, .usda, .usdc, .usdz) and describe it.
    Strands(StrandsArgs),
    /// Read a point file for particles (.ply, .csv) and describe it.
    Points(StrandsArgs),
    /// Measure a render against a reference (e.g. renormalized against brute force).
    Compare(CompareArgs),
    /// Print a render's fits and assumption checks, and plot its histograms.
    Stats(StatsArgs),
}

#[derive(clap::Args)]
struct CompareArgs {
    /// The render to judge.
    test: PathBuf,
    /// The reference, e.g. the same scene rendered with --density RF.
    reference: PathBuf,
    /// Write the figures as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write a false-colour image of the (blurred) luminance difference.
    #[arg(long, value_name = "FILE")]
    diff: Option<PathBuf>,
    /// σ of the Gaussian blur for the statistical comparison, in pixels (0 to 100).
    #[arg(long, value_name = "SIGMA", default_value_t = 2.0, value_parser = blur_sigma)]
    blur: f64,
    #[arg(long, short)]
    quiet: bool,
}

#[derive(clap::Args)]
struct StrandsArgs {
    /// The strand files.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Print one JSON object per file instead of text.
    #[arg(long)]
    json: bool,
    /// USD files only: read the curves at or under this prim.
    #[arg(long, value_name = "PATH")]
    prim: Option<String>,
    /// USD files only: read at this time code (frame).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    time: Option<f64>,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Scene description (TOML; see docs/scene-format.md).
    scene: PathBuf,
    /// Output OpenEXR file.
    #[arg(short, long)]
    output: PathBuf,
    /// Also write an 8-bit sRGB preview of the final image.
    #[arg(long, value_name = "FILE")]
    png: Option<PathBuf>,
    /// Renormalization factor RF, overriding the scene's.
    #[arg(long, value_name = "RF", value_parser = positive_f64)]
    renormalize: Option<f64>,
    /// Estimator of the transfer function (see docs/renormalization.md).
    #[arg(long, value_name = "MODEL", value_parser = parse_model, help = model_help())]
    model: Option<Model>,
    /// Compensate in geometry instead (Cook et al. 2007).
    #[arg(long, value_name = "METHOD", value_parser = parse_compensation, help = compensation_help())]
    compensation: Option<Compensation>,
    /// How hairs in a pixel hide each other, overriding the scene's.
    #[arg(long, value_name = "MODE", value_parser = parse_hiding, help = hiding_help())]
    hiding: Option<Hiding>,
    /// Multiply every groom's hair count by K (the brute-force reference).
    #[arg(long, value_name = "K", default_value_t = 1.0, value_parser = positive_f64)]
    density: f64,
    /// Hairs each light-view fragment of a shadow map stands for (default:
    /// the renormalization factor; 1: the rendered hairs' own shadows).
    #[arg(long, value_name = "F", value_parser = positive_f64)]
    shadow_factor: Option<f64>,
    #[command(flatten)]
    common: Common,
    /// Write statistics (δα and n histograms, region counts) as JSON.
    #[arg(long, value_name = "FILE")]
    stats: Option<PathBuf>,
    /// Write an HTML report (renders, heat maps, histograms, assumption
    /// checks) into this folder. Adds a render at density 2 for the
    /// ensemble check.
    #[arg(long, value_name = "DIR")]
    report: Option<PathBuf>,
}

#[derive(clap::Args)]
struct StatsArgs {
    /// Statistics written by `pelt render --stats`.
    stats: PathBuf,
    /// Draw figures 1 and 2 (histograms with fits) as PNGs into this folder.
    #[arg(long, value_name = "DIR")]
    plots: Option<PathBuf>,
}

#[derive(clap::Args)]
struct RenormalizeArgs {
    /// A render written by `pelt render`.
    input: PathBuf,
    /// The renormalization factor RF.
    #[arg(long, value_name = "RF", value_parser = positive_f64)]
    factor: f64,
    /// Estimator of the transfer function (default: the file's).
    #[arg(long, value_name = "MODEL", value_parser = parse_model, help = format!("{} (default: the file's)", model_help()))]
    model: Option<Model>,
    /// Output OpenEXR file.
    #[arg(short, long)]
    output: PathBuf,
    /// Also write an 8-bit sRGB preview.
    #[arg(long, value_name = "FILE")]
    png: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
}

/// Options every rendering command takes.
#[derive(clap::Args, Clone)]
pub struct Common {
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1024))]
    threads: Option<u32>,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
    /// The most memory a render may plan to use, in GiB (default: 75% of
    /// physical memory). Larger renders are refused before they start.
    #[arg(long, value_name = "GIB", value_parser = positive_f64)]
    max_memory: Option<f64>,
}

impl Common {
    /// The memory budget in bytes, if one was given.
    pub fn max_memory(&self) -> Option<u64> {
        self.max_memory
            .map(|g| (g * (1u64 << 30) as f64).min(u64::MAX as f64) as u64)
    }
}

fn parse_model(s: &str) -> Result<Model, String> {
    s.parse().map_err(|e: pelt_core::names::UnknownName| e.to_string())
}

fn parse_hiding(s: &str) -> Result<Hiding, String> {
    s.parse().map_err(|e: pelt_core::names::UnknownName| e.to_string())
}

fn hiding_help() -> String {
    format!(
        "How the hairs in a pixel hide each other, overriding the scene's: {}",
        Hiding::choices()
    )
}

fn parse_compensation(s: &str) -> Result<Compensation, String> {
    s.parse().map_err(|e: pelt_core::names::UnknownName| e.to_string())
}

fn model_help() -> String {
    format!("Estimator of the transfer function: {}", Model::choices())
}

fn compensation_help() -> String {
    format!(
        "Compensate in geometry instead of in the image: {} (Cook et al. 2007; min pixel width)",
        Compensation::choices()
    )
}

/// Parses a number and checks it with the scene's own validated types, so
/// that flags and scene keys accept and refuse the same values.
fn parse_checked<T: TryFrom<f64, Error = String>>(s: &str) -> Result<T, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    T::try_from(v)
}

fn non_negative_f64(s: &str) -> Result<f64, String> {
    parse_checked::<NonNegative>(s).map(NonNegative::get)
}

fn blur_sigma(s: &str) -> Result<f64, String> {
    let v = non_negative_f64(s)?;
    if v > 100.0 {
        return Err(format!(
            "{v} is out of range: expected 0 to 100 pixels (a wider blur averages the image away)"
        ));
    }
    Ok(v)
}

fn positive_f64(s: &str) -> Result<f64, String> {
    parse_checked::<Positive>(s).map(Positive::get)
}

/// A failure, and whether the user's input caused it (exit 2) or not (1).
pub enum Failure {
    Input(String),
    Runtime(String),
}

impl From<InputError> for Failure {
    fn from(e: InputError) -> Self {
        Failure::Input(e.to_string())
    }
}

impl From<pelt_core::Error> for Failure {
    fn from(e: pelt_core::Error) -> Self {
        Failure::Input(e.to_string())
    }
}

impl From<pelt_io::Error> for Failure {
    fn from(e: pelt_io::Error) -> Self {
        if e.is_input() {
            Failure::Input(e.to_string())
        } else {
            Failure::Runtime(e.to_string())
        }
    }
}

impl From<pelt_core::layers::ComposeError> for Failure {
    fn from(e: pelt_core::layers::ComposeError) -> Self {
        Failure::Input(e.to_string())
    }
}

impl From<pelt_plot::Error> for Failure {
    fn from(e: pelt_plot::Error) -> Self {
        Failure::Runtime(e.to_string())
    }
}

pub fn write_failed(path: &Path, e: std::io::Error) -> Failure {
    Failure::Runtime(format!("{}: cannot write: {e}", path.display()))
}

/// Writes a figure as PNG.
pub fn write_figure(path: &Path, figure: &pelt_plot::Figure) -> Result<(), Failure> {
    Ok(pelt_io::write_rgb8(path, figure.width, figure.height, &figure.rgb)?)
}

/// A finished render with its statistics.
pub struct Rendered {
    /// The layers and the raw measurements.
    pub render: Render,
    /// Their analysis.
    pub stats: RenderStats,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Ctrl-C or a kill leaves no output behind: not the temporaries being
    // written, nor the files this command already finished.
    let _ = ctrlc::set_handler(|| {
        pelt_io::atomic::rollback();
        eprintln!("pelt: interrupted; no output was left");
        std::process::exit(130);
    });
    let result = match cli.command {
        Command::Render(a) => run_render(a),
        Command::Renormalize(a) => run_renormalize(a),
        Command::Demo(a) => demo::run(a),
        Command::Strands(a) => run_strands(a),
        Command::Points(a) => run_points(a),
        Command::Compare(a) => run_compare(a),
        Command::Stats(a) => run_stats(a),
    };
    if result.is_err() {
        // A command's outputs appear all together or not at all.
        pelt_io::atomic::rollback();
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(m)) => {
            eprintln!("pelt: error: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(m)) => {
            eprintln!("pelt: error: {m}");
            ExitCode::from(1)
        }
    }
}

pub fn init_threads(common: &Common) {
    if let Some(n) = common.threads {
        // Fails only if a pool exists already, which cannot happen here.
        let _ = rayon::ThreadPoolBuilder::new().num_threads(n as usize).build_global();
    }
}

/// Checks an output path before any work, so that a typo fails fast and
/// no render is wasted: its folder exists and can be written, and the path
/// is not a folder itself.
pub fn check_output(path: &Path) -> Result<(), Failure> {
    let shown = pelt_core::error::shown_path(path);
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(Failure::Input(format!("{shown}: the output folder does not exist")));
    }
    if path.is_dir() {
        return Err(Failure::Input(format!("{shown}: is a folder, not a file name")));
    }
    // Probe that the folder takes a new file, as the atomic write will.
    let probe = pelt_io::atomic::temporary_path(path).with_extension("probe");
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(Failure::Input(format!(
            "{shown}: the output folder cannot be written: {e}"
        ))),
    }
}

/// Checks a folder that outputs will go into: an existing folder that takes
/// new files, or a path whose own folder does (it is made later).
pub fn check_output_folder(dir: &Path) -> Result<(), Failure> {
    if dir.is_dir() {
        check_output(&dir.join("index.html"))
    } else if dir.exists() {
        Err(Failure::Input(format!(
            "{}: is a file, not a folder",
            pelt_core::error::shown_path(dir)
        )))
    } else {
        check_output(dir)
    }
}

/// Checks the main output: a path as [`check_output`], ending in `.exr`,
/// since it gets OpenEXR bytes whatever it is called.
pub fn check_exr_output(path: &Path) -> Result<(), Failure> {
    let is_exr = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if !is_exr {
        return Err(Failure::Input(format!(
            "{}: the output is OpenEXR and must end in .exr (use --png for a PNG preview)",
            pelt_core::error::shown_path(path)
        )));
    }
    check_output(path)
}

/// Strand-file warnings, each said once.
pub fn print_warnings(world: &World, quiet: bool) {
    if !quiet {
        for w in &world.warnings {
            eprintln!("pelt: warning: {w}");
        }
    }
}

/// Renders `world` with a progress bar and analyzes it; the elapsed
/// seconds (of the render alone) come back too.
pub fn render_world(world: &World, options: RenderOptions, quiet: bool) -> Result<(Rendered, f64), Failure> {
    let bar = progress::Progress::new(quiet);
    let report = |done: u64, total: u64| bar.update(done, total);
    let start = Instant::now();
    let r = render(
        world,
        &RenderOptions {
            progress: Some(&report),
            ..options
        },
    );
    bar.finish();
    let seconds = start.elapsed().as_secs_f64();
    let render = r?;
    let stats = RenderStats::of(&render);
    Ok((Rendered { render, stats }, seconds))
}

/// Writes the EXR and, when asked, the PNG preview.
pub fn write_outputs(layers: &pelt_core::Layers, exr: &Path, png: Option<&Path>) -> Result<(), Failure> {
    pelt_io::write_layers(exr, layers)?;
    if let Some(png) = png {
        pelt_io::write_png_rgb(png, layers.width, layers.height, &layers.beauty)?;
    }
    Ok(())
}

/// Statistics JSON: the render's measurements plus its timing, phase by
/// phase.
pub fn stats_json(r: &Rendered, seconds: f64) -> serde_json::Value {
    let stats = &r.stats;
    let mut v = serde_json::to_value(stats).expect("statistics serialize");
    let phases: serde_json::Map<String, serde_json::Value> = r
        .render
        .phases
        .iter()
        .map(|&(name, s)| (name.to_string(), s.into()))
        .collect();
    v["timing"] = serde_json::json!({
        "seconds": seconds,
        "phases": phases,
        "threads": rayon::current_num_threads(),
        "fragments_per_second": stats.fragments() as f64 / seconds.max(1e-9),
    });
    v
}

fn run_render(a: RenderArgs) -> Result<(), Failure> {
    init_threads(&a.common);
    let world = pelt_core::load_world(&a.scene)?;
    print_warnings(&world, a.common.quiet);
    check_exr_output(&a.output)?;
    for p in [a.png.as_ref(), a.stats.as_ref()].into_iter().flatten() {
        check_output(p)?;
    }
    if let Some(dir) = &a.report {
        check_output_folder(dir)?;
    }
    let options = RenderOptions {
        density: a.density,
        renormalization_factor: a.renormalize,
        model: a.model,
        compensation: a.compensation,
        hiding: a.hiding,
        max_memory: a.common.max_memory(),
        shadow_factor: a.shadow_factor,
        ..Default::default()
    };
    let (mut r, seconds) = render_world(&world, options, a.common.quiet)?;
    write_outputs(&r.render.layers, &a.output, a.png.as_deref())?;
    if let Some(dir) = &a.report {
        add_ensemble_check(&world, options, &mut r, a.common.quiet)?;
        let title = format!("pelt: {}", a.scene.display());
        write_render_report(dir, &title, &r)?;
    }
    if let Some(path) = &a.stats {
        pelt_io::write_json(path, &stats_json(&r, seconds))?;
    }
    if !a.common.quiet {
        let s = &r.stats;
        if s.hairs > 0 && s.dalpha.fragments == 0 {
            eprintln!(
                "pelt: warning: none of the {} hairs is visible: all lie behind the camera, outside the view, or behind surfaces",
                s.hairs
            );
        }
        for c in s.assumptions.iter().filter(|c| !c.holds()) {
            eprintln!(
                "pelt: warning: assumption '{}' is weak here: {} (threshold {})",
                c.assumption, c.reason, c.threshold
            );
        }
        let particles = match &s.particle_dalpha {
            Some(p) => format!(
                ", {} particles ({} visible fragments, δα mean {:.5})",
                s.particles, p.fragments, p.mean
            ),
            None => String::new(),
        };
        let fragments = s.fragments();
        eprintln!(
            "pelt: {} hairs{particles}, {} visible fragments in {:.2} s ({:.1} M fragments/s); hair δα mean {:.5} sd {:.5}; n mean {:.1} sd {:.2} -> {}",
            s.hairs,
            fragments,
            seconds,
            fragments as f64 / seconds / 1e6,
            s.dalpha.mean,
            s.dalpha.std,
            s.n.summary.mean,
            s.n.summary.std,
            a.output.display()
        );
    }
    Ok(())
}

/// A relative error as a signed percentage, or n/a where there is none.
fn percent(x: Option<f64>) -> String {
    x.map_or("n/a".into(), |x| format!("{:+.2}%", 100.0 * x))
}

/// The command line as typed, for reports.
pub fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

/// Renders again at density 2 and adds the ensemble check to the stats.
pub fn add_ensemble_check(world: &World, options: RenderOptions, r: &mut Rendered, quiet: bool) -> Result<(), Failure> {
    let k = 2.0;
    let (dense, _) = render_world(
        world,
        RenderOptions {
            density: options.density * k,
            ..options
        },
        quiet,
    )?;
    let (sparse, dense) = (&r.render.measurements, &dense.render.measurements);
    r.stats
        .assumptions
        .push(pelt_analysis::assumptions::ensemble(&sparse.dalpha, &dense.dalpha, k));
    if sparse.particles > 0 {
        r.stats.assumptions.push(pelt_analysis::assumptions::particle_ensemble(
            &sparse.particle_dalpha,
            &dense.particle_dalpha,
            k,
        ));
    }
    Ok(())
}

/// Writes the HTML report of a finished render.
pub fn write_render_report(dir: &Path, title: &str, r: &Rendered) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| write_failed(dir, e))?;
    let layers = &r.render.layers;
    let mut plain = layers.clone();
    plain
        .compose(1.0, Model::Paper)
        .map_err(|e| Failure::Runtime(e.to_string()))?;
    let (renormalized, rf) =
        report::renormalized_for_report(layers, layers.renormalization_factor, layers.renormalization_model);
    report::write_report(
        dir,
        title,
        &command_line(),
        &r.stats,
        report::Images {
            plain: &plain,
            rf,
            renormalized: &renormalized,
            shadow_maps: &r.render.shadow_maps,
        },
    )
}

fn run_stats(a: StatsArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&a.stats)
        .map_err(|e| Failure::Input(format!("{}: cannot read: {e}", a.stats.display())))?;
    let stats: RenderStats = serde_json::from_str(&text).map_err(|e| {
        Failure::Input(format!(
            "{}:{}:{}: not pelt statistics: {e}",
            a.stats.display(),
            e.line(),
            e.column()
        ))
    })?;
    stats
        .validate()
        .map_err(|m| Failure::Input(format!("{}: not pelt statistics: {m}", a.stats.display())))?;
    let f = &stats.fits;
    println!(
        "δα: mean {:.5}, sd {:.5} over {} fragments (paper: {})",
        stats.dalpha.mean,
        stats.dalpha.std,
        stats.dalpha.fragments,
        pelt_analysis::paper::dalpha_text()
    );
    println!(
        "n: mean {:.1}, sd {:.2} over {} pixels (paper: {})",
        stats.n.summary.mean,
        stats.n.summary.std,
        stats.n.summary.pixels,
        pelt_analysis::paper::n_text()
    );
    for fit in f.rows() {
        println!(
            "fit {} {}: parameters {:?}, KS {:.4}, χ²/dof {:.3}",
            fit.quantity, fit.family, fit.parameters, fit.ks_distance, fit.chi2_per_dof
        );
    }
    for c in &stats.assumptions {
        println!(
            "{}: {} ({} {:.4}, threshold {}): {}",
            c.assumption,
            c.verdict,
            c.assumption.measure(),
            c.value,
            c.threshold,
            c.reason
        );
    }
    if let Some(dir) = &a.plots {
        report::write_plots(dir, &stats, None)?;
        println!("figures 1 and 2: {}", dir.display());
    }
    Ok(())
}

fn run_renormalize(a: RenormalizeArgs) -> Result<(), Failure> {
    let mut layers = pelt_io::read_layers(&a.input)?;
    check_exr_output(&a.output)?;
    if let Some(p) = &a.png {
        check_output(p)?;
    }
    let model = a.model.unwrap_or(layers.renormalization_model);
    layers
        .compose(a.factor, model)
        .map_err(|m| Failure::Input(format!("{}: {m}", a.input.display())))?;
    write_outputs(&layers, &a.output, a.png.as_deref())?;
    if !a.quiet {
        eprintln!(
            "pelt: renormalized {} with RF {} -> {}",
            a.input.display(),
            a.factor,
            a.output.display()
        );
    }
    Ok(())
}

fn run_points(a: StrandsArgs) -> Result<(), Failure> {
    if a.prim.is_some() || a.time.is_some() {
        return Err(Failure::Input(
            "--prim and --time are for USD strand files, not point files".into(),
        ));
    }
    for path in &a.files {
        let (format, p) = pelt_strands::points::read(path).map_err(|e| Failure::Input(e.to_string()))?;
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for q in &p.positions {
            for c in 0..3 {
                lo[c] = lo[c].min(q[c]);
                hi[c] = hi[c].max(q[c]);
            }
        }
        let radii = p.radii.as_ref().map(|r| {
            let (a, b) = r
                .iter()
                .fold((f32::INFINITY, 0.0f32), |(a, b), &x| (a.min(x), b.max(x)));
            [a, b]
        });
        let attributes: Vec<&str> = [
            ("radius", p.radii.is_some()),
            ("colour", p.colors.is_some()),
            ("velocity", p.velocities.is_some()),
            ("opacity", p.opacities.is_some()),
        ]
        .into_iter()
        .filter_map(|(n, has)| has.then_some(n))
        .collect();
        if a.json {
            println!(
                "{}",
                serde_json::json!({
                    "file": path.display().to_string(), "format": format.to_string(), "points": p.len(),
                    "bounds": [lo, hi], "radius_range": radii, "attributes": attributes,
                })
            );
        } else {
            println!("{}: {format}", path.display());
            println!("  {} points, bounds {:?} .. {:?}", p.len(), lo, hi);
            match radii {
                Some([a, b]) => println!("  radius {a} .. {b}"),
                None => println!("  no radii: the scene's `radius` applies"),
            }
            println!(
                "  attributes: {}",
                if attributes.is_empty() {
                    "position only".to_string()
                } else {
                    attributes.join(", ")
                }
            );
        }
    }
    Ok(())
}

fn run_strands(a: StrandsArgs) -> Result<(), Failure> {
    for path in &a.files {
        let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        let start = Instant::now();
        let select = pelt_strands::usd::Select {
            prim: a.prim.clone(),
            time: a.time,
        };
        let (f, prims) = pelt_strands::read_described(path, &select).map_err(|e| Failure::Input(e.to_string()))?;
        let seconds = start.elapsed().as_secs_f64().max(1e-9);
        let s = &f.curves;
        let (lo, hi) = s.bounds().unwrap_or(([0.0; 3], [0.0; 3]));
        // Fewest and most points per strand; 0 and 0 for a file without any.
        let lengths = || s.offsets.windows(2).map(|w| w[1] - w[0]);
        let per = |k: usize| {
            if k == 0 {
                lengths().min().unwrap_or(0)
            } else {
                lengths().max().unwrap_or(0)
            }
        };
        if a.json {
            println!(
                "{}",
                serde_json::json!({
                    "file": path.display().to_string(), "format": f.format.to_string(), "bytes": bytes,
                    "strands": s.len(), "points": s.points.len(), "points_per_strand": [per(0), per(1)],
                    "bounds": [lo, hi], "widths": s.widths.is_some(), "colors": s.colors.is_some(),
                    "follow_hairs": f.follow_hairs, "seconds": seconds,
                    "megabytes_per_second": bytes as f64 / 1e6 / seconds, "strands_per_second": s.len() as f64 / seconds,
                    "warnings": f.warnings,
                    "prims": prims.iter().map(|p| serde_json::json!({
                        "prim": p.prim, "kind": p.kind.to_string(), "curves": p.curves,
                        "control_points": p.control_points, "skipped": p.skipped, "instances": p.instances,
                    })).collect::<Vec<_>>(),
                })
            );
        } else {
            println!("{}: {}", path.display(), f.format);
            println!(
                "  {} strands, {} points ({}..{} per strand)",
                s.len(),
                s.points.len(),
                per(0),
                per(1)
            );
            println!("  bounds {:?} .. {:?}", lo, hi);
            println!(
                "  widths: {}, colours: {}, follow hairs asked for: {}",
                if s.widths.is_some() { "yes" } else { "no" },
                if s.colors.is_some() { "yes" } else { "no" },
                f.follow_hairs
            );
            if !f.info.is_empty() {
                println!("  info: {}", f.info);
            }
            for p in &prims {
                println!(
                    "  prim {}: {}, {} curves, {} control points{}{}",
                    p.prim,
                    p.kind,
                    p.curves,
                    p.control_points,
                    if p.instances > 1 {
                        format!(", {} instances", p.instances)
                    } else {
                        String::new()
                    },
                    if p.skipped > 0 {
                        format!(", {} left out", p.skipped)
                    } else {
                        String::new()
                    }
                );
            }
            for w in &f.warnings {
                println!("  warning: {w}");
            }
            println!(
                "  read in {:.1} ms ({:.0} MB/s)",
                seconds * 1e3,
                bytes as f64 / 1e6 / seconds
            );
        }
    }
    Ok(())
}

fn run_compare(a: CompareArgs) -> Result<(), Failure> {
    let (test, reference) = (pelt_io::read_layers(&a.test)?, pelt_io::read_layers(&a.reference)?);
    for p in [a.json.as_ref(), a.diff.as_ref()].into_iter().flatten() {
        check_output(p)?;
    }
    let c = pelt_analysis::compare::compare(&test, &reference, a.blur)
        .map_err(|m| Failure::Input(format!("{} against {}: {m}", a.test.display(), a.reference.display())))?;
    if let Some(path) = &a.json {
        pelt_io::write_json(path, &c)?;
    }
    if let Some(path) = &a.diff {
        let d = pelt_analysis::compare::luminance_difference(&test, &reference, a.blur);
        let mut sorted: Vec<f64> = d.iter().map(|v| v.abs()).collect();
        sorted.sort_by(f64::total_cmp);
        let top = sorted[((sorted.len() as f64 * 0.99) as usize).min(sorted.len() - 1)].max(1e-6);
        let title = if a.blur > 0.0 {
            format!("luminance, test − reference (blur σ = {} px)", a.blur)
        } else {
            "luminance, test − reference".to_string()
        };
        let fig = pelt_plot::heat_map(
            c.width,
            c.height,
            &d,
            pelt_plot::Scale {
                min: -top,
                max: top,
                log: false,
            },
            pelt_plot::ColorMap::Diverging,
            &title,
            "ΔY",
        )?;
        write_figure(path, &fig)?;
    }
    if !a.quiet {
        println!("{} against {}", a.test.display(), a.reference.display());
        println!(
            "{}x{}; masks: {} interior, {} edge pixels; SSIM of luminance {:.4}",
            c.width, c.height, c.interior_pixels, c.edge_pixels, c.ssim
        );
        println!("| layer | blur | RMSE R G B A | alpha MAE | mean luminance error: all, interior, edge |");
        println!("| --- | --- | --- | --- | --- |");
        for (name, l) in [("final", &c.image), ("hair", &c.hair)] {
            for (blur, e) in [("none".to_string(), &l.sharp), (format!("σ {}", a.blur), &l.blurred)] {
                let r = e.relative_luminance;
                println!(
                    "| {name} | {blur} | {:.4} {:.4} {:.4} {:.4} | {:.4} | {}, {}, {} |",
                    e.rmse[0],
                    e.rmse[1],
                    e.rmse[2],
                    e.rmse[3],
                    e.alpha_mae,
                    percent(r.all),
                    percent(r.interior),
                    percent(r.edge)
                );
            }
        }
    }
    Ok(())
}
