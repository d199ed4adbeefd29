#!/usr/bin/env python3
"""Does renormalization fill what the sparse render left empty? Mean alpha
and luminance where the dense pelt's hair reaches beyond the surfaces.

    python3 bench/fill.py [--factor 15] [--models pooled,fragment,paper]
                          [--scenes paper,mesh,sphere] [--dome 1800000]

- The shipped scenes: each rendered at `--renormalize RF` with each model,
  against the brute force `--density RF`. The fringe is the pixels with no
  surface but with hair in the brute force. Mean alpha there (where the
  background is transparent) and mean luminance.
- The dome of `bench/peers/coverage.py` (polyline fur 0.1 px wide, no
  surface, 1024²): its first N/RF strands renormalized against all N
  (`--dome N`, brute force, depth hiding), with the mean alpha over the
  fur (inside the dome's outline) and the fringe (the ring beyond it), and
  the blurred (σ = 2 px) alpha RMSE there. 0 skips it.

Needs numpy and OpenEXR (`target/py-venv`, made by scripts/test) and a
release build. Takes about 2 minutes on 2 cores.
"""

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import OpenEXR

ROOT = Path(__file__).resolve().parents[1]
PELT = ROOT / "target" / "release" / "pelt"
sys.path.insert(0, str(ROOT / "bench" / "peers"))


def render(*args):
    subprocess.run([str(PELT), "render", *map(str, args), "-q"], check=True)


def channels(path):
    return {k: np.asarray(v.pixels, dtype=np.float64) for k, v in OpenEXR.File(str(path), separate_channels=True).channels().items()}


def luminance(c):
    return 0.2126 * c["R"] + 0.7152 * c["G"] + 0.0722 * c["B"]


def rel(a, b):
    return f"{100 * (a / b - 1):+.2f} %"


def shipped(d, scenes, rf, models):
    print(f"| scene | fringe pixels | brute force: alpha / luminance | " + " | ".join(models) + " |")
    print("|---|---:|---|" + "---|" * len(models))
    for name in scenes:
        scene = ROOT / "scenes" / f"{name}.toml"
        dense = d / f"{name}-dense.exr"
        render(scene, "-o", dense, "--density", rf)
        ref = channels(dense)
        fringe = (ref["surface.A"] <= 0) & (ref["hair.A"] > 0)
        # Alpha is the hair's only where the background is transparent:
        # where there is neither surface nor hair, alpha is then 0.
        bare = (ref["surface.A"] <= 0) & (ref["hair.A"] <= 0)
        clear = bool(bare.any() and np.all(ref["A"][bare] == 0))
        a_ref, l_ref = ref["A"][fringe].mean(), luminance(ref)[fringe].mean()
        cells = []
        for m in models:
            out = d / f"{name}-{m}.exr"
            render(scene, "-o", out, "--renormalize", rf, "--model", m)
            t = channels(out)
            alpha = rel(t["A"][fringe].mean(), a_ref) if clear else "n/a"
            cells.append(f"{alpha} / {rel(luminance(t)[fringe].mean(), l_ref)}")
        ref_a = f"{a_ref:.4f}" if clear else "n/a (opaque background)"
        print(f"| {name} | {int(fringe.sum())} | {ref_a} / {l_ref:.4f} | " + " | ".join(cells) + " |")


def dome(d, n, rf, models):
    import coverage as peers

    res = 1024
    width = 0.1 / peers.pixels_per_unit(res, peers.EYE[2] - 1.0)
    hairs = peers.strands(n)
    sparse_n = int(round(n / rf))
    scenes = {}
    for tag, count in (("sparse", sparse_n), ("dense", n)):
        obj = d / f"dome-{tag}.obj"
        peers.write_obj(obj, hairs[:count])
        scenes[tag] = d / f"dome-{tag}.toml"
        scenes[tag].write_text(peers.pelt_scene(obj, width, res, "ribbon", "depth"))
    render(scenes["dense"], "-o", d / "dome-dense.exr")
    ref = peers.read_alpha(d / "dome-dense.exr").reshape(res, res)
    s = peers.pixels_per_unit(res, peers.EYE[2])
    outline = s / np.sqrt(1 - 1 / peers.EYE[2] ** 2)
    yy, xx = np.mgrid[0:res, 0:res] + 0.5
    rad = np.hypot(xx - res / 2, yy - res / 2)
    masks = {"fur": rad < outline * 0.97, "fringe": (rad > outline * 1.01) & (rad < outline * 1.35)}
    print(f"Dome, {sparse_n:,} strands at RF {rf:g} against {n:,} (brute force, depth hiding), 1024²:")
    print()
    print("| model | fur: mean alpha | fringe: mean alpha | blurred alpha RMSE, fur / fringe |")
    print("|---|---|---|---|")
    print(f"| brute force | {ref[masks['fur']].mean():.4f} | {ref[masks['fringe']].mean():.4f} | — |")
    for m in models:
        out = d / f"dome-{m}.exr"
        render(scenes["sparse"], "-o", out, "--renormalize", rf, "--model", m)
        a = channels(out)["A"].reshape(res, res)
        cells = [f"{a[k].mean():.4f} ({rel(a[k].mean(), ref[k].mean())})" for k in masks.values()]
        be = peers.blur(a) - peers.blur(ref)
        rm = " / ".join(f"{np.sqrt((be[k] ** 2).mean()):.4f}" for k in masks.values())
        print(f"| {m} | " + " | ".join(cells) + f" | {rm} |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--factor", type=float, default=15.0)
    ap.add_argument("--models", default="pooled,fragment,paper")
    ap.add_argument("--scenes", default="paper,mesh,sphere")
    ap.add_argument("--dome", type=int, default=1_800_000, help="the dome's brute-force strand count; 0 skips it")
    a = ap.parse_args()
    models = a.models.split(",")
    with tempfile.TemporaryDirectory() as t:
        d = Path(t)
        print(f"Fringe of the shipped scenes at RF {a.factor:g}: relative error of mean alpha / luminance")
        print()
        shipped(d, a.scenes.split(","), a.factor, models)
        print()
        if a.dome:
            dome(d, a.dome, a.factor, models)


if __name__ == "__main__":
    main()
