"""USD BasisCurves through pelt (crates/pelt-strands/src/usd.rs): every
OpenUSD asset in ../shared reads with the curve and point counts that
usd-core's own reading gives, the three encodings agree, and the strands
round-trip through numpy into the same render as the file."""

import os
from pathlib import Path

import numpy as np
import pytest

import pelt

pxr = pytest.importorskip("pxr") if not os.environ.get("PELT_REQUIRE_USD") else __import__("pxr")
from pxr import Sdf, Usd, UsdGeom, UsdUtils  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ASSETS = ROOT.parent / "shared" / "data" / "real" / "usd-pixar-testenv"


def assets():
    if not ASSETS.is_dir():
        if os.environ.get("PELT_REQUIRE_SHARED"):
            raise AssertionError(f"{ASSETS} is missing")
        pytest.skip("../shared is not beside the checkout")
    return sorted(ASSETS.glob("*.usda"))


def usd_core_counts(path):
    """(prim, curves, control points) of each drawn BasisCurves prim with
    curves, straight from usd-core: the reference pelt is held to."""
    stage = Usd.Stage.Open(str(path))
    out = []
    for prim in Usd.PrimRange(stage.GetPseudoRoot(), Usd.TraverseInstanceProxies()):
        if not prim.IsA(UsdGeom.BasisCurves):
            continue
        img = UsdGeom.Imageable(prim)
        if img.ComputeVisibility() == UsdGeom.Tokens.invisible or img.ComputePurpose() == UsdGeom.Tokens.guide:
            continue
        c = UsdGeom.BasisCurves(prim)
        counts = c.GetCurveVertexCountsAttr().Get()
        points = c.GetPointsAttr().Get()
        if not counts or points is None:
            continue
        out.append((str(prim.GetPath()), len(counts), len(points)))
    return out


def test_every_openusd_asset_reads_with_usd_cores_counts():
    files = assets()
    assert len(files) == 6
    for f in files:
        strands = pelt.Strands.read(f)
        got = [(p["prim"], p["curves"], p["control_points"]) for p in strands.prims]
        assert got == usd_core_counts(f), f.name
        # Every curve becomes one polyline, less those too short for their basis.
        assert len(strands) == sum(p["curves"] - p["skipped"] for p in strands.prims), f.name
        assert np.isfinite(strands.points).all()


def test_usdc_and_usdz_read_like_usda(tmp_path):
    src = [f for f in assets() if f.name == "BasisCurves2.usda"][0]
    usdc, usdz = tmp_path / "curves.usdc", tmp_path / "curves.usdz"
    assert Sdf.Layer.FindOrOpen(str(src)).Export(str(usdc))
    assert UsdUtils.CreateNewUsdzPackage(str(usdc), str(usdz))
    a = pelt.Strands.read(src)
    for other in (usdc, usdz):
        b = pelt.Strands.read(other)
        np.testing.assert_array_equal(a.points, b.points)
        np.testing.assert_array_equal(a.counts, b.counts)
        np.testing.assert_array_equal(a.widths, b.widths)


def test_usd_strands_round_trip_through_numpy_into_the_same_render(tmp_path):
    src = [f for f in assets() if f.name == "BasisCurves1.usda"][0]
    strands = pelt.Strands.read(src, prim="/px_basisCurves1")
    assert strands.points.shape == (strands.point_count, 3) and strands.points.dtype == np.float32
    assert strands.counts.sum() == strands.point_count
    # The polyline ends are the Bézier end points, transformed: for this
    # asset (no transform) the first point is the file's first point.
    stage = Usd.Stage.Open(str(src))
    first = stage.GetPrimAtPath("/px_basisCurves1").GetAttribute("points").Get()[0]
    np.testing.assert_allclose(strands.points[0], np.array(first), rtol=0, atol=1e-4)
    lo, hi = strands.points.min(axis=0), strands.points.max(axis=0)
    mid = ((lo + hi) / 2).tolist()
    camera = {"camera": {"projection": "orthographic", "position": [mid[0], mid[1], float(hi[2]) + 100.0],
                         "look_at": mid, "width": float((hi - lo)[:2].max()) * 1.1, "resolution": [96, 96]},
              "ambient": {"intensity": 1.0}}
    from_file = pelt.Scene.from_dict({**camera, "strands": [{"file": str(src)}]})
    copy = pelt.Strands(strands.points, strands.counts, strands.widths, strands.colors)
    from_numpy = pelt.Scene.from_dict(camera).add_strands(copy)
    a, b = pelt.render(from_file, threads=1), pelt.render(from_numpy, threads=1)
    assert a.hair[..., 3].sum() > 1.0
    np.testing.assert_array_equal(a.beauty, b.beauty)


def test_bad_usd_raises_a_located_input_error(tmp_path):
    bad = tmp_path / "bad.usda"
    bad.write_text('#usda 1.0\ndef BasisCurves "c" {\n  uniform token type = "linear"\n'
                   '  int[] curveVertexCounts = [2]\n  point3f[] points = [(0,0,0), (1,1,1)]\n'
                   '  float[] widths = [1, 2, 3] (interpolation = "vertex")\n}\n')
    with pytest.raises(pelt.InputError) as e:
        pelt.Strands.read(bad)
    assert e.value.file == str(bad)
    assert "prim /c: widths has 3 values" in e.value.message
    with pytest.raises(pelt.InputError, match="no such prim"):
        pelt.Strands.read(bad, prim="/missing")
    scene = {"camera": {"frame": "all", "resolution": [8, 8]}, "strands": [{"file": str(bad)}]}
    with pytest.raises(pelt.InputError) as e:
        pelt.Scene.from_dict(scene)
    assert e.value.key == "strands[0].file"
