#!/usr/bin/env python3
"""Fidelity benchmark: how well does a renormalized render of n hairs stand
in for a brute-force render of RF·n hairs?

    python3 bench/fidelity.py [--factors 2,5,15,50] [--scenes paper,sphere,mesh,snow]

For each scene and factor RF it renders the brute-force reference
(--density RF) and four stand-ins from the sparse groom: image-space
renormalization with the `paper`, `repeat` and `fragment` models, and the
`widen` geometric baseline (Cook et al. 2007). Each is compared with
`pelt compare` (blur σ = 2 px, and none). The same is done with
hiding = "unordered" for the paper model. Results go to
bench/results/fidelity.json (rows of the scenes run replace their old
rows; other scenes' rows are kept), a Markdown table to stdout, and two
plots to docs/images/. `widen` widens hair only: particles are not
compensated. Build first: cargo build --release.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PELT = ROOT / "target" / "release" / "pelt"
SCENES = {
    "paper": "scenes/paper.toml",
    "sphere": "scenes/sphere.toml",
    "mesh": "scenes/mesh.toml",
    # Hair and motion-blurred particles in one shot: particles renormalize too.
    "snow": "scenes/snow.toml",
}
METHODS = {
    "paper": ["--model", "paper"],
    "repeat": ["--model", "repeat"],
    "fragment": ["--model", "fragment"],
    "pooled": ["--model", "pooled"],
    "widen": ["--compensation", "widen"],
}


def pelt(*args):
    start = time.perf_counter()
    subprocess.run([str(PELT), *map(str, args)], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def compare(test, ref, blur, out):
    pelt("compare", test, ref, "--blur", blur, "--json", out, "-q")
    return json.load(open(out))


def summarize(c):
    def layer(e):
        r = e["relative_luminance"]
        rgb = (sum(x * x for x in e["rmse"][:3]) / 3) ** 0.5
        return {"all": r["all"], "interior": r["interior"], "edge": r["edge"], "rmse_rgb": rgb, "alpha_mae": e["alpha_mae"]}
    return {"sharp": layer(c["image"]["sharp"]), "blurred": layer(c["image"]["blurred"]), "ssim": c["ssim"]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--factors", default="2,5,15,50")
    ap.add_argument("--scenes", default="paper,sphere,mesh,snow")
    a = ap.parse_args()
    factors = [float(f) for f in a.factors.split(",")]
    results = []
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        for name in a.scenes.split(","):
            base = (ROOT / SCENES[name]).read_text()
            for hiding in ("depth", "unordered"):
                text = re.sub(r'(?m)^hiding = .*$', "", base)
                text = text.replace("[render]", f'[render]\nhiding = "{hiding}"', 1) if "[render]" in text else text + f'\n[render]\nhiding = "{hiding}"\n'
                scene = d / f"{name}-{hiding}.toml"
                scene.write_text(text)
                # Relative paths in the scene (meshes) resolve from its folder.
                if "assets/" in text:
                    scene.write_text(text.replace('"assets/', f'"{ROOT / "scenes" / "assets"}/'))
                stats = d / "s.json"
                t1 = pelt("render", scene, "-o", d / "sparse.exr", "--stats", stats, "-q")
                sparse_stats = json.load(open(stats))
                hairs, particles = sparse_stats["hairs"], sparse_stats.get("particles", 0)
                for rf in factors:
                    ref = d / "ref.exr"
                    t_ref = pelt("render", scene, "-o", ref, "--density", rf, "--stats", stats, "-q")
                    ref_stats = json.load(open(stats))
                    ref_frags = ref_stats["dalpha"]["fragments"] + (ref_stats.get("particle_dalpha") or {}).get("fragments", 0)
                    methods = METHODS if hiding == "depth" else {"paper": METHODS["paper"], "fragment": METHODS["fragment"]}
                    for method, flags in methods.items():
                        out = d / f"{method}.exr"
                        t = pelt("render", scene, "-o", out, "--renormalize", rf, *flags, "-q")
                        row = {
                            "scene": name, "hiding": hiding, "rf": rf, "method": method, "hairs": hairs,
                            "reference_hairs": int(round(hairs * rf)), "reference_fragments": ref_frags,
                            "particles": particles, "reference_particles": int(round(particles * rf)),
                            "seconds": t, "reference_seconds": t_ref, "sparse_seconds": t1,
                            "sigma2": summarize(compare(out, ref, 2.0, d / "c.json")),
                        }
                        results.append(row)
                        b = row["sigma2"]["blurred"]
                        print(f"{name:6} {hiding:9} RF {rf:4.0f} {method:8} all {100 * b['all']:+6.2f}% interior "
                              f"{100 * b['interior']:+6.2f}% edge {100 * b['edge']:+6.2f}%  {t:6.2f}s vs {t_ref:6.2f}s",
                              file=sys.stderr, flush=True)
    out = ROOT / "bench" / "results" / "fidelity.json"
    run = {r["scene"] for r in results}
    kept = []
    if out.exists():
        kept = [r for r in json.load(open(out))["results"] if r["scene"] not in run]
    out.write_text(json.dumps({"machine": os.uname().nodename, "cores": os.cpu_count(), "results": kept + results}, indent=1))
    print(f"wrote {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
