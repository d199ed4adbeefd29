#!/usr/bin/env python3
"""Render benchmark: wall time, fragments per second and peak memory of the
demo scene at 120,000 hairs and at 1,800,000 (--density 15).

    python3 bench/render.py [--repeat N] [--threads N]

Prints a Markdown table for BENCHMARKS.md. Build first:
cargo build --release.
"""

import argparse
import json
import os
import platform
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
    a = ap.parse_args()
    binaries = a.pelt or [str(PELT)]
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for density in (1, 15):
            exr, stats = f"{d}/b.exr", f"{d}/b.json"
            args = ["render", a.scene, "-o", exr, "--stats", stats, "--density", str(density),
                    "--threads", str(a.threads), "--quiet"]
            runs = {b: [] for b in binaries}
            for _ in range(a.repeat):
                for b in binaries:
                    runs[b].append(run(args, b))
            s = json.load(open(stats))
            frags = s["dalpha"]["fragments"]
            for b in binaries:
                wall = min(r[0] for r in runs[b])
                peak = max(r[1] for r in runs[b])
                rows.append((b, s["hairs"], s["width"], s["height"], frags, wall, frags / wall, peak))
    which = "".join(f" --pelt {b}" for b in a.pelt) if a.pelt else ""
    print(f"Machine: {cpu_name()}, {os.cpu_count()} cores; threads {a.threads}; "
          f"best of {a.repeat} runs; command: python3 bench/render.py --repeat {a.repeat} --threads {a.threads}{which}")
    print()
    print("| build | hairs | image | visible fragments | wall time (s) | fragments/s | peak memory (MiB) |")
    print("| --- | ---: | :---: | ---: | ---: | ---: | ---: |")
    for b, hairs, w, h, frags, wall, fps, peak in rows:
        print(f"| {Path(b).name} | {hairs:,} | {w}x{h} | {frags:,} | {wall:.2f} | {fps / 1e6:.2f} M | {peak / 2**20:.0f} |")


if __name__ == "__main__":
    main()
