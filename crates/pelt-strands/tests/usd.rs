//! USD BasisCurves through usd-core: known curves come back where the
//! maths puts them, OpenUSD's own test assets read with their counts, and
//! bad files get one located error.
//!
//! These need a Python with usd-core: `PELT_PYTHON`, else the test
//! environment `scripts/test` builds (`target/py-venv`). Without one they
//! are skipped with a note, unless `PELT_REQUIRE_USD` is set (as
//! `scripts/test` sets it), when they fail.

use std::path::{Path, PathBuf};
use std::sync::Once;

use pelt_strands::usd::{self, UsdFile};
use pelt_strands::{Format, Location};

fn python_ready() -> bool {
    static SETUP: Once = Once::new();
    SETUP.call_once(|| {
        if std::env::var_os("PELT_PYTHON").is_none() {
            let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/py-venv/bin/python");
            if venv.exists() {
                // SAFETY: set once, before any test reads it.
                unsafe { std::env::set_var("PELT_PYTHON", venv) };
            }
        }
    });
    let ok = usd::available();
    if !ok {
        assert!(
            std::env::var_os("PELT_REQUIRE_USD").is_none(),
            "PELT_REQUIRE_USD is set but {:?} has no usd-core",
            usd::python()
        );
        eprintln!("skipped: no Python with usd-core (set PELT_PYTHON)");
    }
    ok
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn select(prim: Option<&str>) -> usd::Select {
    prim.map_or_else(usd::Select::all, usd::Select::prim)
}

fn read(path: &Path, prim: Option<&str>) -> UsdFile {
    usd::read(path, &select(prim)).unwrap_or_else(|e| panic!("{e}"))
}

fn err(path: &Path, prim: Option<&str>) -> String {
    usd::read(path, &select(prim)).map(|_| ()).unwrap_err().to_string()
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn linear_curves_transforms_and_widths() {
    if !python_ready() {
        return;
    }
    let dir = tmp();
    // Two linear curves under a parent that scales by 2 and moves by x+10;
    // the child moves by y+1 first. Widths are per vertex.
    let f = write(
        dir.path(),
        "lines.usda",
        r#"#usda 1.0
def Xform "World" (kind = "component") {
    double3 xformOp:translate = (10, 0, 0)
    float3 xformOp:scale = (2, 2, 2)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
    def BasisCurves "hair" {
        double3 xformOp:translate = (0, 1, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        uniform token type = "linear"
        int[] curveVertexCounts = [2, 3]
        point3f[] points = [(0,0,0), (1,0,0), (0,0,0), (0,0,1), (0,0,2)]
        float[] widths = [0.1, 0.2, 0.3, 0.4, 0.5] (interpolation = "vertex")
        color3f[] primvars:displayColor = [(1, 0, 0), (0, 1, 0)] (interpolation = "uniform")
    }
}
"#,
    );
    let u = read(&f, None);
    let c = &u.file.curves;
    assert_eq!(u.file.format, Format::Usd);
    assert_eq!(c.offsets, vec![0, 2, 5]);
    // World = 2·(p + (0,1,0)) + (10,0,0).
    assert_eq!(c.points[0], [10.0, 2.0, 0.0]);
    assert_eq!(c.points[1], [12.0, 2.0, 0.0]);
    assert_eq!(c.points[4], [10.0, 2.0, 4.0]);
    let w = c.widths.as_ref().unwrap();
    for (got, want) in w.iter().zip([0.2, 0.4, 0.6, 0.8, 1.0]) {
        assert!((got - want).abs() < 1e-6, "{got} {want}");
    }
    let col = c.colors.as_ref().unwrap();
    assert_eq!(col[1], [1.0, 0.0, 0.0]);
    assert_eq!(col[2], [0.0, 1.0, 0.0]);
    assert_eq!(u.prims.len(), 1);
    assert_eq!((u.prims[0].curves, u.prims[0].control_points), (2, 5));
}

#[test]
fn cubic_curves_are_evaluated_and_files_of_each_encoding_agree() {
    if !python_ready() {
        return;
    }
    let dir = tmp();
    // A quarter circle as one Bézier segment (k = 0.5523): the evaluated
    // points lie on the unit circle to the approximation's 2.7e-4.
    let k = 0.552_284_75;
    let text = format!(
        r#"#usda 1.0
def BasisCurves "arc" {{
    uniform token type = "cubic"
    uniform token basis = "bezier"
    int[] curveVertexCounts = [4]
    point3f[] points = [(1,0,0), (1,{k},0), ({k},1,0), (0,1,0)]
    float[] widths = [0.01] (interpolation = "constant")
}}
"#
    );
    let a = write(dir.path(), "arc.usda", &text);
    let u = read(&a, None);
    let pts = &u.file.curves.points;
    assert!(pts.len() > 8, "a quarter circle needs more than {} points", pts.len());
    for p in pts {
        let r = (p[0] as f64).hypot(p[1] as f64);
        assert!((r - 1.0).abs() < 3e-4, "r = {r}");
    }
    // The same stage as .usdc and inside a .usdz gives the same strands.
    let c = dir.path().join("arc.usdc");
    let z = dir.path().join("arc.usdz");
    let script = format!(
        "from pxr import Usd, UsdUtils, Sdf\n\
         Sdf.Layer.FindOrOpen({a:?}).Export({c:?})\n\
         assert UsdUtils.CreateNewUsdzPackage({c:?}, {z:?})",
        a = a.display().to_string(),
        c = c.display().to_string(),
        z = z.display().to_string()
    );
    let out = std::process::Command::new(usd::python())
        .args(["-c", &script])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(read(&c, None).file.curves, u.file.curves);
    assert_eq!(read(&z, None).file.curves, u.file.curves);
}

#[test]
fn point_instancers_copy_their_curve_prototypes() {
    if !python_ready() {
        return;
    }
    let dir = tmp();
    let f = write(
        dir.path(),
        "inst.usda",
        r#"#usda 1.0
def PointInstancer "fur" {
    point3f[] positions = [(0, 0, 0), (5, 0, 0), (0, 5, 0)]
    int[] protoIndices = [0, 0, 1]
    rel prototypes = [</fur/Protos/a>, </fur/Protos/b>]
    def Scope "Protos" {
        def BasisCurves "a" {
            uniform token type = "linear"
            int[] curveVertexCounts = [2]
            point3f[] points = [(0,0,0), (0,0,1)]
            float[] widths = [0.1] (interpolation = "constant")
        }
        def Xform "b" {
            double3 xformOp:translate = (0, 0, 10)
            uniform token[] xformOpOrder = ["xformOp:translate"]
            def BasisCurves "c" {
                uniform token type = "linear"
                int[] curveVertexCounts = [2]
                point3f[] points = [(0,0,0), (1,0,0)]
                float[] widths = [0.1] (interpolation = "constant")
            }
        }
    }
}
"#,
    );
    let u = read(&f, None);
    let c = &u.file.curves;
    // Prototype a twice, at x = 0 and 5; prototype b once at y = 5, with
    // b's own translation; the prototypes are not drawn in place as well.
    assert_eq!(c.len(), 3, "{:?}", c.points);
    let mut roots: Vec<[f32; 3]> = (0..c.len()).map(|i| c.strand(i)[0]).collect();
    roots.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(roots, vec![[0.0, 0.0, 0.0], [0.0, 5.0, 10.0], [5.0, 0.0, 0.0]]);
    assert_eq!(u.prims.iter().map(|p| p.instances).sum::<usize>(), 3);
}

#[test]
fn prims_are_picked_and_guides_and_invisible_prims_are_not_drawn() {
    if !python_ready() {
        return;
    }
    let dir = tmp();
    let curve = |name: &str, extra: &str, x: i32| {
        format!(
            "    def BasisCurves \"{name}\" {{\n        {extra}\n        uniform token type = \"linear\"\n        \
             int[] curveVertexCounts = [2]\n        point3f[] points = [({x},0,0), ({x},0,1)]\n        \
             float[] widths = [0.1] (interpolation = \"constant\")\n    }}\n"
        )
    };
    let text = format!(
        "#usda 1.0\ndef Xform \"A\" {{\n{}{}{}}}\ndef Xform \"B\" {{\n{}}}\ndef Mesh \"M\" {{\n}}\n",
        curve("drawn", "", 1),
        curve("guide", "uniform token purpose = \"guide\"", 2),
        curve("hidden", "token visibility = \"invisible\"", 3),
        curve("other", "", 4)
    );
    let f = write(dir.path(), "pick.usda", &text);
    let all = read(&f, None);
    let xs: Vec<f32> = all.file.curves.points.iter().step_by(2).map(|p| p[0]).collect();
    assert_eq!(xs, vec![1.0, 4.0]);
    let b = read(&f, Some("/B"));
    assert_eq!(b.file.curves.points[0][0], 4.0);
    assert!(
        err(&f, Some("/Nope")).ends_with("prim /Nope: no such prim in the file"),
        "{}",
        err(&f, Some("/Nope"))
    );
    let m = err(&f, Some("/M"));
    assert!(m.contains("prim /M: no BasisCurves to render (it holds Mesh)"), "{m}");
}

#[test]
fn bad_files_get_one_located_line() {
    if !python_ready() {
        return;
    }
    let dir = tmp();
    let curves =
        |body: &str| format!("#usda 1.0\ndef BasisCurves \"c\" {{\n    uniform token type = \"linear\"\n{body}\n}}\n");
    let cases: &[(&str, &str)] = &[
        (
            "int[] curveVertexCounts = [2]\n    point3f[] points = [(0,0,0), (1,1,1)]\n    float[] widths = [1, 2, 3] (interpolation = \"vertex\")",
            "prim /c: widths has 3 values, but vertex interpolation over 1 curves of 2 points needs 2",
        ),
        (
            "int[] curveVertexCounts = [3]\n    point3f[] points = [(0,0,0), (1,1,1)]",
            "prim /c: curveVertexCounts adds up to 3 points but points has 2",
        ),
        (
            "int[] curveVertexCounts = [2]\n    point3f[] points = [(0,0,0), (nan,1,1)]",
            "prim /c: points[1] is not finite",
        ),
        (
            "int[] curveVertexCounts = [-2]\n    point3f[] points = []",
            "prim /c: curveVertexCounts[0] is -2",
        ),
        (
            "int[] curveVertexCounts = [2]\n    point3f[] points = [(0,0,0), (1,1,1)]\n    float[] widths = [-1] (interpolation = \"constant\")",
            "prim /c: widths[0] is -1",
        ),
    ];
    for (i, (body, want)) in cases.iter().enumerate() {
        let f = write(dir.path(), &format!("bad{i}.usda"), &curves(body));
        let e = err(&f, None);
        assert!(e.starts_with(&f.display().to_string()), "{e}");
        assert!(e.contains(want), "case {i}: {e}\nwanted {want}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    // A syntax error is located by USD's own parser, at its line.
    let f = write(
        dir.path(),
        "syntax.usda",
        "#usda 1.0\ndef BasisCurves \"c\" {\n    int[] curveVertexCounts = [3\n    point3f[] points = [(0,0,0)]\n}\n",
    );
    let e = usd::read(&f, &usd::Select::all()).unwrap_err();
    assert_eq!(e.error.location, Location::Line(4), "{e}");
    assert!(e.to_string().contains("parse error"), "{e}");
    // Not a USD file at all, and a folder.
    let f = write(dir.path(), "junk.usdc", "this is not a crate file");
    assert!(err(&f, None).starts_with(&f.display().to_string()));
    assert!(err(dir.path(), None).contains("a folder"));
}

/// `../shared/data/real/usd-pixar-testenv`, when it is beside the checkout.
fn assets() -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/real/usd-pixar-testenv");
    if root.is_dir() {
        return Some(root);
    }
    assert!(std::env::var_os("PELT_REQUIRE_SHARED").is_none(), "{root:?} is missing");
    None
}

#[test]
fn openusd_test_assets_read_with_their_counts() {
    if !python_ready() {
        return;
    }
    let Some(root) = assets() else { return };
    // (file, prims drawn, curves, control points, polyline strands), the
    // first three from SOURCE.md; pinnedCurves' 1-point curve is left out.
    let want: &[(&str, usize, usize, usize, usize)] = &[
        ("BasisCurves1.usda", 1, 16, 226, 16),
        ("BasisCurves2.usda", 1, 451, 3_739, 451),
        ("BasisCurves3.usda", 1, 4_051, 28_357, 4_051),
        ("pinnedCurves.usda", 1, 4, 11, 3),
    ];
    for &(name, prims, curves, points, strands) in want {
        let u = read(&root.join(name), None);
        assert_eq!(u.prims.len(), prims, "{name}");
        assert_eq!(u.prims.iter().map(|p| p.curves).sum::<usize>(), curves, "{name}");
        assert_eq!(
            u.prims.iter().map(|p| p.control_points).sum::<usize>(),
            points,
            "{name}"
        );
        assert_eq!(u.file.curves.len(), strands, "{name}");
        assert!(u.file.curves.widths.is_some(), "{name}");
    }
    // moreCurves: 19 one-curve prims of every basis, each drawn three
    // times (in place, and through two instanced references to its group).
    // basisCurves: only /BezierCubic has points.
    let more = read(&root.join("moreCurves.usda"), None);
    assert_eq!(more.prims.len(), 57);
    assert_eq!(
        more.prims
            .iter()
            .filter(|p| p.prim.starts_with("/World/BezierInstanced/"))
            .count(),
        5
    );
    let basis = read(&root.join("basisCurves.usda"), None);
    assert_eq!(basis.prims.len(), 1);
    assert_eq!(basis.prims[0].prim, "/BezierCubic");
}

#[test]
fn time_codes_pick_the_frame_of_an_animated_groom() {
    if !python_ready() {
        return;
    }
    let dir = tmp();
    // Points sampled at frames 1 and 2, a translation animated over 1..3.
    let f = write(
        dir.path(),
        "anim.usda",
        r#"#usda 1.0
def Xform "rig" {
    double3 xformOp:translate.timeSamples = { 1: (0, 0, 0), 3: (20, 0, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
    def BasisCurves "fur" {
        uniform token type = "linear"
        int[] curveVertexCounts = [2]
        point3f[] points.timeSamples = { 1: [(0,0,0), (0,1,0)], 2: [(5,0,0), (5,1,0)] }
        float[] widths = [0.1] (interpolation = "constant")
    }
}
"#,
    );
    let at = |t: Option<f64>| {
        let u = usd::read(&f, &usd::Select { prim: None, time: t }).unwrap_or_else(|e| panic!("{e}"));
        u.file.curves.points[0]
    };
    // No time: the earliest samples.
    assert_eq!(at(None), [0.0, 0.0, 0.0]);
    // Frame 2: points of frame 2, translation halfway (linear interpolation).
    assert_eq!(at(Some(2.0)), [15.0, 0.0, 0.0]);
    // Frame 1.5: points halfway between frames 1 and 2 (USD interpolates
    // arrays of equal length linearly), translation a quarter of the way.
    assert_eq!(at(Some(1.5)), [7.5, 0.0, 0.0]);
    // A time for a format without time is an error.
    let obj = write(dir.path(), "a.obj", "v 0 0 0\nv 0 1 0\nl 1 2\n");
    let e = pelt_strands::read_selected(
        &obj,
        &usd::Select {
            prim: None,
            time: Some(2.0),
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("`time = 2` is for USD files"), "{e}");
}
