#!/usr/bin/env python3
"""Renormalization on a randomized family of grooms: does an estimator hold
on scenes it was not tuned on?

    python3 bench/family.py [--scenes 24] [--seed 1] [--factors 5,15,50]
                            [--models paper,repeat,fragment,pooled] [--resolution 128]

A seeded generator makes --scenes scenes that vary what breaks estimators:
the surface (NURBS patch, sphere, OBJ torus), geometric clumping on or off,
root-to-tip colour dark-to-light or light-to-dark, colour variation 0 to 1,
a front, back or rim key light, widths, lengths, combing and gravity,
perspective or orthographic views, and the hair count (so that the dense
pelt has from about 10 to 500 hairs a pixel). Each scene is rendered once
sparse, and for every factor RF: brute force with `--density RF`, the
`fragment` model at render time, and the other models by `pelt renormalize`
on the sparse render. Each stand-in is compared with its brute force by
`pelt compare --blur 2`: the relative error of mean luminance over all
pixels, the interior and the edge (masks from the reference's alpha).

Writes bench/results/family.json (every scene's parameters and errors) and
prints, per model and factor, the median, p90 and max of |error| per mask,
and the share of scenes within 1 % and 2 % in every mask. Build first:
cargo build --release.
"""

import argparse
import json
import math
import random
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PELT = ROOT / "target" / "release" / "pelt"
MASKS = ("all", "interior", "edge")
# Models that need the fragments, so run at render time.
RENDER_TIME = ("fragment", "pooled")

PATCH = """
[[nurbs]]
name = "skin"
degree_u = 3
degree_v = 3
control_points = [
  [[-1.0, -0.75, -0.3], [-1.0, -0.25, 0.0], [-1.0, 0.25, 0.0], [-1.0, 0.75, -0.3]],
  [[-0.33, -0.75, 0.0], [-0.33, -0.25, 0.5], [-0.33, 0.25, 0.5], [-0.33, 0.75, 0.0]],
  [[0.33, -0.75, 0.0], [0.33, -0.25, 0.5], [0.33, 0.25, 0.5], [0.33, 0.75, 0.0]],
  [[1.0, -0.75, -0.3], [1.0, -0.25, 0.0], [1.0, 0.25, 0.0], [1.0, 0.75, -0.3]],
]
color = [0.06, 0.05, 0.04]
"""
SPHERE = """
[[sphere]]
name = "skin"
center = [0.0, 0.0, 0.0]
radius = 0.7
color = [0.06, 0.05, 0.04]
"""
MESH = f"""
[[mesh]]
name = "skin"
file = "{ROOT / 'scenes' / 'assets' / 'torus.obj'}"
color = [0.06, 0.05, 0.04]
"""
SURFACES = {"patch": PATCH, "sphere": SPHERE, "mesh": MESH}
# Key light directions (travel), with the camera looking down -z.
LIGHTS = {"front": [0.2, -0.3, -1.0], "back": [-0.1, -0.2, 1.0], "rim": [1.0, -0.2, 0.3]}


