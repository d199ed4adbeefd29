#!/usr/bin/env python3
"""pelt against Mitsuba 3 on the very same strands: a coverage pass.

    python3 bench/peers/coverage.py [--strands 120000] [--res 1024] [--spp 16,64,256]
                                    [--ref-spp 2048] [--window 256] [--repeat 3] [--out DIR]
                                    [--hiding depth,exact] [--profiles ribbon,round]
                                    [--scenes-only DIR] [--reference FILE.npz]

Polyline fur 0.1 px wide on a dome, hair only. The strands are made once
(numpy, seeded) and written twice: as OBJ polylines for pelt, and in
Mitsuba's curve text format (one `x y z r` line per point, a blank line
between curves) for its `linearcurve` shape. Mitsuba renders with a box
filter of one pixel and no emitters, so its alpha is the fraction of the
pixel's camera rays that hit hair: coverage. pelt renders the same view
with `profile = "ribbon"` and `"round"`, under `hiding = "depth"` (hairs
in a pixel composited as independent) and `"exact"` (their outlines'
overlap); its hair alpha is the same quantity, computed analytically.

The reference is Mitsuba at --ref-spp over a --window² crop at the centre
of the dome's upper edge, where fur and fringe meet. Each render is timed
and its alpha RMSE against the reference reported over the fur (inside the
dome's outline), the fringe (the ring beyond it that the hair reaches), and
both after a Gaussian blur of σ = 2 px. The reference's own noise, the
Bernoulli variance α(1 − α)/spp of its hit fractions, is in every raw
RMSE; the "own" columns take it out, sqrt(RMSE² − mean α(1 − α)/ref-spp),
and the Mitsuba spp that would match each pelt row's own error follows
from fitting own error = k/√spp to the Mitsuba rows.

Mitsuba's time is its `render()` call: `load_dict`, which reads the curve
file and builds the BVH, is outside it. pelt's "time" is the whole
command, reading the OBJ and writing the EXR included; "render only" is
the render's own (`--stats`), the same span as Mitsuba's, and the speed-up
in parentheses is taken from it.

Needs Mitsuba 3 (`pip install mitsuba`) with Debian's libllvm19 for the
`llvm_ad_rgb` variant, numpy and OpenEXR, and a release build of pelt.
Too slow for CI: it runs none of it.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
PELT = ROOT / "target" / "release" / "pelt"
EYE = np.array([0.0, 0.0, 4.0])
FOV = 40.0


def strands(n, seed=7, segments=4, length=0.25):
    """n hairs rooted uniformly on the front hemisphere of the unit sphere."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.0, 1.0, n)  # uniform by area on the +z hemisphere
    phi = rng.uniform(0.0, 2 * np.pi, n)
    s = np.sqrt(1 - z * z)
    root = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    tilt = rng.normal(0.0, 0.25, (n, 3))
    d = root + tilt
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = [root]
    p = root.copy()
    for k in range(segments):
        d = d + np.array([0.0, -0.15, 0.0]) / segments  # a little gravity
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        p = p + d * (length / segments)
        pts.append(p)
    return np.stack(pts, axis=1)  # (n, segments + 1, 3)


def pixels_per_unit(res, depth):
    return 0.5 * res / np.tan(np.radians(FOV / 2)) / depth


def write_obj(path, hairs):
    n, k, _ = hairs.shape
    with open(path, "w") as f:
        for h in hairs:
            for p in h:
                f.write(f"v {p[0]:.7f} {p[1]:.7f} {p[2]:.7f}\n")
        for i in range(n):
            f.write("l " + " ".join(str(i * k + j + 1) for j in range(k)) + "\n")


def write_mitsuba_curves(path, hairs, radius):
    with open(path, "w") as f:
        for h in hairs:
            for p in h:
                f.write(f"{p[0]:.7f} {p[1]:.7f} {p[2]:.7f} {radius:.9g}\n")
            f.write("\n")


