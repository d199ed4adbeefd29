//! Particles from the command line: point files read and rendered, and
//! every bad file or key refused with exit 2, one located line and no
//! output left behind.

mod common;

use std::path::Path;

use common::{pelt, s, Dir};

const EYE: &str = r#"
[camera]
position = [0.0, 0.0, 5.0]
look_at = [0.0, 0.0, 0.0]
fov = 40.0
resolution = [64, 64]
shutter = [0.0, 1.0]

[ambient]
intensity = 1.0
"#;

fn points_scene(file: &Path, extra: &str) -> String {
    format!("{EYE}\n[[particles]]\nfile = \"{}\"\n{extra}\n", file.display())
}

fn refused(d: &Dir, scene: &Path, says: &[&str]) {
    let o = d.path("o.exr");
    let (code, err) = pelt(&["render", s(scene), "-o", s(&o)]);
    assert_eq!(code, 2, "{}: {err}", scene.display());
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for w in says {
        assert!(err.contains(w), "{}: expected '{w}' in: {err}", scene.display());
    }
    assert!(!o.exists(), "no output is left behind");
}

/// `pelt points --json FILE`: (exit code, stdout).
fn describe(file: &Path) -> (i32, String) {
    let out = std::process::Command::new(common::PELT)
        .args(["points", "--json", s(file)])
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

fn stats(d: &Dir, scene: &Path, extra: &[&str]) -> serde_json::Value {
    let (st, o) = (d.path("s.json"), d.path("o.exr"));
    let mut args = vec!["render", s(scene), "-o", s(&o), "--stats", s(&st), "-q"];
    args.extend_from_slice(extra);
    let (code, err) = pelt(&args);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&std::fs::read_to_string(st).unwrap()).unwrap()
}

#[test]
fn ply_and_csv_points_render_with_their_attributes() {
    let d = Dir::new("points");
    let mut csv = String::from("x,y,z,pscale,Cd_r,Cd_g,Cd_b,v_x,v_y,v_z\n");
    let mut ply = String::from(
        "ply\nformat ascii 1.0\nelement vertex 200\nproperty float x\nproperty float y\nproperty float z\n\
         property float radius\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
    );
    for k in 0..200 {
        let (x, y) = ((k % 20) as f64 * 0.1 - 1.0, (k / 20) as f64 * 0.2 - 1.0);
        csv.push_str(&format!("{x},{y},0,0.01,0.8,0.5,0.2,0.1,0,0\n"));
        ply.push_str(&format!("{x} {y} 0 0.01 255 128 50\n"));
    }
    for (name, text) in [("p.csv", csv), ("p.ply", ply)] {
        let f = d.write(name, &text);
        // `pelt points` describes the file.
        let (code, out) = describe(&f);
        assert_eq!(code, 0, "{out}");
        let j: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(j["points"], 200, "{name}");
        let want: Vec<&str> = if name.ends_with(".csv") {
            vec!["radius", "colour", "velocity"]
        } else {
            vec!["radius", "colour"]
        };
        assert_eq!(j["attributes"], serde_json::json!(want), "{name}");
        let v = stats(&d, &d.write("s.toml", &points_scene(&f, "")), &[]);
        assert_eq!(v["particles"], 200, "{name}");
        assert_eq!(v["hairs"], 0);
        let frags = v["particle_dalpha"]["fragments"].as_u64().unwrap();
        assert!(frags >= 200, "{name}: {frags}");
        // Copies at density 3 stand around each point.
        let dense = stats(
            &d,
            &d.write("s.toml", &points_scene(&f, "spread = 0.02")),
            &["--density", "3"],
        );
        assert_eq!(dense["particles"], 600, "{name}");
    }
}

