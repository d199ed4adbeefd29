#!/usr/bin/env python3
"""pelt's hair fibre and shadows against Mitsuba 3: a whole lit image.

    target/peers-venv/bin/python bench/peers/hair_image.py [--strands 30000] [--res 256]
        [--spp 1024] [--melanin brown,blond] [--lights side,back,front] [--multiple-spp 256] [--out DIR]

The strands are the coverage benchmark's dome of fur (coverage.py), here
0.3 px wide, so that the fur is some ten hairs deep and shadows itself.
Both renderers see the same strands, camera and one distant light:

- Mitsuba: `bsplinecurve` through the same points (see
  write_mitsuba_bspline for why not `linearcurve`) with its `hair` BSDF (Chiang et al. 2016) at the
  same eumelanin, pheomelanin, roughness 0.3/0.3, cuticle tilt 2° and IOR
  1.55; a `directional` emitter of the same irradiance; the `path`
  integrator at `max_depth = 2`, which is direct lighting with ray-traced
  shadows; a one-pixel box filter; --spp samples a pixel.
- pelt: `shading = "hair"` with the same fibre, round profile, no ambient,
  without shadows and with a deep opacity map (its defaults: 512², 64
  layers), hiding "depth" and "exact", single scattering
  (`multiple_scattering = false`, as Mitsuba's `max_depth = 2`); and with
  its default dual scattering against Mitsuba at `max_depth = 16`.

Mitsuba's renders are kept in --cache (default target/peers-cache), so a
second run redoes only pelt's rows.

Reported over the fur (pixels the reference covers at α > 0.05): mean
luminance of the premultiplied colour against Mitsuba's, and the blurred
per-pixel error: mean |blur(pelt) − blur(ref)| over mean blur(ref), σ =
2 px. The reference's own noise is in that figure; a second Mitsuba render
with another seed gives its floor. The mean error is also given over the
image's middle (within 30 px of its centre), where the front light's rays
are within 5° of the camera's. With --multiple-spp, Mitsuba also
renders at `max_depth = 16` (light scattered from hair to hair), to
measure what direct lighting alone leaves out.

Needs Mitsuba 3 with libllvm19 (bench/peers/setup.sh), numpy, OpenEXR and
a release build of pelt. Too slow for CI: it runs none of it.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from coverage import (EYE, FOV, PELT, ROOT, blur, camera_toml, pixels_per_unit, strands,  # noqa: E402
                      write_mitsuba_curves, write_obj)

MELANIN = {"black": (8.0, 0.0), "brown": (1.3, 0.0), "blond": (0.3, 0.0), "red": (0.3, 1.3)}
# Directions the light travels: from the upper left and a little in front,
# from behind the fur (rim light), and from the camera itself (a key light
# beside the lens: where a point the camera sees is also one the light
# reaches, which a shadow map cannot know).
LIGHTS = {"side": [-0.6, -0.5, -0.62], "back": [0.2, -0.35, 0.9], "front": [0.0, 0.0, -1.0]}
IRRADIANCE = 3.0
PASS_SPP = 256
LUMA = np.array([0.2126, 0.7152, 0.0722])


def write_mitsuba_bspline(path, hairs, radius):
    """The polylines as cubic B-splines for Mitsuba's `bsplinecurve`.

    Mitsuba's `hair` BSDF expects the fibre along its shading frame's
    second axis. `linearcurve` (3.9.1) gives no derivatives along the
    curve and its frame is an arbitrary one about the normal, so the
    BSDF there sees the fibre pointing anywhere; `bsplinecurve` orients
    it. Each polyline P0..Pn becomes the control points P0 − (P1 − P0),
    P0, ..., Pn, Pn + (Pn − Pn−1): a uniform cubic B-spline passes through
    (Q_{i−1} + 4Q_i + Q_{i+1}) / 6, which is P_i where the polyline is
    straight, so the ends are exact and a bend moves by a sixth of its
    second difference (here under 0.05 px)."""
    ends = (2 * hairs[:, :1] - hairs[:, 1:2], 2 * hairs[:, -1:] - hairs[:, -2:-1])
    write_mitsuba_curves(path, np.concatenate([ends[0], hairs, ends[1]], axis=1), radius)


# A light's deep shadow map at its defaults.
DEEP = 'shadow_map = { kind = "deep" }'


def pelt_scene(obj, width, res, melanin, light, shadows, hiding, render_extra="", light_extra="", multiple=False):
    eu, pheo = MELANIN[melanin]
    return camera_toml(res) + f"""
[ambient]
intensity = 0.0

[render]
hiding = "{hiding}"
{render_extra}

[[distant_light]]
direction = {light}
intensity = {IRRADIANCE}
shadows = {str(shadows).lower()}
{light_extra}