def scene(i, rng, resolution):
    """Scene i of the family: the text and the parameters it was drawn from."""
    surface = ("patch", "sphere", "mesh")[i % 3]
    p = {
        "surface": surface,
        "clump": (i // 3) % 2 == 1,
        "light": ("front", "back", "rim")[(i // 6) % 3],
        "projection": ("perspective", "orthographic")[(i // 2) % 2],
        "roots_bright": rng.random() < 0.5,
        "color_variation": round(rng.random(), 2),
        "root_width_px": round(math.exp(rng.uniform(math.log(0.003), math.log(0.05))), 4),
        "taper": round(rng.uniform(0.0, 0.8), 2),
        "length": round(rng.uniform(0.08, 0.45), 3),
        "comb_weight": round(rng.uniform(0.0, 0.8), 2),
        "gravity": round(rng.uniform(0.0, 2.0), 2),
        "count": int(math.exp(rng.uniform(math.log(500), math.log(12_000)))),
        "seed": rng.randrange(1 << 30),
    }
    # About 60 pixels a world unit at this framing.
    root_width = p["root_width_px"] / 60.0
    dark, light = [0.12, 0.07, 0.04], [0.95, 0.8, 0.6]
    root, tip = (light, dark) if p["roots_bright"] else (dark, light)
    clump = 'clump_size = 0.12\nclump = 0.8\n' if p["clump"] else ""
    lens = ('projection = "orthographic"\n' if p["projection"] == "orthographic" else "fov = 30.0\n")
    text = f"""
[camera]
frame = "all"
direction = [0.15, -0.25, -1.0]
{lens}resolution = [{resolution}, {resolution}]
margin = 0.03

[ambient]
intensity = 0.2

[[distant_light]]
direction = {LIGHTS[p['light']]}
intensity = 2.0
shadows = false
{SURFACES[surface]}
[[groom]]
surface = "skin"
count = {p['count']}
seed = {p['seed']}
length = {p['length']}
length_variation = 0.3
root_width = {root_width:.6g}
tip_width = {root_width * (1 - p['taper']):.6g}
segments = 10
comb = [0.0, -1.0, 0.3]
comb_weight = {p['comb_weight']}
gravity = {p['gravity']}
jitter = 0.3
root_color = {root}
tip_color = {tip}
color_variation = {p['color_variation']}
{clump}"""
    return text, p


def run(*args):
    subprocess.run([str(PELT), *map(str, args)], check=True, stdout=subprocess.DEVNULL)


def errors(test, ref, out):
    run("compare", test, ref, "--blur", 2, "--json", out, "-q")
    c = json.load(open(out))
    r = c["image"]["blurred"]["relative_luminance"]
    return {m: r[m] for m in MASKS}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=24)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--factors", default="5,15,50")
    ap.add_argument("--models", default="paper,repeat,fragment")
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "family.json"))
    a = ap.parse_args()
    factors = [float(f) for f in a.factors.split(",")]
    models = a.models.split(",")
    rng = random.Random(a.seed)
    rows = []
    with tempfile.TemporaryDirectory() as t:
        d = Path(t)
        for i in range(a.scenes):
            text, params = scene(i, rng, a.resolution)
            s = d / f"s{i}.toml"
            s.write_text(text)
            sparse = d / f"s{i}.exr"
            run("render", s, "-o", sparse, "--stats", d / f"s{i}.json", "-q")
            stats = json.load(open(d / f"s{i}.json"))
            params["n_mean"] = stats["n"]["mean"] if isinstance(stats.get("n"), dict) else None
            row = {"scene": i, "params": params, "errors": {}}
            for rf in factors:
                dense = d / f"d{i}_{rf:g}.exr"
                run("render", s, "-o", dense, "--density", rf, "-q")
                for m in models:
                    test = d / f"t{i}_{m}_{rf:g}.exr"
                    if m in RENDER_TIME:
                        run("render", s, "-o", test, "--renormalize", rf, "--model", m, "-q")
                    else:
                        run("renormalize", sparse, "--factor", rf, "--model", m, "-o", test, "-q")
                    row["errors"].setdefault(m, {})[f"{rf:g}"] = errors(test, dense, d / "c.json")
            rows.append(row)
            e = row["errors"]
            print(f"scene {i:2} {params['surface']:6} clump={params['clump']!s:5} {params['light']:5} "
                  f"{params['projection'][:5]} n={params['n_mean'] or 0:5.1f} "
                  + " ".join(f"{m}@15={100 * e[m]['15']['all']:+.2f}%" for m in models if "15" in e[m]),
                  file=sys.stderr, flush=True)
    Path(a.out).write_text(json.dumps({"seed": a.seed, "resolution": a.resolution, "rows": rows}, indent=1) + "\n")
    print(f"{a.scenes} scenes (seed {a.seed}, {a.resolution}²); |relative error of mean luminance|, σ = 2 px")
    print("| model | RF | all: median / p90 / max | interior | edge | scenes ≤ 1 % in every mask | ≤ 2 % |")
    print("|---|---:|---|---|---|---:|---:|")
    for m in models:
        for rf in factors:
            k = f"{rf:g}"
            cells = []
            for mask in MASKS:
                v = sorted(abs(r["errors"][m][k][mask]) * 100 for r in rows)
                p90 = v[min(len(v) - 1, math.ceil(0.9 * len(v)) - 1)]
                cells.append(f"{statistics.median(v):.2f} / {p90:.2f} / {v[-1]:.2f} %")
            worst = [max(abs(r["errors"][m][k][mask]) for mask in MASKS) * 100 for r in rows]
            w1 = sum(x <= 1 for x in worst) / len(worst)
            w2 = sum(x <= 2 for x in worst) / len(worst)
            print(f"| {m} | {k} | " + " | ".join(cells) + f" | {100 * w1:.0f} % | {100 * w2:.0f} % |")


if __name__ == "__main__":
    main()