def camera_toml(res):
    """The benchmark's camera as a pelt scene's [camera] table."""
    return f"""
[camera]
position = [{EYE[0]}, {EYE[1]}, {EYE[2]}]
look_at = [0.0, 0.0, 0.0]
fov = {FOV}
resolution = [{res}, {res}]
"""


def pelt_scene(obj, width, res, profile, hiding):
    return camera_toml(res) + f"""
[ambient]
intensity = 1.0

[render]
hiding = "{hiding}"

[[strands]]
file = "{obj}"
width = {width:.9g}
root_color = [1.0, 1.0, 1.0]
profile = "{profile}"
"""


def read_alpha(exr):
    import OpenEXR
    f = OpenEXR.File(str(exr), separate_channels=True)
    return np.asarray(f.channels()["hair.A"].pixels, dtype=np.float64)


def render_pelt(d, obj, width, res, profile, hiding, repeat=1):
    """(wall seconds, render seconds, alpha): the wall time of the whole
    command (reading the strands, writing the EXR), and the render's own,
    from `--stats`, which is what Mitsuba's `render()` is timed for (its
    `load_dict` reads the curves and builds the BVH outside the timing).
    With `repeat`, the medians of that many runs: a run of pelt takes
    seconds, and on a machine whose speed drifts from minute to minute one
    run is a draw, where Mitsuba's minutes average the drift out. Every
    run must give the same alpha."""
    scene = d / f"pelt-{profile}-{hiding}.toml"
    scene.write_text(pelt_scene(obj, width, res, profile, hiding))
    out = d / f"pelt-{profile}-{hiding}.exr"
    stats = d / f"pelt-{profile}-{hiding}.json"
    walls, renders, alpha = [], [], None
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run([str(PELT), "render", str(scene), "-o", str(out), "-q", "--stats", str(stats)], check=True)
        walls.append(time.perf_counter() - t)
        renders.append(json.loads(stats.read_text())["timing"]["seconds"])
        a = read_alpha(out)
        if alpha is not None and not np.array_equal(a, alpha):
            sys.exit(f"pelt {hiding}, {profile}: two runs of the same scene gave different alpha")
        alpha = a
    return float(np.median(walls)), float(np.median(renders)), alpha


def render_mitsuba(curves, res, spp, crop=None):
    import mitsuba as mi
    film = {"type": "hdrfilm", "width": res, "height": res, "pixel_format": "rgba", "rfilter": {"type": "box"}}
    if crop:
        (x, y, w) = crop
        film.update(crop_offset_x=x, crop_offset_y=y, crop_width=w, crop_height=w)
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "direct"},
        "sensor": {
            "type": "perspective", "fov": FOV, "fov_axis": "y",
            "to_world": mi.ScalarTransform4f().look_at(origin=list(EYE), target=[0, 0, 0], up=[0, 1, 0]),
            "film": film,
            "sampler": {"type": "independent", "sample_count": spp},
        },
        "curves": {"type": "linearcurve", "filename": str(curves)},
    })
    t = time.perf_counter()
    img = np.array(mi.render(scene, spp=spp))
    return time.perf_counter() - t, img[..., 3].astype(np.float64)


