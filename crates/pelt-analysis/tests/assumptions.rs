//! Each of the paper's assumptions holds on its example and warns on a
//! scene built to break it.

use std::path::Path;

use pelt_analysis::assumptions::ensemble;
use pelt_analysis::{paper, RenderStats};
use pelt_core::measure::DalphaAccumulator;
use pelt_core::{RenderOptions, SceneFile, World};

/// A render's statistics and its δα sample.
struct Rendered {
    stats: RenderStats,
    dalpha: DalphaAccumulator,
}

fn render(world: &World, options: &RenderOptions) -> Rendered {
    let r = pelt_core::render(world, options).expect("within the limits");
    Rendered {
        stats: RenderStats::of(&r),
        dalpha: r.measurements.dalpha,
    }
}

fn world(text: &str) -> World {
    World::build(&SceneFile::parse(Path::new("test.toml"), text.to_string()).unwrap()).unwrap()
}

fn verdict(r: &Rendered, name: &str) -> (bool, f64) {
    let c = r
        .stats
        .assumptions
        .iter()
        .find(|c| c.assumption.name() == name)
        .unwrap();
    (c.holds(), c.value)
}

const VIEW: &str = r#"
[camera]
projection = "orthographic"
position = [0.0, 0.0, 10.0]
look_at = [0.0, 0.0, 0.0]
width = 4.2
resolution = [256, 128]

[ambient]
intensity = 1.0
"#;

fn sheet(name: &str, x0: f64, x1: f64) -> String {
    format!(
        "[[nurbs]]\nname = \"{name}\"\ndegree_u = 1\ndegree_v = 1\ncontrol_points = [[[{x0}, -1.0, 0.0], [{x0}, 1.0, 0.0]], [[{x1}, -1.0, 0.0], [{x1}, 1.0, 0.0]]]\n"
    )
}

fn fur(surface: &str, width: f64, count: u64, extra: &str) -> String {
    format!(
        "[[groom]]\nsurface = \"{surface}\"\ncount = {count}\nseed = 5\nlength = 0.25\nroot_width = {width}\ncomb = [1.0, 0.3, 0.0]\ncomb_weight = 0.7\njitter = 0.5\nroot_color = [0.5, 0.5, 0.5]\n{extra}\n"
    )
}

fn the_paper() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/paper.toml")).unwrap()
}

#[test]
fn the_papers_example_holds_every_assumption() {
    let w = world(&the_paper());
    let sparse = render(&w, &RenderOptions::default());
    for name in ["homogeneity", "independence", "depth order"] {
        let (holds, value) = verdict(&sparse, name);
        assert!(holds, "{name}: {value}");
    }
    let dense = render(
        &w,
        &RenderOptions {
            density: 2.0,
            ..Default::default()
        },
    );
    let e = ensemble(&sparse.dalpha, &dense.dalpha, 2.0);
    assert!(e.holds(), "{e:?}");
}

#[test]
fn widths_that_change_across_the_surface_break_homogeneity() {
    let scene = format!(
        "{VIEW}{}{}{}{}",
        sheet("left", -2.0, 0.0),
        sheet("right", 0.0, 2.0),
        fur("left", 0.001, 8000, ""),
        fur("right", 0.006, 8000, "")
    );
    let r = render(&world(&scene), &RenderOptions::default());
    let (holds, value) = verdict(&r, "homogeneity");
    assert!(!holds, "homogeneity held at {value}");
    // The same scene with equal widths holds.
    let even = format!(
        "{VIEW}{}{}{}{}",
        sheet("left", -2.0, 0.0),
        sheet("right", 0.0, 2.0),
        fur("left", 0.002, 8000, ""),
        fur("right", 0.002, 8000, "")
    );
    let r = render(&world(&even), &RenderOptions::default());
    assert!(verdict(&r, "homogeneity").0, "{:?}", verdict(&r, "homogeneity"));
}

#[test]
fn hairs_in_clumps_break_independence() {
    let clumped = format!(
        "{VIEW}{}{}",
        sheet("s", -2.0, 2.0),
        fur("s", 0.002, 16000, "clump_size = 0.5\nclump_width_variation = 0.9")
    );
    let r = render(&world(&clumped), &RenderOptions::default());
    let (holds, value) = verdict(&r, "independence");
    assert!(!holds, "independence held at {value}");
    let loose = format!("{VIEW}{}{}", sheet("s", -2.0, 2.0), fur("s", 0.002, 16000, ""));
    let r = render(&world(&loose), &RenderOptions::default());
    assert!(verdict(&r, "independence").0, "{:?}", verdict(&r, "independence"));
}

#[test]
fn too_few_hairs_break_the_ensemble() {
    let few = format!(
        "{VIEW}{}{}",
        sheet("s", -2.0, 2.0),
        fur("s", 0.002, 12, "length_variation = 0.8")
    );
    let w = world(&few);
    let sparse = render(&w, &RenderOptions::default());
    let dense = render(
        &w,
        &RenderOptions {
            density: 8.0,
            ..Default::default()
        },
    );
    let e = ensemble(&sparse.dalpha, &dense.dalpha, 8.0);
    assert!(!e.holds(), "{e:?}");
}

#[test]
fn the_papers_example_lands_near_the_papers_figures() {
    let r = render(&world(&the_paper()), &RenderOptions::default());
    let s = &r.stats;
    assert!((s.hairs, s.width, s.height) == (120_000, 512, 384));
    // Mean δα 0.0027 (paper), to 10%.
    assert!(
        (s.dalpha.mean - paper::DALPHA_MEAN).abs() < 0.1 * paper::DALPHA_MEAN,
        "{}",
        s.dalpha.mean
    );
    // Interior pixels 30–70 hairs, edge pixels 200–470 (medians inside).
    let (i, e) = (&s.regions.interior, &s.regions.silhouette);
    assert!(paper::N_INTERIOR.contains(i.p50 as f64), "interior median {}", i.p50);
    assert!(paper::N_EDGE.contains(e.p50 as f64), "edge median {}", e.p50);
    assert!(e.p50 > 4 * i.p50, "edges hold many times the interior's hairs");
}