[[strands]]
file = "{obj}"
width = {width:.9g}
profile = "round"
shading = "hair"
fiber = {{ eumelanin = {eu}, pheomelanin = {pheo}, roughness = [0.3, 0.3], cuticle_tilt = 2.0, multiple_scattering = {str(multiple).lower()} }}
"""


def read_rgba(exr, layer="hair."):
    import OpenEXR
    f = OpenEXR.File(str(exr), separate_channels=True)
    ch = f.channels()
    return np.stack([np.asarray(ch[layer + c].pixels, dtype=np.float64) for c in "RGBA"], axis=-1)


def render_pelt(d, obj, width, res, melanin, light, shadows, hiding, render_extra="", light_extra="", multiple=False):
    name = "pelt"
    scene = d / f"{name}.toml"
    scene.write_text(pelt_scene(obj, width, res, melanin, light, shadows, hiding, render_extra, light_extra, multiple))
    out = d / f"{name}.exr"
    t = time.perf_counter()
    subprocess.run([str(PELT), "render", str(scene), "-o", str(out), "-q"], check=True)
    return time.perf_counter() - t, read_rgba(out)


def mitsuba_cached(cache, strands, *args):
    """render_mitsuba(*args) in a fresh process, kept in `cache` (a folder,
    or None) under its parameters, so that pelt's rows can be rerun alone."""
    curves, res, spp, melanin, light, max_depth, *seed = args
    key = f"{strands}-{res}-{spp}-{melanin}-{'_'.join(map(str, light))}-{max_depth}-{seed[0] if seed else 0}"
    if cache:
        path = Path(cache) / f"{key}.npz"
        if path.exists():
            z = np.load(path)
            return float(z["seconds"]), z["image"]
    seconds, img = in_fresh_process(render_mitsuba, *args)
    if cache:
        Path(cache).mkdir(parents=True, exist_ok=True)
        np.savez(path, seconds=seconds, image=img)
    return seconds, img


def in_fresh_process(f, *args):
    """f(*args) in a new Python process. Mitsuba 3.9.1 crashes (SIGSEGV)
    loading a second curve scene after rendering one in several passes;
    a process per render sidesteps it."""
    import concurrent.futures
    import multiprocessing
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as ex:
        return ex.submit(f, *args).result()


def render_mitsuba(curves, res, spp, melanin, light, max_depth, seed=0):
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    eu, pheo = MELANIN[melanin]
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": max_depth, "hide_emitters": True},
        "sensor": {
            "type": "perspective", "fov": FOV, "fov_axis": "y",
            "to_world": mi.ScalarTransform4f().look_at(origin=list(EYE), target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": res, "height": res, "pixel_format": "rgba",
                     "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": min(spp, PASS_SPP)},
        },
        "sun": {"type": "directional", "direction": light, "irradiance": {"type": "rgb", "value": IRRADIANCE}},
        "curves": {"type": "bsplinecurve", "filename": str(curves),
                   "bsdf": {"type": "hair", "eumelanin": eu, "pheomelanin": pheo,
                            "longitudinal_roughness": 0.3, "azimuthal_roughness": 0.3,
                            "scale_tilt": 2.0, "int_ior": 1.55}},
    })
    # In passes of at most PASS_SPP: one wavefront of 1024 spp over 256²
    # pixels crashes Mitsuba 3.9.1's LLVM backend on curves.
    t = time.perf_counter()
    img, done = 0.0, 0
    while done < spp:
        k = min(PASS_SPP, spp - done)
        img = img + k * np.array(mi.render(scene, spp=k, seed=seed * 1000 + done), dtype=np.float64)
        done += k
    return time.perf_counter() - t, img / spp


