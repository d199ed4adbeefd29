//! End-to-end tests of the `pelt` binary: outputs, determinism, the
//! renormalize post-process, and bad input.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{pelt, s, shared, Dir, PELT, SMALL};

#[test]
fn render_writes_exr_png_and_stats() {
    let d = Dir::new("outputs");
    let scene = d.write("small.toml", SMALL);
    let (exr, png, stats) = (d.path("a.exr"), d.path("a.png"), d.path("a.json"));
    let (code, err) = pelt(&[
        "render",
        s(&scene),
        "-o",
        s(&exr),
        "--png",
        s(&png),
        "--stats",
        s(&stats),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.is_empty(), "--quiet printed: {err}");
    let layers = pelt_io::read_layers(&exr).unwrap();
    assert_eq!((layers.width, layers.height), (96, 80));
    assert!(layers.hair_n.iter().any(|&n| n > 0.0));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    let frags = j["dalpha"]["fragments"].as_u64().unwrap();
    let hist: u64 = j["dalpha"]["histogram"]["counts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_u64().unwrap())
        .sum();
    assert_eq!(hist, frags, "the δα histogram counts every fragment");
    // n's histogram counts every pixel with hair; its mean matches the layer.
    let with_hair = layers.hair_n.iter().filter(|&&n| n > 0.0).count() as u64;
    assert_eq!(j["n"]["pixels"].as_u64().unwrap(), with_hair);
    let n_sum: f64 = layers.hair_n.iter().map(|&n| n as f64).sum();
    assert_eq!(n_sum as u64, frags, "Σn over pixels is the fragment count");
    assert!((j["n"]["mean"].as_f64().unwrap() - n_sum / with_hair as f64).abs() < 1e-9);
}

#[test]
fn output_is_bit_identical_across_thread_counts() {
    let d = Dir::new("threads");
    let scene = d.write("small.toml", SMALL);
    let mut images = Vec::new();
    for hiding in ["depth", "unordered", "exact"] {
        let (a, b) = (d.path(&format!("{hiding}1.exr")), d.path(&format!("{hiding}2.exr")));
        for (out, threads) in [(&a, "1"), (&b, "2")] {
            let args = [
                "render",
                s(&scene),
                "-o",
                s(out),
                "--threads",
                threads,
                "--hiding",
                hiding,
                "-q",
            ];
            let (code, err) = pelt(&args);
            assert_eq!(code, 0, "{err}");
        }
        let bytes = std::fs::read(&a).unwrap();
        assert_eq!(bytes, std::fs::read(&b).unwrap(), "hiding {hiding}");
        images.push(pelt_io::read_layers(&a).unwrap());
    }
    // The modes differ in the hair layer, and only there: n and δα are
    // every mode's own.
    let (depth, exact) = (&images[0], &images[2]);
    assert_ne!(depth.hair, exact.hair);
    assert_eq!(depth.hair_n, exact.hair_n);
    assert_eq!(depth.hair_dalpha, exact.hair_dalpha);
    // A deep shadow map too: its fragments come in depth order, ties in
    // the order of the hairs, whatever the threads.
    let deep = d.write(
        "deep.toml",
        &SMALL.replace(
            "intensity = 1.5\n",
            "intensity = 1.5\nshadow_map = { kind = \"deep\", resolution = 256 }\n",
        ),
    );
    let (a, b) = (d.path("deep1.exr"), d.path("deep2.exr"));
    for (out, threads) in [(&a, "1"), (&b, "2")] {
        let (code, err) = pelt(&["render", s(&deep), "-o", s(out), "--threads", threads, "-q"]);
        assert_eq!(code, 0, "{err}");
    }
    assert_eq!(
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        "deep shadow map"
    );
    assert_ne!(
        pelt_io::read_layers(&a).unwrap().hair,
        depth.hair,
        "the deep map shades otherwise"
    );
}

#[test]
fn renormalize_of_a_saved_render_equals_rendering_with_the_factor() {
    // For the image-space estimators (paper, repeat); the default, pooled,
    // needs the fragment layer of a render made with the factor. Without
    // shadows: renormalized shadows are cast at render time (each
    // light-view fragment standing for RF hairs), so a render with the
    // factor is shadowed more deeply than one recomposed from RF 1. Nor
    // the contrast of each hair's brightness variation, which renormalizing
    // narrows when the hairs are shaded (`renormalization_contrast`).
    let d = Dir::new("renorm");
    let scene = d.write(
        "small.toml",
        &(SMALL.replace("intensity = 1.5\n", "intensity = 1.5\nshadows = false\n")
            + "\n[render]\nrenormalization_contrast = false\n"),
    );
    let (plain, direct, post) = (d.path("plain.exr"), d.path("direct.exr"), d.path("post.exr"));
    let paper = ["--model", "paper"];
    assert_eq!(
        pelt(&["render", s(&scene), "-o", s(&plain), "-q", paper[0], paper[1]]).0,
        0
    );
    assert_eq!(
        pelt(&[
            "render",
            s(&scene),
            "-o",
            s(&direct),
            "--renormalize",
            "15",
            "-q",
            paper[0],
            paper[1]
        ])
        .0,
        0
    );
    let (code, err) = pelt(&["renormalize", s(&plain), "--factor", "15", "-o", s(&post), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(std::fs::read(&direct).unwrap(), std::fs::read(&post).unwrap());
    // The default model keeps its fragment layer: a pooled render at RF 15
    // recomposed at 15 is itself.
    let (pooled, again) = (d.path("pooled.exr"), d.path("again.exr"));
    assert_eq!(
        pelt(&["render", s(&scene), "-o", s(&pooled), "--renormalize", "15", "-q"]).0,
        0
    );
    let (code, err) = pelt(&["renormalize", s(&pooled), "--factor", "15", "-o", s(&again), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(std::fs::read(&pooled).unwrap(), std::fs::read(&again).unwrap());
    assert!(pelt_io::read_layers(&pooled).unwrap().fragment.is_some());
    // And renormalizing really changed the image.
    let (p, q) = (
        pelt_io::read_layers(&plain).unwrap(),
        pelt_io::read_layers(&post).unwrap(),
    );
    assert_eq!(p.hair, q.hair, "the stored hair layer is before renormalization");
    let alpha = |l: &pelt_core::Layers| l.beauty.iter().map(|px| px[3] as f64).sum::<f64>();
    assert!(alpha(&q) > alpha(&p) * 1.05);
}

#[test]
fn density_renders_a_superset_of_hairs() {
    let d = Dir::new("density");
    let scene = d.write("small.toml", SMALL);
    let (a, b) = (d.path("k1.json"), d.path("k3.json"));
    let (x, y) = (d.path("k1.exr"), d.path("k3.exr"));
    assert_eq!(pelt(&["render", s(&scene), "-o", s(&x), "--stats", s(&a), "-q"]).0, 0);
    assert_eq!(
        pelt(&[
            "render",
            s(&scene),
            "-o",
            s(&y),
            "--stats",
            s(&b),
            "--density",
            "3",
            "-q"
        ])
        .0,
        0
    );
    let ja: serde_json::Value = serde_json::from_slice(&std::fs::read(&a).unwrap()).unwrap();
    let jb: serde_json::Value = serde_json::from_slice(&std::fs::read(&b).unwrap()).unwrap();
    assert_eq!(jb["hairs"].as_u64().unwrap(), 9000);
    let (fa, fb) = (
        ja["dalpha"]["fragments"].as_f64().unwrap(),
        jb["dalpha"]["fragments"].as_f64().unwrap(),
    );
    // Three times the hairs, about three times the fragments.
    assert!((fb / fa - 3.0).abs() < 0.15, "{fa} {fb}");
    let (la, lb) = (pelt_io::read_layers(&x).unwrap(), pelt_io::read_layers(&y).unwrap());
    assert!(
        la.hair_n.iter().zip(&lb.hair_n).all(|(p, q)| q >= p),
        "every pixel keeps its hairs"
    );
}

/// Runs a render that must fail with exit code 2 and a one-line message
/// containing `expect`, leaving no output file.
fn bad(name: &str, scene: &str, expect: &[&str]) {
    let d = Dir::new(name);
    let path = d.write("bad.toml", scene);
    let out = d.path("out.exr");
    let (code, err) = pelt(&["render", s(&path), "-o", s(&out), "--png", s(&d.path("out.png"))]);
    assert_eq!(code, 2, "{name}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{name}: not one line: {err}");
    assert!(err.starts_with("pelt: error: "), "{err}");
    for e in expect {
        assert!(err.contains(e), "{name}: '{e}' not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        d.outputs(&["bad.toml"]),
        Vec::<String>::new(),
        "{name}: files were written"
    );
}

#[test]
fn unknown_key_is_an_error() {
    bad(
        "unknown",
        &SMALL.replace("seed = 11", "seeed = 11"),
        &["bad.toml:24:1", "unknown field `seeed`"],
    );
}

#[test]
fn wrong_type_is_an_error() {
    bad(
        "type",
        &SMALL.replace("count = 3000", "count = \"many\""),
        &["bad.toml:23:9", "groom[0].count", "expected u64"],
    );
}

#[test]
fn negative_count_is_an_error() {
    bad(
        "negative",
        &SMALL.replace("count = 3000", "count = -3000"),
        &["bad.toml:23:9", "groom[0].count", "-3000"],
    );
}

#[test]
fn zero_resolution_is_an_error() {
    bad(
        "zero",
        &SMALL.replace("[96, 80]", "[96, 0]"),
        &[
            "bad.toml:6:",
            "camera.resolution",
            "0 is out of range: expected a whole number from 1",
        ],
    );
}

#[test]
fn nan_is_an_error() {
    bad(
        "nan",
        &SMALL.replace("radius = 0.7", "radius = nan"),
        &["bad.toml:18:10", "sphere[0].radius", "NaN"],
    );
}

#[test]
fn unknown_surface_is_an_error() {
    bad(
        "surface",
        &SMALL.replace("surface = \"ball\"", "surface = \"bal\""),
        &["bad.toml:22:11", "groom[0].surface", "'bal'"],
    );
}

#[test]
fn missing_mesh_file_is_an_error() {
    let scene = format!("{SMALL}\n[[mesh]]\nname = \"m\"\nfile = \"nowhere.obj\"\n");
    bad("mesh", &scene, &["bad.toml:36:8", "mesh[0].file", "nowhere.obj"]);
}

#[test]
fn malformed_toml_is_an_error() {
    bad("syntax", &SMALL.replace("[ambient]", "[ambient"), &["bad.toml:8:"]);
}

#[test]
fn missing_scene_is_an_error() {
    let d = Dir::new("missing");
    let (code, err) = pelt(&["render", s(&d.path("none.toml")), "-o", s(&d.path("o.exr"))]);
    assert_eq!(code, 2);
    assert!(err.contains("none.toml") && err.contains("cannot read scene"), "{err}");
    assert_eq!(d.outputs(&[]), Vec::<String>::new());
}

#[test]
fn bad_command_line_values_are_errors() {
    let d = Dir::new("flags");
    let scene = d.write("small.toml", SMALL);
    for args in [["--density", "-2"], ["--renormalize", "nan"], ["--threads", "0"]] {
        let (code, err) = pelt(&["render", s(&scene), "-o", s(&d.path("o.exr")), args[0], args[1]]);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(!err.contains("panicked"));
    }
    // An output folder that does not exist fails before rendering.
    let (code, err) = pelt(&["render", s(&scene), "-o", "/nonexistent/dir/o.exr"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/dir/o.exr"), "{err}");
    assert_eq!(d.outputs(&["small.toml"]), Vec::<String>::new());
}

#[test]
fn renormalize_rejects_foreign_files() {
    if shared().is_none() {
        return;
    }
    let d = Dir::new("foreign");
    let not_exr = d.write("x.exr", "this is not an image");
    let (code, err) = pelt(&["renormalize", s(&not_exr), "--factor", "2", "-o", s(&d.path("y.exr"))]);
    assert_eq!(code, 2);
    assert!(err.contains("x.exr") && err.contains("OpenEXR"), "{err}");
    assert!(!d.path("y.exr").exists());
}

/// The shared real data, beside the checkout.
fn real(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/real")
        .join(path)
}

fn strands_scene(file: &Path, extra: &str) -> String {
    format!(
        r#"
[camera]
frame = "all"
direction = [0.0, 0.0, -1.0]
resolution = [120, 100]

[ambient]
intensity = 1.0

[[strands]]
file = "{}"
width = 0.05
root_color = [0.5, 0.4, 0.3]
{extra}
"#,
        file.display()
    )
}

#[test]
fn real_strands_render_and_frame_themselves() {
    if shared().is_none() {
        return;
    }
    let d = Dir::new("strands");
    let scene = d.write(
        "tail.toml",
        &strands_scene(&real("tressfx3-amd/ponytail/tail.tfx"), "follow_hairs = 2"),
    );
    let (exr, stats) = (d.path("t.exr"), d.path("t.json"));
    let (code, err) = pelt(&["render", s(&scene), "-o", s(&exr), "--stats", s(&stats), "-q"]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert_eq!(
        j["hairs"].as_u64().unwrap(),
        474 * 3,
        "guides and two follow hairs each"
    );
    let layers = pelt_io::read_layers(&exr).unwrap();
    // Framed: hair reaches close to the image border on some side, and
    // never past it (nothing is cut off).
    let (w, h) = (layers.width as usize, layers.height as usize);
    let covered: Vec<(usize, usize)> = (0..w * h)
        .filter(|&i| layers.hair_n[i] > 0.0)
        .map(|i| (i % w, i / w))
        .collect();
    assert!(covered.len() > 500);
    let (x0, x1) = (
        covered.iter().map(|p| p.0).min().unwrap(),
        covered.iter().map(|p| p.0).max().unwrap(),
    );
    let (y0, y1) = (
        covered.iter().map(|p| p.1).min().unwrap(),
        covered.iter().map(|p| p.1).max().unwrap(),
    );
    assert!(
        x0 > 0 && y0 > 0 && x1 < w - 1 && y1 < h - 1,
        "cut off: {x0}..{x1} x {y0}..{y1}"
    );
    assert!(
        x0 < 12 || y0 < 12 || x1 > w - 13 || y1 > h - 13,
        "not framed: {x0}..{x1} x {y0}..{y1}"
    );
}

#[test]
fn density_adds_follow_hairs_to_imported_strands() {
    if shared().is_none() {
        return;
    }
    let d = Dir::new("strands-density");
    let scene = d.write(
        "s.toml",
        &strands_scene(
            &real("sintel-tressfx-opengl/GEO-sintel_hair_emit.001-sintel_hair.tfx"),
            "",
        ),
    );
    let (a, b) = (d.path("a.exr"), d.path("b.exr"));
    assert_eq!(pelt(&["render", s(&scene), "-o", s(&a), "-q"]).0, 0);
    assert_eq!(pelt(&["render", s(&scene), "-o", s(&b), "-q", "--density", "4"]).0, 0);
    let (la, lb) = (pelt_io::read_layers(&a).unwrap(), pelt_io::read_layers(&b).unwrap());
    let (na, nb): (f32, f32) = (la.hair_n.iter().sum(), lb.hair_n.iter().sum());
    assert!(nb > 3.0 * na, "{na} {nb}");
    assert!(la.hair_n.iter().zip(&lb.hair_n).all(|(p, q)| q >= p));
}

#[test]
fn damaged_strand_files_are_errors() {
    if shared().is_none() {
        return;
    }
    let d = Dir::new("bad-strands");
    let bytes = std::fs::read(real("tressfx3-amd/ponytail/tail.tfx")).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "truncated.tfx",
            bytes[..bytes.len() - 100].to_vec(),
            "474 strands of 16 vertices",
        ),
        (
            "signature.tfx",
            [b"XXXX".as_slice(), &bytes[4..]].concat(),
            "byte 0: wrong signature",
        ),
        (
            "count.tfx",
            {
                let mut b = bytes.clone();
                b[4..8].copy_from_slice(&1000u32.to_le_bytes());
                b
            },
            "1000 strands",
        ),
        (
            "nan.tfx",
            {
                let mut b = bytes.clone();
                b[296 + 12 * 20..296 + 12 * 20 + 4].copy_from_slice(&f32::NAN.to_le_bytes());
                b
            },
            "byte 536: strand 1: point 4 of the strand is not finite",
        ),
        (
            "zero.tfx",
            {
                let mut b = bytes.clone();
                let p = b[296..308].to_vec();
                for k in 1..16 {
                    b[296 + 12 * k..296 + 12 * (k + 1)].copy_from_slice(&p);
                }
                b
            },
            "strand 0: strand has zero length",
        ),
    ];
    for (name, data, expect) in cases {
        let file = d.path(name);
        std::fs::write(&file, data).unwrap();
        let scene = d.write("s.toml", &strands_scene(&file, ""));
        let out = d.path("o.exr");
        let (code, err) = pelt(&["render", s(&scene), "-o", s(&out)]);
        assert_eq!(code, 2, "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(
            err.contains(name) && err.contains(expect),
            "{name}: '{expect}' not in {err}"
        );
        assert!(err.contains("s.toml:11:8: strands[0].file"), "{err}");
        assert!(!out.exists());
        let (code, err) = pelt(&["strands", s(&file)]);
        assert_eq!(code, 2, "{err}");
    }
}

#[test]
fn strands_command_describes_a_file() {
    if shared().is_none() {
        return;
    }
    let out = Command::new(PELT)
        .args(["strands", "--json", s(&real("tressfx4-ratboy/Ratboy_mohawk.tfx"))])
        .output()
        .unwrap();
    assert!(out.status.success());
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["strands"], 2228);
    assert_eq!(j["points"], 2228 * 32);
    assert_eq!(j["format"], "TressFX .tfx v4");
}

fn stats_of(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn models_and_compensations_render_and_report() {
    let d = Dir::new("models");
    let scene = d.write("small.toml", SMALL);
    let run = |name: &str, extra: &[&str]| {
        let (exr, json) = (d.path(&format!("{name}.exr")), d.path(&format!("{name}.json")));
        let mut args = vec![
            "render",
            s(&scene),
            "-o",
            s(&exr),
            "--stats",
            s(&json),
            "-q",
            "--renormalize",
            "4",
        ];
        args.extend_from_slice(extra);
        let (code, err) = pelt(&args);
        assert_eq!(code, 0, "{name}: {err}");
        (pelt_io::read_layers(&exr).unwrap(), stats_of(&json))
    };
    let (paper, _) = run("paper", &[]);
    let (repeat, _) = run("repeat", &["--model", "repeat"]);
    let (fragment, _) = run("fragment", &["--model", "fragment"]);
    let (widen, ws) = run("widen", &["--compensation", "widen"]);
    let (opacity, os) = run("opacity", &["--compensation", "opacity"]);
    let alpha = |l: &pelt_core::Layers| l.renormalized_hair().iter().map(|p| p[3] as f64).sum::<f64>();
    let a = alpha(&paper);
    // Every estimator aims at the coverage of 4x the hairs: within 15% of each other.
    for (name, l) in [
        ("repeat", &repeat),
        ("fragment", &fragment),
        ("widen", &widen),
        ("opacity", &opacity),
    ] {
        assert!((alpha(l) / a - 1.0).abs() < 0.15, "{name}: {} vs {a}", alpha(l));
    }
    // The compensation's area scale is Cook et al.'s eq. 6 for its measured r.
    let c = &ws["compensation"];
    let r = c["coverage_per_hair"][0].as_f64().unwrap();
    let s_ = c["area_scale"][0].as_f64().unwrap();
    assert!((s_ - (1.0 - (1.0 - r).powi(4)) / r).abs() < 1e-9, "{r} {s_}");
    assert!((c["contrast"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    // Geometry carries the compensation, so the image is not renormalized
    // again: the file is composed with RF 1, the statistics keep RF 4.
    assert_eq!(widen.renormalization_factor, 1.0);
    assert_eq!(ws["renormalization_factor"].as_f64().unwrap(), 4.0);
    assert_eq!(widen.beauty, {
        let mut l = widen.clone();
        l.compose(1.0, pelt_core::renormalize::Model::Paper).unwrap();
        l.beauty
    });
    // Opacity widens thin ribbons to a pixel: more fragments, each fainter.
    let f = |j: &serde_json::Value| j["dalpha"]["fragments"].as_f64().unwrap();
    assert!(f(&os) > 1.5 * f(&ws), "{} {}", f(&os), f(&ws));
}

#[test]
fn fragment_model_needs_its_own_factor() {
    let d = Dir::new("fragment");
    let scene = d.write("small.toml", SMALL);
    let exr = d.path("f.exr");
    assert_eq!(
        pelt(&[
            "render",
            s(&scene),
            "-o",
            s(&exr),
            "-q",
            "--renormalize",
            "4",
            "--model",
            "fragment"
        ])
        .0,
        0
    );
    let (code, err) = pelt(&["renormalize", s(&exr), "--factor", "3", "-o", s(&d.path("x.exr"))]);
    assert_eq!(code, 2);
    assert!(err.contains("rendered for RF 4, not 3"), "{err}");
    assert!(!d.path("x.exr").exists());
    // Another model recomposes from the stored hair layer.
    let (code, err) = pelt(&[
        "renormalize",
        s(&exr),
        "--factor",
        "3",
        "--model",
        "paper",
        "-o",
        s(&d.path("y.exr")),
    ]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn compare_reports_and_refuses_mismatches() {
    let d = Dir::new("compare");
    let scene = d.write("small.toml", SMALL);
    let (a, b) = (d.path("a.exr"), d.path("b.exr"));
    assert_eq!(pelt(&["render", s(&scene), "-o", s(&a), "-q"]).0, 0);
    assert_eq!(
        pelt(&["render", s(&scene), "-o", s(&b), "-q", "--renormalize", "3"]).0,
        0
    );
    let (json, diff) = (d.path("c.json"), d.path("diff.png"));
    let (code, err) = pelt(&["compare", s(&a), s(&a), "--json", s(&json), "-q"]);
    assert_eq!(code, 0, "{err}");
    let j = stats_of(&json);
    assert_eq!(j["image"]["sharp"]["rmse"][0].as_f64().unwrap(), 0.0);
    assert!((j["ssim"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    let (code, err) = pelt(&[
        "compare",
        s(&a),
        s(&b),
        "--json",
        s(&json),
        "--diff",
        s(&diff),
        "--blur",
        "1.5",
        "-q",
    ]);
    assert_eq!(code, 0, "{err}");
    let j = stats_of(&json);
    assert!(
        j["image"]["blurred"]["relative_luminance"]["all"].as_f64().unwrap() < -0.05,
        "RF 1 is darker than RF 3"
    );
    assert!(std::fs::read(&diff).unwrap().starts_with(b"\x89PNG"));
    // A different size, and a file that is not a pelt render.
    let small = d.write("small2.toml", &SMALL.replace("[96, 80]", "[64, 80]"));
    let c = d.path("c.exr");
    assert_eq!(pelt(&["render", s(&small), "-o", s(&c), "-q"]).0, 0);
    let (code, err) = pelt(&["compare", s(&a), s(&c)]);
    assert_eq!(code, 2);
    assert!(err.contains("differ in size: 96x80 against 64x80"), "{err}");
    let junk = d.write("junk.exr", "junk");
    let (code, err) = pelt(&["compare", s(&a), s(&junk)]);
    assert_eq!(code, 2);
    assert!(err.contains("junk.exr"), "{err}");
}

#[test]
fn stats_command_plots_from_a_saved_file() {
    let d = Dir::new("stats-cmd");
    let scene = d.write("small.toml", SMALL);
    let json = d.path("s.json");
    assert_eq!(
        pelt(&[
            "render",
            s(&scene),
            "-o",
            s(&d.path("a.exr")),
            "--stats",
            s(&json),
            "-q"
        ])
        .0,
        0
    );
    let out = Command::new(PELT)
        .args(["stats", s(&json), "--plots", s(&d.path("plots"))])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("fit δα Gaussian") && text.contains("homogeneity: "),
        "{text}"
    );
    for f in ["fig1_dalpha.png", "fig2_n.png"] {
        assert!(std::fs::read(d.path("plots").join(f)).unwrap().starts_with(b"\x89PNG"));
    }
    let bad = d.write("bad.json", "{\"width\": 3}");
    let (code, err) = pelt(&["stats", s(&bad)]);
    assert_eq!(code, 2);
    assert!(
        err.contains("bad.json:1:") && err.contains("not pelt statistics"),
        "{err}"
    );
    // Well-formed JSON that would make the plots index out of range, or a
    // fit of the wrong family in a slot: refused before anything is drawn.
    let good: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let mut short = good.clone();
    short["dalpha"]["histogram"]["edges"] = serde_json::json!([0.0]);
    let mut swapped = good.clone();
    swapped["fits"]["dalpha_gaussian"] = good["fits"]["n_poisson"].clone();
    let mut unknown = good.clone();
    unknown["assumptions"][0]["name"] = serde_json::json!("luck");
    for (name, v, says) in [
        ("short.json", short, "dalpha.histogram: 1 edges for 100 bins"),
        ("swapped.json", swapped, "fit model 'poisson' where 'gaussian' belongs"),
        ("unknown.json", unknown, "unknown assumption 'luck'"),
    ] {
        let p = d.write(name, &v.to_string());
        let (code, err) = pelt(&["stats", s(&p), "--plots", s(&d.path("plots2"))]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(name) && err.contains(says), "{name}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
    assert!(!d.path("plots2").exists(), "nothing drawn for bad statistics");
}

#[test]
fn a_render_over_the_memory_budget_is_refused_before_it_starts() {
    let d = Dir::new("budget");
    let scene = d.write("small.toml", SMALL);
    let out = d.path("a.exr");
    let (code, err) = pelt(&["render", s(&scene), "-o", s(&out), "--max-memory", "0.0001", "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("budget 0.00 GiB") && err.contains("camera.resolution"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!out.exists());
    let (code, err) = pelt(&["render", s(&scene), "-o", s(&out), "--max-memory", "1", "-q"]);
    assert_eq!(code, 0, "{err}");
}
