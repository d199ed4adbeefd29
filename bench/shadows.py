#!/usr/bin/env python3
"""Renormalized shadows against brute force, and what shadows cost.

    python3 bench/shadows.py [--factors 5,15] [--scenes paper,sphere,mesh]

Each scene is rendered with every light casting shadows (its
`shadows = false` turned on; the defaults otherwise: a 512² map of 64
layers). For each factor RF, three renders of the sparse groom:

- `--renormalize RF` (the default `pooled` model), whose shadow maps count
  each light-view fragment RF times: the dense pelt's shadow;
- the same with `--shadow-factor 1`: the sparse groom's own shadows;
- no shadows at all, renormalized;

are compared with the brute force, `--density RF` with shadows, by
`pelt compare --blur 2`: relative error of mean luminance over all pixels,
the interior and the edge. Then the cost: wall time and peak memory of the
plain render (RF 1) with and without shadows, best of two; and the same for
the lit image `pelt demo` makes (scenes/paper.toml with every light's
shadows on and its intensity doubled, the fibre's `shading = "hair"`,
`--renormalize 15`; crates/pelt-cli/src/demo.rs, `lit`).

Results go to bench/results/shadows.json and a Markdown table to stdout.
Build first: cargo build --release.
"""

import argparse
import json
import os
import re
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from render import ROOT  # noqa: E402
from render import run as run_pelt  # noqa: E402

SCENES = {"paper": "scenes/paper.toml", "sphere": "scenes/sphere.toml", "mesh": "scenes/mesh.toml"}


def pelt(*args):
    """Runs pelt (bench/render.py's runner); returns (seconds, peak resident MiB)."""
    seconds, peak = run_pelt([str(a) for a in args])
    return seconds, peak / 2**20


def errors(test, ref, out):
    pelt("compare", test, ref, "--blur", 2, "--json", out, "-q")
    r = json.load(open(out))["image"]["blurred"]["relative_luminance"]
    return {k: r[k] for k in ("all", "interior", "edge")}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--factors", default="5,15")
    ap.add_argument("--scenes", default="paper,sphere,mesh")
    a = ap.parse_args()
    rows, costs, temporary = [], [], []
    try:
        run(a, rows, costs, temporary)
    finally:
        for p in temporary:
            p.unlink(missing_ok=True)
    report(rows, costs)


def run(a, rows, costs, temporary):
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        for name in a.scenes.split(","):
            src = ROOT / SCENES[name]
            text = src.read_text()
            # Beside the original, so that its relative asset paths hold.
            lit = src.with_name(f".bench-shadows-{os.getpid()}-{name}.toml")
            dark = src.with_name(f".bench-shadows-{os.getpid()}-{name}-unshadowed.toml")
            lit.write_text(re.sub(r"(?m)^shadows = false$", "shadows = true", text))
            dark.write_text(re.sub(r"(?m)^shadows = true$", "shadows = false", lit.read_text()))
            temporary.extend([lit, dark])
            for rf in map(float, a.factors.split(",")):
                ref = d / "ref.exr"
                pelt("render", lit, "-o", ref, "--density", rf, "-q")
                row = {"scene": name, "rf": rf}
                for label, scene, extra in [("renormalized", lit, []),
                                            ("not renormalized", lit, ["--shadow-factor", 1]),
                                            ("no shadows", dark, [])]:
                    out = d / "test.exr"
                    pelt("render", scene, "-o", out, "--renormalize", rf, "-q", *extra)
                    row[label] = errors(out, ref, d / "c.json")
                rows.append(row)
                print(f"{name} RF {rf:g}: " + "  ".join(
                    f"{k} " + "/".join(f"{row[k][m] * 100:+.2f}" for m in ("all", "interior", "edge"))
                    for k in ("renormalized", "not renormalized", "no shadows")), file=sys.stderr, flush=True)
            runs = {}
            for label, scene in (("without", dark), ("with", lit)):
                runs[label] = min((pelt("render", scene, "-o", d / "cost.exr", "-q") for _ in range(2)))
            costs.append({"scene": name, "seconds_without": runs["without"][0], "seconds_with": runs["with"][0],
                          "mib_without": runs["without"][1], "mib_with": runs["with"][1]})
        costs.append(demo_cost(d, temporary))


def demo_cost(d, temporary):
    """The cost of shadows in the demo's own lit image, as `pelt demo` renders it."""
    src = ROOT / SCENES["paper"]
    text = re.sub(r"(?m)^intensity = ([0-9.]+)\nshadows = false$",
                  lambda m: f"intensity = {2 * float(m.group(1))}\nshadows = true", src.read_text())
    text = re.sub(r"(?m)^(\[\[groom\]\])$", "\\1\nshading = \"hair\"", text)
    lit = src.with_name(f".bench-shadows-{os.getpid()}-demo.toml")
    dark = src.with_name(f".bench-shadows-{os.getpid()}-demo-unshadowed.toml")
    lit.write_text(text)
    dark.write_text(text.replace("shadows = true", "shadows = false"))
    temporary.extend([lit, dark])
    runs = {}
    for label, scene in (("without", dark), ("with", lit)):
        runs[label] = min((pelt("render", scene, "-o", d / "cost.exr", "-q", "--renormalize", 15) for _ in range(2)))
    return {"scene": "demo's lit image", "seconds_without": runs["without"][0], "seconds_with": runs["with"][0],
            "mib_without": runs["without"][1], "mib_with": runs["with"][1]}


def report(rows, costs):
    out = ROOT / "bench" / "results" / "shadows.json"
    out.write_text(json.dumps({"cores": os.cpu_count(), "rows": rows, "costs": costs}, indent=1))
    fmt = lambda e: " / ".join(f"{e[m] * 100:+.2f}" for m in ("all", "interior", "edge")) + " %"
    print("| scene | RF | shadows renormalized | shadows not renormalized (`--shadow-factor 1`) | no shadows |")
    print("| --- | ---: | --- | --- | --- |")
    for r in rows:
        print(f"| {r['scene']} | {r['rf']:g} | {fmt(r['renormalized'])} | {fmt(r['not renormalized'])} | {fmt(r['no shadows'])} |")
    print()
    print("| scene | time without shadows (s) | with (s) | ratio | peak memory without (MiB) | with (MiB) | ratio |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for c in costs:
        print(f"| {c['scene']} | {c['seconds_without']:.2f} | {c['seconds_with']:.2f} | "
              f"{c['seconds_with'] / c['seconds_without']:.2f}× | {c['mib_without']:.0f} | {c['mib_with']:.0f} | "
              f"{c['mib_with'] / c['mib_without']:.2f}× |")


if __name__ == "__main__":
    main()
