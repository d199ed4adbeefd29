//! USD strands in scenes: the same polylines as USD and as OBJ render to
//! the same bytes, `prim` picks a subtree, and bad USD exits 2 with one
//! located line and no output.

mod common;
use common::*;

/// Three polylines of 2–4 points with per-point widths.
const LINES: &[&[[f32; 3]]] = &[
    &[[-0.5, -0.4, 0.0], [0.0, 0.1, 0.2], [0.4, 0.5, 0.0]],
    &[[0.3, -0.5, 0.1], [0.2, 0.5, -0.1]],
    &[[-0.6, 0.2, 0.0], [-0.2, 0.25, 0.3], [0.1, 0.3, 0.1], [0.6, 0.1, 0.0]],
];

fn widths() -> Vec<f32> {
    (0..LINES.iter().map(|l| l.len()).sum::<usize>())
        .map(|k| 0.004 + 0.001 * k as f32)
        .collect()
}

fn usda(prim: &str) -> String {
    let pts: Vec<String> = LINES
        .iter()
        .flat_map(|l| l.iter())
        .map(|p| format!("({}, {}, {})", p[0], p[1], p[2]))
        .collect();
    let counts: Vec<String> = LINES.iter().map(|l| l.len().to_string()).collect();
    let w: Vec<String> = widths().iter().map(|w| w.to_string()).collect();
    format!(
        "#usda 1.0\ndef Xform \"groom\" {{\n  def BasisCurves \"{prim}\" {{\n    uniform token type = \"linear\"\n    \
         int[] curveVertexCounts = [{}]\n    point3f[] points = [{}]\n    float[] widths = [{}] (interpolation = \"vertex\")\n  }}\n}}\n\
         def Xform \"other\" {{\n  def BasisCurves \"far\" {{\n    uniform token type = \"linear\"\n    \
         int[] curveVertexCounts = [2]\n    point3f[] points = [(-0.3, -0.3, 0.5), (0.3, -0.35, 0.5)]\n    float[] widths = [0.01] (interpolation = \"constant\")\n  }}\n}}\n",
        counts.join(", "),
        pts.join(", "),
        w.join(", ")
    )
}

fn obj() -> String {
    let mut s = String::new();
    for p in LINES.iter().flat_map(|l| l.iter()) {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    let mut k = 1;
    for l in LINES {
        let idx: Vec<String> = (k..k + l.len()).map(|i| i.to_string()).collect();
        s += &format!("l {}\n", idx.join(" "));
        k += l.len();
    }
    s
}

fn scene(file: &str, prim: Option<&str>) -> String {
    format!(
        "[camera]\nposition = [0.0, 0.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40.0\nresolution = [64, 48]\n\n\
         [[distant_light]]\ndirection = [0.3, -0.5, -1.0]\n\n[[strands]]\nfile = \"{file}\"\n{}root_color = [0.6, 0.4, 0.2]\n",
        prim.map_or(String::new(), |p| format!("prim = \"{p}\"\n"))
    )
}

#[test]
fn usd_and_obj_polylines_render_the_same_bytes() {
    if !usd_python() {
        return;
    }
    let d = Dir::new("usd-same");
    d.write("g.usda", &usda("hair"));
    d.write("g.obj", &obj());
    let w: Vec<String> = widths().iter().map(|w| w.to_string()).collect();
    d.write("g.obj.widths", &w.join("\n"));
    let a = d.write("a.toml", &scene("g.usda", Some("/groom")));
    let b = d.write("b.toml", &scene("g.obj", None));
    let (ea, eb) = (d.path("a.exr"), d.path("b.exr"));
    assert_eq!(pelt(&["render", s(&a), "-o", s(&ea), "--quiet"]).0, 0);
    assert_eq!(pelt(&["render", s(&b), "-o", s(&eb), "--quiet"]).0, 0);
    let (ba, bb) = (std::fs::read(&ea).unwrap(), std::fs::read(&eb).unwrap());
    assert!(ba.len() > 1000);
    assert!(ba == bb, "the USD and OBJ renders differ");
    // Without `prim`, /other/far is read too and the picture changes.
    let c = d.write("c.toml", &scene("g.usda", None));
    let ec = d.path("c.exr");
    assert_eq!(pelt(&["render", s(&c), "-o", s(&ec), "--quiet"]).0, 0);
    assert!(std::fs::read(&ec).unwrap() != ba);
}

#[test]
fn bad_usd_exits_2_with_one_located_line_and_no_output() {
    if !usd_python() {
        return;
    }
    let d = Dir::new("usd-bad");
    let cases: Vec<(&str, String, Option<&str>, &str)> = vec![
        (
            "missing.toml",
            "g.usda".into(),
            Some("/nope"),
            "prim /nope: no such prim in the file",
        ),
        ("nan.toml", "nan.usda".into(), None, "prim /c: points[1] is not finite"),
        (
            "widths.toml",
            "w.usda".into(),
            None,
            "widths has 1 values, but vertex interpolation",
        ),
        (
            "mesh.toml",
            "g.usda".into(),
            Some("/m"),
            "no BasisCurves to render (it holds Mesh)",
        ),
        (
            "notusd.toml",
            "g.obj".into(),
            Some("/groom"),
            "`prim = \"/groom\"` is for USD files",
        ),
        ("absent.toml", "absent.usdc".into(), None, "absent.usdc"),
    ];
    d.write("g.usda", &format!("{}def Mesh \"m\" {{\n}}\n", usda("hair")));
    d.write("g.obj", &obj());
    let curve = |body: &str| {
        format!("#usda 1.0\ndef BasisCurves \"c\" {{\n  uniform token type = \"linear\"\n  int[] curveVertexCounts = [2]\n{body}\n}}\n")
    };
    d.write(
        "nan.usda",
        &curve("  point3f[] points = [(0,0,0), (1,nan,0)]\n  float[] widths = [0.1] (interpolation = \"constant\")"),
    );
    d.write(
        "w.usda",
        &curve("  point3f[] points = [(0,0,0), (1,1,0)]\n  float[] widths = [0.1] (interpolation = \"vertex\")"),
    );
    for (name, file, prim, want) in cases {
        let t = d.write(name, &scene(&file, prim));
        let out = d.path("out.exr");
        let (code, err) = pelt(&["render", s(&t), "-o", s(&out), "--quiet"]);
        assert_eq!(code, 2, "{name}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{name}: {err}");
        assert!(
            err.contains(name) && err.contains("strands[0].file") && err.contains(want),
            "{name}: {err}"
        );
        assert!(!out.exists(), "{name}");
    }
}

#[test]
fn pelt_strands_describes_usd_prims() {
    if !usd_python() {
        return;
    }
    let d = Dir::new("usd-describe");
    let f = d.write("g.usda", &usda("hair"));
    let out = std::process::Command::new(PELT)
        .args(["strands", "--json", s(&f)])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["format"], "USD BasisCurves");
    assert_eq!(v["strands"], 4);
    assert_eq!(v["points"], 11);
    assert_eq!(v["prims"][0]["prim"], "/groom/hair");
    assert_eq!(v["prims"][0]["kind"], "linear nonperiodic");
    assert_eq!(v["prims"][0]["control_points"], 9);
}