def blur(a, sigma=2.0):
    r = int(np.ceil(3 * sigma))
    k = np.exp(-np.arange(-r, r + 1) ** 2 / (2 * sigma * sigma))
    k /= k.sum()
    pad = np.pad(a, r, mode="edge")
    a = np.apply_along_axis(lambda v: np.convolve(v, k, mode="valid"), 0, pad)
    return np.apply_along_axis(lambda v: np.convolve(v, k, mode="valid"), 1, a)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--strands", type=int, default=120_000)
    ap.add_argument("--res", type=int, default=1024)
    ap.add_argument("--spp", default="16,64,256")
    ap.add_argument("--ref-spp", type=int, default=2048)
    ap.add_argument("--window", type=int, default=256)
    ap.add_argument("--width-px", type=float, default=0.1, help="hair width on screen at the dome's front, pixels")
    ap.add_argument("--hiding", default="depth,exact", help="pelt hiding modes to run")
    ap.add_argument("--profiles", default="ribbon,round", help="pelt hair profiles to run")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each pelt row; its times are their medians")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--reference", metavar="FILE.npz",
                    help="keep the reference here: read it when the file holds one made with the same "
                         "strands, resolution, width, window and spp, else render it and write it there "
                         "(pelt's own runs then take minutes, not the reference's)")
    ap.add_argument("--scenes-only", metavar="DIR",
                    help="write the fur (fur.obj) and pelt's scenes (HIDING-PROFILE.toml) into DIR and stop: "
                         "no Mitsuba, for timing pelt alone (bench/tiles.py)")
    a = ap.parse_args()
    if a.scenes_only:
        d = Path(a.scenes_only)
        d.mkdir(parents=True, exist_ok=True)
        width = a.width_px / pixels_per_unit(a.res, EYE[2] - 1.0)
        write_obj(d / "fur.obj", strands(a.strands))
        for hiding in a.hiding.split(","):
            for profile in a.profiles.split(","):
                (d / f"{hiding}-{profile}.toml").write_text(pelt_scene(d / "fur.obj", width, a.res, profile, hiding))
        print(f"wrote {d}/fur.obj and its scenes", file=sys.stderr)
        return
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")

    res = a.res
    depth_front = EYE[2] - 1.0
    width = a.width_px / pixels_per_unit(res, depth_front)
    hairs = strands(a.strands)
    # The window: centred on the dome's upper outline, where fur meets fringe.
    s = pixels_per_unit(res, EYE[2])  # the outline is near the dome's centre depth
    cx = res // 2
    top = int(res / 2 - 1.0 * s / np.sqrt(1 - 1 / EYE[2] ** 2))
    w = a.window
    x0, y0 = max(0, cx - w // 2), max(0, min(res - w, top - w // 2))
    # Fur: inside the dome's outline; fringe: beyond it, within the hair's reach.
    yy, xx = np.mgrid[y0:y0 + w, x0:x0 + w] + 0.5
    rad = np.hypot(xx - res / 2, yy - res / 2)
    outline = 1.0 * s / np.sqrt(1 - 1 / EYE[2] ** 2)
    fur = rad < outline * 0.97
    fringe = (rad > outline * 1.01) & (rad < outline * 1.35)

    rows = []
    with tempfile.TemporaryDirectory() as t:
        d = Path(t)
        obj, curves = d / "fur.obj", d / "fur.txt"
        write_obj(obj, hairs)
        write_mitsuba_curves(curves, hairs, 0.5 * width)
        ref = None
        key = np.array([a.strands, res, a.ref_spp, x0, y0, w, a.width_px], dtype=np.float64)
        cache = Path(a.reference) if a.reference else None
        if cache and cache.exists():
            kept = np.load(cache)
            if np.array_equal(kept["key"], key):
                ref, ref_t = kept["alpha"], float(kept["seconds"])
                print(f"reference: read from {cache} (made in {ref_t:.1f} s)", file=sys.stderr, flush=True)
        if ref is None:
            ref_t, ref = render_mitsuba(curves, res, a.ref_spp, crop=(x0, y0, w))
            print(f"reference: Mitsuba {a.ref_spp} spp over {w}² in {ref_t:.1f} s", file=sys.stderr, flush=True)
            if cache:
                tmp = cache.with_name(cache.name + ".tmp.npz")
                np.savez(tmp, key=key, alpha=ref, seconds=ref_t)
                os.replace(tmp, cache)

        # The reference's noise variance per pixel, to take out of each RMSE.
        ref_var = ref * (1.0 - ref) / a.ref_spp

        def measure(name, seconds, alpha_full, spp=None, render_seconds=None):
            win = alpha_full[y0:y0 + w, x0:x0 + w]
            err = win - ref
            be = blur(win) - blur(ref)
            rmse = lambda e, m: float(np.sqrt(np.mean(e[m] ** 2)))
            own = lambda e, m: float(np.sqrt(max(np.mean(e[m] ** 2) - np.mean(ref_var[m]), 0.0)))
            row = {"renderer": name, "seconds": seconds, "spp": spp,
                   "render_seconds": seconds if render_seconds is None else render_seconds,
                   "fur": rmse(err, fur), "fringe": rmse(err, fringe),
                   "fur_own": own(err, fur), "fringe_own": own(err, fringe),
                   "fur_blurred": rmse(be, fur), "fringe_blurred": rmse(be, fringe),
                   "mean_error_fur": float(np.mean(err[fur]))}
            rows.append(row)
            print(f"{name:22} {seconds:8.2f} s  fur {row['fur']:.4f} (own {row['fur_own']:.4f}) "
                  f"fringe {row['fringe']:.4f} (own {row['fringe_own']:.4f}) "
                  f"blurred {row['fur_blurred']:.4f}/{row['fringe_blurred']:.4f} bias {row['mean_error_fur']:+.4f}",
                  file=sys.stderr, flush=True)

        for hiding in a.hiding.split(","):
            for profile in a.profiles.split(","):
                sec, rsec, alpha = render_pelt(d, obj, width, res, profile, hiding, a.repeat)
                measure(f"pelt {hiding}, {profile}", sec, alpha, render_seconds=rsec)
        for spp in map(int, a.spp.split(",")):
            sec, alpha = render_mitsuba(curves, res, spp)
            measure(f"Mitsuba {spp} spp", sec, alpha, spp)

    # Mitsuba's own error falls as k/√spp and its time grows as c·spp:
    # fitted to its rows, they give the spp and the time at which Mitsuba
    # would match each pelt row.
    mits = [r for r in rows if r["spp"]]
    for mask in ("fur", "fringe"):
        k = float(np.exp(np.mean([np.log(r[f"{mask}_own"] * np.sqrt(r["spp"])) for r in mits])))
        c = float(np.mean([r["seconds"] / r["spp"] for r in mits]))
        for r in rows:
            if not r["spp"] and r[f"{mask}_own"] > 0:
                spp = (k / r[f"{mask}_own"]) ** 2
                r[f"{mask}_equal_spp"] = spp
                r[f"{mask}_equal_seconds"] = c * spp
                r[f"{mask}_speedup"] = c * spp / r["seconds"]
                r[f"{mask}_speedup_render"] = c * spp / r["render_seconds"]

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"peers_coverage_{a.strands}.json").write_text(json.dumps({
        "strands": a.strands, "resolution": res, "window": [x0, y0, w], "reference_spp": a.ref_spp,
        "width_px": a.width_px, "cores": os.cpu_count(), "rows": rows}, indent=1))
    print("| renderer | time (s) | render only (s) | alpha RMSE fur (own) | fringe (own) | fur, σ 2 | fringe, σ 2 | mean error, fur "
          "| Mitsuba at equal own error, fur / fringe | pelt faster by, fur / fringe (render only) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        eq = speed = ""
        if not r["spp"]:
            # An own error of 0 is one the reference's noise hides: Mitsuba
            # would need more than the reference's spp to match it.
            eq = " / ".join(f"{r[m + '_equal_spp']:.0f} spp, {r[m + '_equal_seconds']:.0f} s"
                            if m + "_equal_spp" in r else f"> {a.ref_spp} spp"
                            for m in ("fur", "fringe"))
            speed = " / ".join(f"{r[m + '_speedup']:.0f}× ({r[m + '_speedup_render']:.0f}×)"
                               if m + "_speedup" in r else "—" for m in ("fur", "fringe"))
        print(f"| {r['renderer']} | {r['seconds']:.2f} | {r['render_seconds']:.2f} | {r['fur']:.4f} ({r['fur_own']:.4f}) | "
              f"{r['fringe']:.4f} ({r['fringe_own']:.4f}) | {r['fur_blurred']:.4f} | {r['fringe_blurred']:.4f} | "
              f"{r['mean_error_fur']:+.4f} | {eq} | {speed} |")


if __name__ == "__main__":
    main()
