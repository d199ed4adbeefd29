#!/usr/bin/env python3
"""Renormalization on a randomized family of grooms: does an estimator hold
on scenes it was not tuned on?

    python3 bench/family.py [--scenes 24] [--seed 1] [--draws 4] [--factors 5,15,50]
                            [--models paper,repeat,fragment,pooled] [--resolution 128]
    python3 bench/family.py --report     # the tables again, from bench/results/family.json

A seeded generator makes --scenes scenes that vary what breaks estimators:
the surface (NURBS patch, sphere, OBJ torus), geometric clumping on or off,
root-to-tip colour dark-to-light or light-to-dark, colour variation 0 to 1,
a front, back or rim key light, widths, lengths, combing and gravity,
perspective or orthographic views, and the hair count (so that the dense
pelt has from about 10 to 500 hairs a pixel). Each scene is rendered once
sparse, and for every factor RF: brute force with `--density RF`, and
each model rendered with `--renormalize RF` (which also narrows each hair's
brightness variation by √(1/RF), `render.renormalization_contrast`). Each stand-in is compared with its brute force by
`pelt compare --blur 2`: the relative error of mean luminance over all
pixels, the interior and the edge (masks from the reference's alpha).

Each scene is drawn --draws times (the groom's seed changed, all else
kept): a sparse render is one random draw of the groom, so a stand-in's
error is a bias (what the estimator gets wrong on average) plus the draw's
own noise, which no estimator working from that one draw can remove. The
noise floor is measured two ways: the draw-to-draw spread of the sparse
render's mean luminance, and two brute-force renders of different draws
compared with each other (blurred RMSE and SSIM, the floor for texture).

Writes bench/results/family.json (every scene's parameters and errors) and
prints, per model and factor: the single-draw |error| (median, p90, max per
mask, and the share of draws within 1 % and 2 % in every mask); the bias,
the mean error over the draws of a scene, with the same statistics over
scenes; and the floors. Build first: cargo build --release.
"""

import argparse
import os
import re
from concurrent.futures import ThreadPoolExecutor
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


def compare(test, ref, out):
    """`pelt compare --blur 2` of test against ref: relative error of mean
    luminance per mask, blurred RMSE of the image, SSIM."""
    run("compare", test, ref, "--blur", 2, "--json", out, "-q")
    c = json.load(open(out))
    r = c["image"]["blurred"]["relative_luminance"]
    rmse = c["image"]["blurred"]["rmse"]
    return {
        "lum": {m: r[m] for m in MASKS},
        "rmse": math.sqrt(sum(x * x for x in rmse[:3]) / 3),
        "ssim": c["ssim"],
    }


def pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, max(0, math.ceil(q * len(v)) - 1))]


def spread(values):
    return "%.2f / %.2f / %.2f %%" % (statistics.median(values), pct(values, 0.9), max(values))


def draw_of(text, seed, d):
    """The scene text with the groom's seed moved to draw d."""
    return re.sub(r"^seed = \d+$", f"seed = {seed + 7919 * d}", text, flags=re.M)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=24)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--draws", type=int, default=4, help="groom draws per scene (at least 2)")
    ap.add_argument("--factors", default="5,15,50")
    ap.add_argument("--models", default="paper,repeat,fragment,pooled")
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="renders at a time (one thread each)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "family.json"))
    ap.add_argument("--report", action="store_true", help="only print the tables of the saved --out")
    a = ap.parse_args()
    if a.report:
        saved = json.load(open(a.out))
        a.draws, a.seed, a.resolution = saved["draws"], saved["seed"], saved["resolution"]
        rows = saved["rows"]
        models = list(rows[0]["errors"][0])
        factors = list(rows[0]["errors"][0][models[0]])
        report(rows, models, factors, a)
        return
    if a.draws < 2:
        ap.error("--draws must be at least 2: the noise floor compares draws")
    factors = [f"{float(f):g}" for f in a.factors.split(",")]
    models = a.models.split(",")
    rng = random.Random(a.seed)
    scenes = [scene(i, rng, a.resolution) for i in range(a.scenes)]
    with tempfile.TemporaryDirectory() as t, ThreadPoolExecutor(a.jobs) as pool:
        d = Path(t)
        one = ("--threads", 1, "-q")

        def renders(i, k):
            text, p = scenes[i]
            s = d / f"s{i}_{k}.toml"
            s.write_text(draw_of(text, p["seed"], k))
            run("render", s, "-o", d / f"sp{i}_{k}.exr", "--stats", d / f"st{i}_{k}.json", *one)
            for rf in factors:
                run("render", s, "-o", d / f"de{i}_{k}_{rf}.exr", "--density", rf, *one)
                for m in models:
                    # Rendered with the factor, as a user would: renormalizing
                    # narrows each hair's brightness variation when it is
                    # shaded (`render.renormalization_contrast`), which
                    # `pelt renormalize` of the sparse render cannot.
                    test = d / f"t{i}_{k}_{m}_{rf}.exr"
                    run("render", s, "-o", test, "--renormalize", rf, "--model", m, *one)

        def judge(i, k):
            c = lambda test, ref, tag: compare(test, ref, d / f"c{i}_{k}_{tag}.json")
            e = {m: {rf: c(d / f"t{i}_{k}_{m}_{rf}.exr", d / f"de{i}_{k}_{rf}.exr", f"{m}{rf}") for rf in factors}
                 for m in models}
            # The floors, against draw 0: the sparse render's own draw noise,
            # and brute force against brute force of another draw.
            floor = {}
            if k > 0:
                floor["sparse"] = c(d / f"sp{i}_{k}.exr", d / f"sp{i}_0.exr", "sp")
                floor["dense"] = {rf: c(d / f"de{i}_{k}_{rf}.exr", d / f"de{i}_0_{rf}.exr", f"de{rf}") for rf in factors}
            return e, floor

        jobs = [(i, k) for i in range(a.scenes) for k in range(a.draws)]
        list(pool.map(lambda j: renders(*j), jobs))
        judged = dict(zip(jobs, pool.map(lambda j: judge(*j), jobs)))
        rows = []
        for i, (_, params) in enumerate(scenes):
            stats = json.load(open(d / f"st{i}_0.json"))
            params["n_mean"] = stats["n"]["mean"] if isinstance(stats.get("n"), dict) else None
            draws = [judged[(i, k)] for k in range(a.draws)]
            rows.append({"scene": i, "params": params, "errors": [e for e, _ in draws],
                         "floor": [f for _, f in draws[1:]]})
            e = draws[0][0]
            print(f"scene {i:2} {params['surface']:6} clump={params['clump']!s:5} {params['light']:5} "
                  f"{params['projection'][:5]} n={params['n_mean'] or 0:5.1f} "
                  + " ".join(f"{m}@{factors[len(factors) // 2]}={100 * e[m][factors[len(factors) // 2]]['lum']['all']:+.2f}%"
                             for m in models), file=sys.stderr, flush=True)
    Path(a.out).write_text(json.dumps({"seed": a.seed, "resolution": a.resolution, "draws": a.draws,
                                       "rows": rows}, indent=1) + "\n")
    report(rows, models, factors, a)


