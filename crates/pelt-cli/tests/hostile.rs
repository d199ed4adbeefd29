//! Hostile input, numbered as in issue 10: each case gets exit code 2 and
//! one located line, or renders what it should, and leaves no output
//! behind when it fails. `bench/hostile.py` times the same cases.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{pelt, s, Dir, PELT, SMALL};

/// A camera at the origin looking down −z.
const EYE: &str = r#"
[camera]
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, -1.0]
fov = 60.0
resolution = [64, 64]

[ambient]
intensity = 1.0
"#;

fn strands(file: &Path, extra: &str) -> String {
    format!(
        "{EYE}\n[[strands]]\nfile = \"{}\"\nwidth = 0.001\nroot_color = [0.5, 0.4, 0.3]\n{extra}\n",
        file.display()
    )
}

/// Exit 2, one line that contains every `says`, and no output file.
fn refused(d: &Dir, args: &[&str], says: &[&str]) {
    let (code, err) = pelt(args);
    assert_eq!(code, 2, "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for w in says {
        assert!(err.contains(w), "{args:?}: expected '{w}' in: {err}");
    }
    let left: Vec<String> = d
        .outputs(&[])
        .into_iter()
        .filter(|n| n.ends_with(".exr") || n.ends_with(".png") || n.ends_with(".tmp") || n == "s.json")
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

fn render_stats(d: &Dir, scene: &Path) -> serde_json::Value {
    let stats = d.path("s.json");
    let (code, err) = pelt(&[
        "render",
        s(scene),
        "-o",
        s(&d.path("o.exr")),
        "--stats",
        s(&stats),
        "-q",
    ]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&std::fs::read_to_string(stats).unwrap()).unwrap()
}

#[test]
fn defect_1_hair_at_the_camera_plane_renders_in_bounded_work() {
    // From 1 unit away to 1.5e-6 from the eye's plane: before, hours of
    // dicing. Its fragments are bounded by the image, whatever its length.
    let d = Dir::new("near");
    let obj = d.write("near.obj", "v 0.3 0 -1\nv 1000 0 -1.5e-6\nl 1 2\n");
    let v = render_stats(&d, &d.write("near.toml", &strands(&obj, "")));
    let frags = v["dalpha"]["fragments"].as_u64().unwrap();
    assert!(frags > 0 && frags <= 64 * 64, "{frags}");
}

#[test]
fn defect_2_hair_behind_the_camera_is_clipped_not_dropped() {
    let d = Dir::new("behind");
    // The root behind the eye, the rest in front: the front part draws.
    let obj = d.write("b.obj", "v 0.05 0 1\nv 0.05 0 -1\nv 0.05 0.2 -2\nl 1 2 3\n");
    let v = render_stats(&d, &d.write("b.toml", &strands(&obj, "")));
    assert!(v["dalpha"]["fragments"].as_u64().unwrap() > 10, "{}", v["dalpha"]);
    // Wholly behind: nothing to draw, and a warning says so.
    let back = d.write("back.obj", "v 0 0 1\nv 0 0.1 2\nl 1 2\n");
    let out = Command::new(PELT)
        .args([
            "render",
            s(&d.write("back.toml", &strands(&back, ""))),
            "-o",
            s(&d.path("o.exr")),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("warning: none of the 1 hairs is visible"), "{err}");
}

#[test]
fn defect_3_values_that_aborted_are_refused() {
    let d = Dir::new("abort");
    let o = d.path("o.exr");
    let big = SMALL.replace("[96, 80]", "[16384, 16384]");
    refused(
        &d,
        &["render", s(&d.write("a.toml", &big)), "-o", s(&o), "--max-memory", "24"],
        &["would need about", "camera.resolution", "render.samples"],
    );
    for (name, from, to, key) in [
        (
            "seg",
            "count = 3000",
            "count = 3000\nsegments = 100000000",
            "groom[0].segments",
        ),
        (
            "tess",
            "radius = 0.7",
            "radius = 0.7\ntessellation = 100000",
            "sphere[0].tessellation",
        ),
        (
            "tile",
            "[[sphere]]",
            "[render]\ntile_size = 1\n\n[[sphere]]",
            "render.tile_size",
        ),
    ] {
        let scene = d.write(&format!("{name}.toml"), &SMALL.replace(from, to));
        refused(&d, &["render", s(&scene), "-o", s(&o)], &[key, "out of range"]);
    }
    let obj = d.write("f.obj", "v 0 0 -1\nv 0 0.1 -1\nl 1 2\n");
    let scene = d.write("f.toml", &strands(&obj, "follow_hairs = 4294967294"));
    refused(
        &d,
        &["render", s(&scene), "-o", s(&o)],
        &["strands[0].follow_hairs", "out of range"],
    );
    // One polyline of more points than a strand may have.
    let mut long = String::from("v 0 0 -1\nv 0 0.1 -1\nl");
    for _ in 0..(1 << 19) + 1 {
        long.push_str(" 1 2");
    }
    let scene = d.write("long.toml", &strands(&d.write("long.obj", &(long + "\n")), ""));
    refused(
        &d,
        &["render", s(&scene), "-o", s(&o)],
        &["long.obj:3", "1048578 points, more than the 1048576"],
    );
}

#[test]
fn defect_4_inputs_that_ran_away_are_refused() {
    let d = Dir::new("runaway");
    let o = d.path("o.exr");
    let count = d.write("c.toml", &SMALL.replace("count = 3000", "count = 4294967295"));
    refused(
        &d,
        &["render", s(&count), "-o", s(&o), "--max-memory", "24"],
        &["hairs (count"],
    );
    let small = d.write("s.toml", SMALL);
    refused(
        &d,
        &["render", s(&small), "-o", s(&o), "--density", "1e9"],
        &["at most 4294967295"],
    );
    for (name, from, to, key) in [
        (
            "msl",
            "[[sphere]]",
            "[render]\nmax_segment_length = 1e-300\n\n[[sphere]]",
            "render.max_segment_length",
        ),
        ("w", "root_width = 0.0004", "root_width = 1e30", "groom[0].root_width"),
    ] {
        let scene = d.write(&format!("{name}.toml"), &SMALL.replace(from, to));
        refused(&d, &["render", s(&scene), "-o", s(&o)], &[key, "out of range"]);
    }
    let obj = d.write("ws.obj", "# width 0.01\nv 0 0 -1\nv 0 0.1 -1\nl 1 2\n");
    let scene = d.write(
        "ws.toml",
        &strands(&obj, "width_scale = 1e308").replace("width = 0.001\n", ""),
    );
    refused(
        &d,
        &["render", s(&scene), "-o", s(&o)],
        &["strands[0].width_scale", "1e308 is out of range"],
    );
}

#[test]
fn defect_5_only_regular_files_are_read() {
    let d = Dir::new("special");
    let o = d.path("o.exr");
    let fifo = d.path("fifo.obj");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let scene = d.write("f.toml", &strands(&fifo, ""));
    refused(&d, &["render", s(&scene), "-o", s(&o)], &["strands[0].file", "a FIFO"]);
    refused(
        &d,
        &["render", s(&fifo), "-o", s(&o)],
        &["fifo.obj", "cannot read scene", "FIFO"],
    );
    let mesh = d.write(
        "m.toml",
        &format!("{EYE}\n[[mesh]]\nname = \"m\"\nfile = \"/dev/zero\"\n"),
    );
    refused(
        &d,
        &["render", s(&mesh), "-o", s(&o)],
        &["mesh[0].file", "not a regular file"],
    );
    let zero = d.write("z.toml", &strands(Path::new("/dev/zero"), ""));
    refused(
        &d,
        &["render", s(&zero), "-o", s(&o)],
        &["strands[0].file", "not a regular file"],
    );
    // A widths sidecar that is there but unreadable is an error, not ignored.
    let obj = d.write("side.obj", "v 0 0 -1\nv 0 0.1 -1\nl 1 2\n");
    std::fs::create_dir(d.path("side.obj.widths")).unwrap();
    let scene = d.write("side.toml", &strands(&obj, "").replace("width = 0.001\n", ""));
    refused(
        &d,
        &["render", s(&scene), "-o", s(&o)],
        &["side.obj.widths", "a folder"],
    );
    std::fs::remove_dir(d.path("side.obj.widths")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", d.path("side.obj.widths")).unwrap();
    refused(
        &d,
        &["render", s(&scene), "-o", s(&o)],
        &["side.obj.widths", "not a regular file"],
    );
}

/// A pelt render of SMALL with its `pelt` attribute's text replaced.
fn with_header(d: &Dir, name: &str, from: &str, to: &str) -> PathBuf {
    let good = d.path("good.exr");
    if !good.exists() {
        assert_eq!(
            pelt(&["render", s(&d.write("g.toml", SMALL)), "-o", s(&good), "-q"]).0,
            0
        );
    }
    let mut to = to.as_bytes().to_vec();
    assert!(to.len() <= from.len());
    to.resize(from.len(), b' ');
    let bytes = std::fs::read(&good).unwrap();
    let at = bytes.windows(from.len()).position(|w| w == from.as_bytes()).unwrap();
    let mut patched = bytes.clone();
    patched[at..at + from.len()].copy_from_slice(&to);
    let p = d.path(name);
    std::fs::write(&p, patched).unwrap();
    p
}

#[test]
fn defect_6_header_attributes_are_validated() {
    let d = Dir::new("header");
    let nan_bg = with_header(
        &d,
        "nan.exr",
        "background=0e0,0e0,0e0,0e0",
        "background=NaN,0e0,0e0,0e0",
    );
    let neg_rf = with_header(&d, "neg.exr", "renormalization_factor=1e0", "renormalization_factor=-5");
    let o = d.path("o.exr");
    let (code, err) = pelt(&["renormalize", s(&nan_bg), "--factor", "2", "-o", s(&o), "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("nan.exr: header attribute 'pelt': background"), "{err}");
    let (code, err) = pelt(&["compare", s(&neg_rf), s(&d.path("good.exr")), "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("renormalization_factor -5 is not a finite number > 0"),
        "{err}"
    );
    assert!(!o.exists());
}

#[test]
fn defect_7_no_output_is_left_on_failure() {
    let d = Dir::new("leftover");
    let scene = d.write("s.toml", SMALL);
    let o = d.path("o.exr");
    // --png or --stats naming a folder: refused before rendering.
    std::fs::create_dir(d.path("dir")).unwrap();
    for flag in ["--png", "--stats"] {
        refused(
            &d,
            &["render", s(&scene), "-o", s(&o), flag, s(&d.path("dir"))],
            &["is a folder"],
        );
    }
    refused(
        &d,
        &["render", s(&scene), "-o", s(&d.path("x.png"))],
        &["must end in .exr"],
    );
    // --report naming a file, not a folder: refused before rendering.
    let file = d.write("report-file", "x");
    refused(
        &d,
        &["render", s(&scene), "-o", s(&o), "--report", s(&file)],
        &["is a file, not a folder"],
    );
    std::fs::remove_file(file).unwrap();
    // Interrupted: exit 130 and nothing left, not even a temporary.
    let big = d.write("big.toml", &SMALL.replace("count = 3000", "count = 20000000"));
    let mut child = Command::new(PELT)
        .args(["render", s(&big), "-o", s(&o), "--png", s(&d.path("o.png")), "-q"])
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(700));
    assert!(Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{status:?}");
    let left: Vec<String> = d.outputs(&["s.toml", "big.toml", "dir"]);
    assert!(left.is_empty(), "left behind: {left:?}");
}

#[test]
fn defect_9_garbage_is_refused() {
    let d = Dir::new("garbage");
    let o = d.path("o.exr");
    let res = d.write("r.toml", &SMALL.replace("[96, 80]", "[256, 256, 99]"));
    refused(
        &d,
        &["render", s(&res), "-o", s(&o)],
        &["camera.resolution", "3 numbers given"],
    );
    let pos = d.write("p.toml", &SMALL.replace("[0.0, 0.0, 4.0]", "[0.0, 0.0, 4.0, 1.0]"));
    refused(
        &d,
        &["render", s(&pos), "-o", s(&o)],
        &["camera.position", "4 numbers given"],
    );
    let obj = d.write("w.obj", "v 0 0 -1\nv 0 0.1 -1\nl 1 2\n");
    let wide = d.write("w.toml", &strands(&obj, "").replace("width = 0.001", "width = 1.7e308"));
    refused(
        &d,
        &["render", s(&wide), "-o", s(&o)],
        &["strands[0].width", "1.7e308 is out of range"],
    );
}

#[test]
fn defect_10_messages_say_what_is_wrong() {
    let d = Dir::new("messages");
    let o = d.path("o.exr");
    // A number too large for its key names the key.
    let big = d.write("n.toml", &SMALL.replace("count = 3000", "count = 99999999999999999999"));
    refused(&d, &["render", s(&big), "-o", s(&o)], &["groom.count"]);
    // Framing that overflows says so, not "look_at must differ".
    let far = "[camera]\nframe = \"all\"\nresolution = [32, 32]\n\n[[sphere]]\nname = \"b\"\ncenter = [1e300, 0.0, 0.0]\nradius = 1e300\n";
    refused(
        &d,
        &["render", s(&d.write("far.toml", far)), "-o", s(&o)],
        &["camera.frame", "too large to frame"],
    );
    // A huge path is shortened.
    let long = d.path(&"p".repeat(250));
    let (code, err) = pelt(&["render", s(&long.join("x.toml")), "-o", s(&o)]);
    assert_eq!(code, 2);
    assert!(err.len() < 400 && err.contains("x.toml"), "{err}");
    // --help for --model names every model; renormalize takes -q.
    let help = Command::new(PELT).args(["render", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("paper, repeat, fragment or pooled"), "{help}");
    let exr = d.path("a.exr");
    assert_eq!(
        pelt(&["render", s(&d.write("s.toml", SMALL)), "-o", s(&exr), "-q"]).0,
        0
    );
    let (code, err) = pelt(&["renormalize", s(&exr), "--factor", "2", "-o", s(&d.path("b.exr")), "-q"]);
    assert_eq!((code, err.as_str()), (0, ""));
    // A blur too wide to mean anything is refused at once.
    let (code, err) = pelt(&["compare", s(&exr), s(&exr), "--blur", "1e6"]);
    assert_eq!(code, 2);
    assert!(err.contains("0 to 100 pixels"), "{err}");
    // Empty masks read n/a, not +0.00%.
    let bare = "[camera]\nposition = [0.0, 0.0, 4.0]\nlook_at = [0.0, 0.0, 0.0]\nresolution = [32, 32]\n";
    let e2 = d.path("e.exr");
    assert_eq!(pelt(&["render", s(&d.write("e.toml", bare)), "-o", s(&e2), "-q"]).0, 0);
    let out = Command::new(PELT).args(["compare", s(&e2), s(&e2)]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("n/a, n/a"), "{text}");
}

#[test]
fn defect_10_an_empty_strand_file_is_summarized_plainly() {
    let d = Dir::new("empty-strands");
    // A .hair header with no strands and no points.
    let mut h = vec![0u8; 128];
    h[..4].copy_from_slice(b"HAIR");
    let p = d.path("empty.hair");
    std::fs::write(&p, &h).unwrap();
    let out = Command::new(PELT).args(["strands", s(&p)]).output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!text.contains("18446744073709551615"), "{text}");
    if out.status.success() {
        assert!(text.contains("0 strands, 0 points (0..0 per strand)"), "{text}");
    } else {
        assert_eq!(out.status.code(), Some(2), "{text}");
    }
}
