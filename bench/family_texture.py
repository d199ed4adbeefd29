"""Where the renormalized image's texture error lies, and whether smoothing
removes it (issue 11, deliverable 4).

For the first grooms of `family.py`'s family, two draws each: `--renormalize
RF` (the default `pooled` model) of draw 1 against `--density RF` of draw 1,
and the floor, `--density RF` of draw 0 against draw 1. It prints, per groom:
- the ratio of the blurred RMSE (σ = 2 px, RGB of the final image, as
  `pelt compare` measures it) to the floor's, after an extra Gaussian blur
  of the renormalized image of σ = 0, 1, 1.5, 2 and 3 px;
- the same after a blur across the hairs only: along each pixel's image
  gradient (the structure tensor's major axis, where the sparse render's
  streaks lie side by side), of σ = 1.5, 3 and 5 px;
- the share of the squared error and of the floor's in each band of the
  brute force's hair alpha, and at the surfaces' edges;
- the ratio without the contrast of each hair's brightness
  (`render.renormalization_contrast = false`: the hairs' full variation)
  and with no variation left in the sparse render at all (its
  `color_variation` set to 0), against the default's √(1/RF).

Needs OpenEXR (`target/py-venv`, from `scripts/test`):

    target/py-venv/bin/python bench/family_texture.py --grooms 8 --factor 15
"""
import argparse
import random
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import family  # noqa: E402

EXTRA = [0.0, 1.0, 1.5, 2.0, 3.0]
ACROSS = [1.5, 3.0, 5.0]
BANDS = [("no hair", 0.0, 0.02), ("thin hair", 0.02, 0.5), ("half", 0.5, 0.95), ("dense", 0.95, 2.0)]


def run(*args):
    subprocess.run([str(family.PELT), *map(str, args)], check=True, stdout=subprocess.DEVNULL)


def rgba(path, layer=""):
    import OpenEXR
    ch = OpenEXR.File(str(path), separate_channels=True).channels()
    return np.stack([np.asarray(ch[layer + c].pixels, dtype=np.float64) for c in "RGBA"], axis=-1)


def blur(a, sigma):
    """Separable Gaussian blur of an (h, w, c) image, edges clamped."""
    if sigma <= 0:
        return a
    r = int(np.ceil(3 * sigma))
    k = np.exp(-np.arange(-r, r + 1) ** 2 / (2 * sigma * sigma))
    k /= k.sum()
    pad = np.pad(a, ((r, r), (r, r), (0, 0)), mode="edge")
    a = np.apply_along_axis(lambda v: np.convolve(v, k, mode="valid"), 0, pad)
    return np.apply_along_axis(lambda v: np.convolve(v, k, mode="valid"), 1, a)


def across(img, sigma, tensor=1.5):
    """`img` blurred by σ along each pixel's luminance gradient direction
    (the major axis of the structure tensor smoothed over `tensor` px):
    across the streaks of single hairs, not along them."""
    lum = img[..., :3] @ np.array([0.2126, 0.7152, 0.0722])
    gy, gx = np.gradient(lum)
    j = blur(np.stack([gx * gx, gx * gy, gy * gy], axis=-1), tensor)
    angle = 0.5 * np.arctan2(2 * j[..., 1], j[..., 0] - j[..., 2])
    h, w = lum.shape
    ys, xs = np.mgrid[0:h, 0:w].astype(float)
    out, total = np.zeros_like(img), 0.0
    r = int(np.ceil(3 * sigma))
    for t in range(-r, r + 1):
        weight = np.exp(-t * t / (2 * sigma * sigma))
        x = np.clip(np.rint(xs + t * np.cos(angle)), 0, w - 1).astype(int)
        y = np.clip(np.rint(ys + t * np.sin(angle)), 0, h - 1).astype(int)
        out += img[y, x] * weight
        total += weight
    return out / total


def squared(a, b):
    """Per-pixel squared RGB difference after the comparison's σ = 2 blur."""
    return ((blur(a, 2.0) - blur(b, 2.0))[..., :3] ** 2).sum(axis=-1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grooms", type=int, default=8)
    ap.add_argument("--factor", default="15")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    scenes = [family.scene(i, rng, 128) for i in range(24)][: a.grooms]
    ratios, contrast = [], []
    with tempfile.TemporaryDirectory() as t:
        d = Path(t)
        for i, (text, p) in enumerate(scenes):
            for k in range(2):
                s = d / f"s{i}_{k}.toml"
                s.write_text(family.draw_of(text, p["seed"], k))
                run("render", s, "-o", d / f"r{i}_{k}.exr", "--renormalize", a.factor, "-q")
                run("render", s, "-o", d / f"d{i}_{k}.exr", "--density", a.factor, "-q")
            r, d0, d1 = rgba(d / f"r{i}_1.exr"), rgba(d / f"d{i}_0.exr"), rgba(d / f"d{i}_1.exr")
            floor = squared(d0, d1)
            # The same stand-in without the contrast, and with no brightness
            # variation at all.
            variants = []
            base = family.draw_of(text, p["seed"], 1)
            for tag, changed in [
                ("off", base + "\n[render]\nrenormalization_contrast = false\n"),
                ("none", re.sub(r"^color_variation = .*$", "color_variation = 0.0", base, flags=re.M)),
            ]:
                v = d / f"v{i}_{tag}.toml"
                v.write_text(changed)
                run("render", v, "-o", d / f"v{i}_{tag}.exr", "--renormalize", a.factor, "-q")
                variants.append(np.sqrt(squared(rgba(d / f"v{i}_{tag}.exr"), d1).mean() / floor.mean()))
            contrast.append(variants)
            row = [np.sqrt(squared(blur(r, e), d1).mean() / floor.mean()) for e in EXTRA]
            row += [np.sqrt(squared(across(r, e), d1).mean() / floor.mean()) for e in ACROSS]
            ratios.append(row)
            err = squared(r, d1)
            hair = rgba(d / f"d{i}_1.exr", "hair.")[..., 3]
            surface = blur(rgba(d / f"d{i}_1.exr", "surface.")[..., 3:], 1.5)[..., 0]
            masks = [(name, (hair >= lo) & (hair < hi)) for name, lo, hi in BANDS]
            masks.append(("surface edge", (surface > 0.05) & (surface < 0.95)))
            shares = " | ".join(f"{name}: error {err[m].sum() / err.sum():.2f}, floor {floor[m].sum() / floor.sum():.2f}"
                                for name, m in masks)
            print(f"groom {i} {p['surface']:6} clump={p['clump']!s:5} ratio to the floor, {table(row)}  ({shares})",
                  flush=True)
            print(f"  colour variation {p['color_variation']}: contrast off {variants[0]:.2f}, "
                  f"on {row[0]:.2f}, no variation {variants[1]:.2f}", flush=True)
    print(f"mean ratio, {table(np.mean(ratios, axis=0))}")
    off, none = np.mean(contrast, axis=0)
    print(f"mean ratio, contrast off {off:.2f}, on {np.mean(ratios, axis=0)[0]:.2f}, no variation {none:.2f}")


def table(row):
    blurs = " ".join(f"{e:g}: {x:.2f}" for e, x in zip(EXTRA, row))
    crossing = " ".join(f"{e:g}: {x:.2f}" for e, x in zip(ACROSS, row[len(EXTRA):]))
    return f"extra blur {blurs}; across the hairs {crossing}"


if __name__ == "__main__":
    main()