def report(rows, models, factors, a):
    """The tables BENCHMARKS.md shows, from the rows family.json holds."""
    print(f"{len(rows)} scenes × {a.draws} draws (seed {a.seed}, {a.resolution}²); "
          "|relative error of mean luminance|, σ = 2 px, median / p90 / max")
    print()
    print("Single draws:")
    print()
    print("| model | RF | all | interior | edge | draws ≤ 1 % in every mask | ≤ 2 % |")
    print("|---|---:|---|---|---|---:|---:|")
    for m in models:
        for rf in factors:
            errs = [e[m][rf]["lum"] for r in rows for e in r["errors"]]
            cells = [spread([abs(x[mask] or 0) * 100 for x in errs]) for mask in MASKS]
            worst = [max(abs(x[mask] or 0) for mask in MASKS) * 100 for x in errs]
            print(f"| {m} | {rf} | " + " | ".join(cells)
                  + f" | {100 * sum(w <= 1 for w in worst) / len(worst):.0f} % | {100 * sum(w <= 2 for w in worst) / len(worst):.0f} % |")
    print()
    print(f"Bias (the mean error over a scene's {a.draws} draws):")
    print()
    print("| model | RF | all | interior | edge | scenes ≤ 1 % in every mask | ≤ 2 % | ≤ 1 % + 2 s.e. |")
    print("|---|---:|---|---|---|---:|---:|---:|")
    for m in models:
        for rf in factors:
            runs = [{mask: [(e[m][rf]["lum"][mask] or 0) * 100 for e in r["errors"]] for mask in MASKS} for r in rows]
            bias = [{mask: statistics.mean(v[mask]) for mask in MASKS} for v in runs]
            cells = [spread([abs(b[mask]) for b in bias]) for mask in MASKS]
            worst = [max(abs(b[mask]) for mask in MASKS) for b in bias]
            # Within 1 % up to the bias's own standard error over the draws:
            # what an unbiased estimator shows on all but about 5 % of masks.
            se = lambda v: statistics.stdev(v) / math.sqrt(len(v))
            near = [all(abs(b[mask]) <= 1 + 2 * se(v[mask]) for mask in MASKS) for b, v in zip(bias, runs)]
            n = len(worst)
            print(f"| {m} | {rf} | " + " | ".join(cells)
                  + f" | {100 * sum(w <= 1 for w in worst) / n:.0f} % | {100 * sum(w <= 2 for w in worst) / n:.0f} % "
                  f"| {100 * sum(near) / n:.0f} % |")
    print()
    print("Noise floors (per scene, over its draws; median / p90 / max over scenes):")
    print()
    sd = lambda v: statistics.pstdev(v) if len(v) > 1 else 0.0
    for mask in MASKS:
        sparse = [100 * math.sqrt(statistics.mean((f["sparse"]["lum"][mask] or 0) ** 2 for f in r["floor"]) / 2)
                  for r in rows]
        print(f"- sparse draw noise, {mask}: {spread(sparse)} (rms difference of two draws / √2)")
    for m in models:
        for rf in factors:
            v = [100 * sd([e[m][rf]["lum"]["all"] or 0 for e in r["errors"]]) for r in rows]
            print(f"- {m} at RF {rf}, draw-to-draw sd of the error (all): {spread(v)}")
    print()
    print("Texture: blurred RMSE and SSIM against the brute force, and the brute force against another draw of itself:")
    print()
    print("| RF | floor: brute force vs brute force, RMSE / SSIM | " + " | ".join(models) + " |")
    print("|---:|---|" + "---|" * len(models))
    for rf in factors:
        fr = [f["dense"][rf] for r in rows for f in r["floor"]]
        cells = [f"{statistics.median(x['rmse'] for x in fr):.4f} / {statistics.median(x['ssim'] for x in fr):.3f}"]
        for m in models:
            es = [e[m][rf] for r in rows for e in r["errors"]]
            ratio = statistics.median(
                statistics.mean(e[m][rf]["rmse"] for e in r["errors"])
                / max(1e-12, statistics.mean(f["dense"][rf]["rmse"] for f in r["floor"])) for r in rows)
            cells.append(f"{statistics.median(x['rmse'] for x in es):.4f} / {statistics.median(x['ssim'] for x in es):.3f} "
                         f"({ratio:.2f}× floor)")
        print(f"| {rf} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
