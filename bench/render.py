#!/usr/bin/env python3
"""Render benchmark: wall time, fragments per second and peak memory of the
demo scene at 120,000 hairs and at 1,800,000 (--density 15).

    python3 bench/render.py [--repeat N] [--threads N] [--pelt BIN ...]
                            [--densities 1,15] [--factors 1] [--resolution WxH]
                            [--scene FILE] [--hiding depth,exact]

--densities multiplies the hair count (the brute force), --factors
renormalizes the density-1 render by each RF (time should not depend on
it), and --resolution renders the scene at another image size (written to
a temporary copy of the scene beside it, so that its relative paths hold).
--hiding renders every case in each of the given hiding modes (the
scene's own when not given).

Prints a Markdown table for BENCHMARKS.md. Build first:
cargo build --release.
"""

import argparse
import json
import os
import platform
import re
import resource
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PELT = ROOT / "target" / "release" / "pelt"


def run(args, pelt=PELT):
    """Runs pelt in a child process; returns (wall seconds, peak RSS bytes)."""
    start = time.perf_counter()
    # A fresh process per run, so ru_maxrss of the waited child is its own.
    pid = os.fork()
    if pid == 0:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.execv(str(pelt), [str(pelt)] + args)
    _, status, usage = os.wait4(pid, 0)
    wall = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"pelt {' '.join(args)} failed")
    return wall, usage.ru_maxrss * 1024


def cpu_name():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "paper.toml"))
    ap.add_argument("--pelt", action="append",
                    help="a pelt binary (repeat to compare builds side by side; runs alternate, so drift hits all alike)")
    ap.add_argument("--densities", default="1,15", help="hair count multipliers, comma separated")
    ap.add_argument("--factors", default="1", help="renormalization factors for the density-1 render, comma separated")
    ap.add_argument("--resolution", help="WxH: render at this image size instead of the scene's")
    ap.add_argument("--hiding", help="hiding modes to render each case in, comma separated (default: the scene's)")
    a = ap.parse_args()
    binaries = a.pelt or [str(PELT)]
    scene = Path(a.scene)
    resized = None
    if a.resolution:
        w, h = (int(v) for v in a.resolution.lower().split("x"))
        text, n = re.subn(r"(?m)^resolution\s*=\s*\[[^\]]*\]", f"resolution = [{w}, {h}]", scene.read_text())
        if n != 1:
            raise SystemExit(f"{scene}: no single `resolution = [..]` line to replace")
        resized = scene.with_name(f".bench-render-{os.getpid()}-{scene.name}")
        resized.write_text(text)
        scene = resized
    cases = [(float(k), 1.0) for k in a.densities.split(",")]
    cases += [(1.0, float(rf)) for rf in a.factors.split(",") if float(rf) != 1.0]
    rows = []
    try:
        run_cases(a, binaries, scene, cases, rows)
    finally:
        if resized:
            resized.unlink()
    which = "".join(f" --pelt {b}" for b in a.pelt) if a.pelt else ""
    more = "".join(f" --{k} {v}" for k, v in (("densities", a.densities), ("factors", a.factors),
                                              ("resolution", a.resolution), ("hiding", a.hiding),
                                              ("scene", a.scene if a.scene != str(ROOT / "scenes" / "paper.toml") else None))
                   if v and (k, v) not in (("densities", "1,15"), ("factors", "1")))
    print(f"Machine: {cpu_name()}, {os.cpu_count()} cores; threads {a.threads}; "
          f"best of {a.repeat} runs; command: python3 bench/render.py --repeat {a.repeat} --threads {a.threads}{which}{more}")
    print()
    print("| build | hiding | hairs | RF | image | visible fragments | wall time (s) | fragments/s | peak memory (MiB) |")
    print("| --- | --- | ---: | ---: | :---: | ---: | ---: | ---: | ---: |")
    for b, hiding, hairs, rf, w, h, frags, wall, fps, peak in rows:
        print(f"| {Path(b).name} | {hiding or 'scene'} | {hairs:,} | {rf:g} | {w}x{h} | {frags:,} | {wall:.2f} | "
              f"{fps / 1e6:.2f} M | {peak / 2**20:.0f} |")


def run_cases(a, binaries, scene, cases, rows):
    with tempfile.TemporaryDirectory() as d:
        for (density, rf), hiding in ((c, m) for c in cases for m in (a.hiding.split(",") if a.hiding else [None])):
            exr, stats = f"{d}/b.exr", f"{d}/b.json"
            args = ["render", str(scene), "-o", exr, "--stats", stats, "--density", f"{density:g}",
                    "--renormalize", f"{rf:g}", "--threads", str(a.threads), "--quiet"]
            args += ["--hiding", hiding] if hiding else []
            runs = {b: [] for b in binaries}
            for _ in range(a.repeat):
                for b in binaries:
                    runs[b].append(run(args, b))
            s = json.load(open(stats))
            frags = s["dalpha"]["fragments"]
            for b in binaries:
                wall = min(r[0] for r in runs[b])
                peak = max(r[1] for r in runs[b])
                rows.append((b, hiding, s["hairs"], rf, s["width"], s["height"], frags, wall, frags / wall, peak))


if __name__ == "__main__":
    main()