def luminance(rgba):
    return rgba[..., :3] @ LUMA


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--strands", type=int, default=30_000)
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--width-px", type=float, default=0.3, help="hair width on screen at the dome's front, pixels")
    ap.add_argument("--melanin", default="brown,blond")
    ap.add_argument("--lights", default="side,back,front")
    ap.add_argument("--multiple-spp", type=int, default=256,
                    help="spp of the max_depth 16 render that measures multiple scattering (0: none)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--cache", default=str(ROOT / "target" / "peers-cache"),
                    help="folder keeping Mitsuba's renders, to rerun pelt's rows alone ('' for none)")
    a = ap.parse_args()
    res = a.res
    width = a.width_px / pixels_per_unit(res, EYE[2] - 1.0)
    hairs = strands(a.strands)
    rows = []
    with tempfile.TemporaryDirectory() as t:
        d = Path(t)
        obj, curves = d / "fur.obj", d / "fur.txt"
        write_obj(obj, hairs)
        write_mitsuba_bspline(curves, hairs, 0.5 * width)
        for light_name in a.lights.split(","):
            light = LIGHTS[light_name]
            for melanin in a.melanin.split(","):
                ref_t, ref = mitsuba_cached(a.cache, a.strands, curves, res, a.spp, melanin, light, 2)
                fur = ref[..., 3] > 0.05
                # The middle of the image, within 30 px of its centre: where
                # the camera's rays are within 5° of the front light's.
                yy, xx = np.mgrid[:res, :res]
                centre = fur & (np.hypot(yy - (res - 1) / 2, xx - (res - 1) / 2) < 30 * res / 256)
                ref_l = luminance(ref)
                ref_b = blur(ref_l)

                def measure(name, seconds, img, ref=ref, ref_l=ref_l, ref_b=ref_b):
                    lum = luminance(img)
                    row = {"light": light_name, "melanin": melanin, "renderer": name, "seconds": seconds,
                           "mean_luminance": float(lum[fur].mean()),
                           "mean_error": float(lum[fur].mean() / ref_l[fur].mean() - 1.0),
                           "blurred_error": float(np.abs(blur(lum) - ref_b)[fur].mean() / ref_b[fur].mean()),
                           "alpha_error": float(img[..., 3][fur].mean() / ref[..., 3][fur].mean() - 1.0),
                           "centre_error": float(lum[centre].mean() / ref_l[centre].mean() - 1.0)}
                    rows.append(row)
                    print(f"{light_name:5} {melanin:6} {name:34} {seconds:7.1f} s  mean {row['mean_error']:+.4f}  "
                          f"blurred {row['blurred_error']:.4f}  alpha {row['alpha_error']:+.4f}  centre {row['centre_error']:+.4f}",
                          file=sys.stderr, flush=True)

                measure(f"Mitsuba {a.spp} spp (reference)", ref_t, ref)
                sec, again = mitsuba_cached(a.cache, a.strands, curves, res, a.spp, melanin, light, 2, 1)
                measure(f"Mitsuba {a.spp} spp, another seed", sec, again)
                if a.multiple_spp:
                    sec, multi = mitsuba_cached(a.cache, a.strands, curves, res, a.multiple_spp, melanin, light, 16)
                    measure(f"Mitsuba {a.multiple_spp} spp, max_depth 16", sec, multi)
                    # pelt with light scattered between hairs (dual
                    # scattering, its default), against that render.
                    multi_l = luminance(multi)
                    against = {"ref": multi, "ref_l": multi_l, "ref_b": blur(multi_l)}
                    for hiding in ("depth", "exact"):
                        sec, img = render_pelt(d, obj, width, res, melanin, light, False, hiding, multiple=True)
                        measure(f"pelt {hiding}, no shadows, multiple, vs max_depth 16", sec, img, **against)
                        sec, img = render_pelt(d, obj, width, res, melanin, light, True, hiding, multiple=True)
                        measure(f"pelt {hiding}, shadows, multiple, vs max_depth 16", sec, img, **against)
                    sec, img = render_pelt(d, obj, width, res, melanin, light, True, "exact", "", DEEP, multiple=True)
                    measure("pelt exact, shadows, multiple, deep map, vs max_depth 16", sec, img, **against)
                    sec, img = render_pelt(d, obj, width, res, melanin, light, True, "depth")
                    measure("pelt depth, shadows, single, vs max_depth 16", sec, img, **against)
                for hiding in ("depth", "exact"):
                    for shadows in (False, True):
                        sec, img = render_pelt(d, obj, width, res, melanin, light, shadows, hiding)
                        measure(f"pelt {hiding}, {'shadows' if shadows else 'no shadows'}", sec, img)
                # What the defaults buy: the map's 64 layers, and shading
                # every 2 px along a hair instead of at its vertices only.
                for label, r_extra, l_extra in [("16 layers", "", "shadow_map = { layers = 16 }"),
                                                ("shading at vertices", "shading_rate = inf", ""),
                                                ("shading_rate 1", "shading_rate = 1", "")]:
                    sec, img = render_pelt(d, obj, width, res, melanin, light, True, "depth", r_extra, l_extra)
                    measure(f"pelt depth, shadows, {label}", sec, img)
                sec, img = render_pelt(d, obj, width, res, melanin, light, True, "exact", "",
                                       "shadow_map = { resolution = 1024 }")
                measure("pelt exact, shadows, 1024² map", sec, img)
                # A deep shadow map (its defaults, 2048 texels): each hair's
                # own fragments left out, the map averaged along the hair.
                for hiding in ("depth", "exact"):
                    sec, img = render_pelt(d, obj, width, res, melanin, light, True, hiding, "", DEEP)
                    measure(f"pelt {hiding}, shadows, deep map", sec, img)

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "peers_hair_image.json").write_text(json.dumps({
        "strands": a.strands, "resolution": res, "spp": a.spp, "width_px": a.width_px,
        "irradiance": IRRADIANCE, "lights": LIGHTS, "cores": os.cpu_count(), "rows": rows}, indent=1))
    print("| light | hair | renderer | time (s) | mean luminance | mean error | blurred per-pixel error | alpha error "
          "| mean error, centre |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r['light']} | {r['melanin']} | {r['renderer']} | {r['seconds']:.1f} | {r['mean_luminance']:.4f} | "
              f"{r['mean_error'] * 100:+.1f} % | {r['blurred_error'] * 100:.1f} % | {r['alpha_error'] * 100:+.1f} % "
              f"| {r['centre_error'] * 100:+.1f} % |")


if __name__ == "__main__":
    main()