#[test]
fn bad_point_files_are_refused_with_their_place() {
    let d = Dir::new("badpoints");
    let header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    let mut truncated = header.as_bytes().to_vec();
    truncated.extend([0u8; 30]); // 36 bytes are promised
    std::fs::write(d.path("short.ply"), &truncated).unwrap();
    for (name, text, says) in [
        ("nan.csv", "x,y,z,radius\n0,0,0,0.1\n1,nan,0,0.1\n", vec!["nan.csv:3:", "point 1: position"]),
        ("neg.csv", "x,y,z,radius\n0,0,0,-0.1\n", vec!["neg.csv:2:", "radius -0.1"]),
        ("cols.csv", "x,y,z,radius\n0,0,0\n", vec!["cols.csv:2:", "3 values"]),
        ("word.csv", "x,y,z,radius\n0,0,zero,1\n", vec!["word.csv:2:", "'zero' is not a number"]),
        ("nopos.csv", "a,b,c\n1,2,3\n", vec!["nopos.csv:1:", "no position"]),
        ("empty.csv", "", vec!["empty.csv: empty"]),
        ("noradius.csv", "x,y,z\n0,0,0\n", vec!["no radii", "set `radius`"]),
        ("head.ply", "ply\nformat ascii 1.0\nelement vertex 1\n", vec!["head.ply:4:", "end_header"]),
        ("count.ply", "ply\nformat ascii 1.0\nelement vertex -1\nend_header\n", vec!["count.ply:3:", "count '-1'"]),
        ("v.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nproperty float radius\nend_header\n0 0 inf 1\n", vec!["v.ply:9:", "not finite"]),
        ("x.txt", "x,y,z\n", vec!["unknown point format '.txt'"]),
    ] {
        let f = d.write(name, text);
        refused(&d, &d.write("s.toml", &points_scene(&f, "")), &says);
    }
    let f = d.path("short.ply");
    refused(
        &d,
        &d.write("s.toml", &points_scene(&f, "radius = 0.1")),
        &["short.ply: byte", "the file ends"],
    );
    let missing = d.path("missing.ply");
    refused(
        &d,
        &d.write("s.toml", &points_scene(&missing, "")),
        &["particles[0].file", "missing.ply"],
    );
}

#[test]
fn bad_particle_keys_are_refused_with_their_line() {
    let d = Dir::new("badkeys");
    for (extra, says) in [
        ("emitter = \"box\"\nmin = [0, 0, 0]\nmax = [1, 1, 1]\nradius = 0.01", vec!["particles[0].count", "needs `count`"]),
        ("emitter = \"box\"\ncount = -3\nradius = 0.01", vec!["particles[0].count"]),
        ("emitter = \"box\"\ncount = 3\nmin = [0, 0, 0]\nmax = [1, 1, 1]", vec!["particles[0].radius", "needs `radius`"]),
        ("emitter = \"box\"\ncount = 3\nmin = [0, 0, 0]\nmax = [-1, 1, 1]\nradius = 0.1", vec!["particles[0].max", "below min"]),
        ("emitter = \"sphere\"\ncount = 3\nradius = 0.1\ncenter = [0, 0, 0]", vec!["particles[0].extent"]),
        ("emitter = \"surface\"\ncount = 3\nradius = 0.1\nsurface = \"nothing\"", vec!["particles[0].surface", "no surface is named 'nothing'"]),
        ("emitter = \"cloud\"\ncount = 3\nradius = 0.1", vec!["particles[0].emitter", "cloud"]),
        ("emitter = \"box\"\ncount = 3\nradius = nan\nmin = [0, 0, 0]\nmax = [1, 1, 1]", vec!["particles[0].radius", "NaN"]),
        ("emitter = \"box\"\ncount = 3\nradius = 0.1\nradius_distribution = \"uniform\"\nradius_spread = 2\nmin = [0, 0, 0]\nmax = [1, 1, 1]", vec!["radius_spread", "at most 1"]),
        ("emitter = \"box\"\nfile = \"a.ply\"\ncount = 3\nradius = 0.1", vec!["particles[0].file", "not both"]),
        ("count = 3\nradius = 0.1", vec!["particles[0].emitter", "need an `emitter`"]),
        ("emitter = \"box\"\ncount = 3\nradius = 0.1\nmin = [0, 0, 0]\nmax = [1, 1, 1]\nvelocity = [0, inf, 0]", vec!["particles[0].velocity"]),
        ("emitter = \"box\"\ncount = 3\nradius = 0.1\nmin = [0, 0, 0]\nmax = [1, 1, 1]\nopacity = 1.5", vec!["particles[0].opacity"]),
        ("emitter = \"box\"\ncount = 5000000000\nradius = 0.1\nmin = [0, 0, 0]\nmax = [1, 1, 1]", vec!["5000000000 hairs and particles in all"]),
    ] {
        refused(&d, &d.write("s.toml", &format!("{EYE}\n[[particles]]\n{extra}\n")), &says);
    }
    let shutter = EYE.replace("shutter = [0.0, 1.0]", "shutter = [1.0, 0.0]");
    refused(&d, &d.write("s.toml", &shutter), &["camera.shutter", "open <= close"]);
}
