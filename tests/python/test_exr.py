"""pelt's EXR files as OpenEXR's own library reads them.

The final image is recomputed here from the stored layers with an
independent implementation of eqs. 5 and 8 in numpy.
"""

import os
import subprocess
from pathlib import Path

import numpy as np
import OpenEXR
import pytest

ROOT = Path(__file__).resolve().parents[2]
PELT = Path(os.environ.get("PELT", ROOT / "target" / "release" / "pelt"))

CHANNELS = {
    "R", "G", "B", "A", "Z",
    "hair.R", "hair.G", "hair.B", "hair.A", "hair.n", "hair.dalpha",
    "surface.R", "surface.G", "surface.B", "surface.A",
}


@pytest.fixture(scope="module")
def render(tmp_path_factory):
    out = tmp_path_factory.mktemp("exr") / "sphere.exr"
    subprocess.run(
        [str(PELT), "render", str(ROOT / "scenes" / "sphere.toml"), "-o", str(out),
         "--renormalize", "6", "--model", "paper", "--quiet"],
        check=True,
    )
    f = OpenEXR.File(str(out), separate_channels=True)
    return f.header(), {k: v.pixels for k, v in f.channels().items()}, f


def test_channels_are_the_documented_float_layers(render):
    header, ch, f = render
    assert set(ch) == CHANNELS
    for name, c in f.channels().items():
        assert c.pixels.dtype == np.float32, name
        assert c.pixels.shape == (400, 400), name
    assert header["software"].startswith("pelt ")
    assert "renormalization_factor=6e0" in header["pelt"]


def test_diagnostic_channels(render):
    _, ch, _ = render
    n, da = ch["hair.n"], ch["hair.dalpha"]
    assert np.all(n == np.round(n)) and n.min() == 0 and n.max() > 10
    assert np.all(da[n == 0] == 0)
    assert np.all((da[n > 0] > 0) & (da[n > 0] <= 1))
    # Sub-pixel hair: mean coverage in the per-mille range.
    assert 1e-4 < da[n > 0].mean() < 0.05


def test_depth_is_infinite_where_no_surface(render):
    _, ch, _ = render
    z, sa = ch["Z"], ch["surface.A"]
    assert np.all(np.isinf(z[sa == 0]))
    assert np.all(np.isfinite(z[sa > 0]))
    assert np.all(z[sa > 0] > 0)


def transfer(dalpha, n, rf):
    """T = <a_m>/<a_n>, <a_k> = 1 - (1 - dalpha)^k, in a stable form."""
    l = np.log1p(-np.minimum(dalpha, 1 - 1e-16))
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.expm1(n * rf * l) / np.expm1(n * l)
    t = np.where(n > 0, t, 1.0)
    return np.where(dalpha >= 1, 1.0, t)


def test_final_image_is_renormalized_hair_over_surface_over_background(render):
    header, ch, _ = render
    rf = 6.0
    bg = [float(x) for x in header["pelt"].split("background=")[1].split(",")]
    hair = np.stack([ch["hair." + c] for c in "RGBA"], -1).astype(np.float64)
    surf = np.stack([ch["surface." + c] for c in "RGBA"], -1).astype(np.float64)
    final = np.stack([ch[c] for c in "RGBA"], -1).astype(np.float64)
    t = transfer(ch["hair.dalpha"].astype(np.float64), ch["hair.n"].astype(np.float64), rf)
    a = hair[..., 3]
    gain = np.where(a * t > 1, 1 / np.maximum(a, 1e-30), t)
    h = hair * gain[..., None]
    h[..., 3] = np.minimum(h[..., 3], 1)
    under = surf + (1 - surf[..., 3:4]) * np.array(bg)
    expect = h + (1 - h[..., 3:4]) * under
    assert np.abs(final - expect).max() < 1e-5
    # Renormalization made the hair denser than the raw layer.
    assert h[..., 3].sum() > 2 * a.sum()
    assert final[..., 3].max() <= 1 + 1e-6
