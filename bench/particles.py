#!/usr/bin/env python3
"""Particle speed, side by side with hair in one run (this machine's speed
drifts, so only same-run ratios mean much).

    python3 bench/particles.py [--particles 400000] [--threads 2] [--repeat 3]

1. Fragment rate: visible fragments per second of a still particle cloud
   against a groom of hair (the furry sphere of scenes/sphere.toml), each
   rendered alone at 512x512. Times are the render's own (`timing.seconds`
   of --stats: setup to composited layers, without writing files), and the
   whole process's wall time beside them.
2. Streak length: the same cloud moving so that each particle travels
   0, 2, 4, 8, 16 and 32 pixels while the shutter is open. The work should
   grow in proportion to the pixels the streaks cross, not faster.

Writes bench/results/particles.json and prints a Markdown table. Build
first: cargo build --release.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PELT = ROOT / "target" / "release" / "pelt"

# Orthographic, 512 px over 4 units: 128 px a unit.
CAMERA = """
[camera]
projection = "orthographic"
position = [0.0, 0.0, 10.0]
look_at = [0.0, 0.0, 0.0]
width = 4.0
resolution = [512, 512]
shutter = [0.0, 1.0]

[ambient]
intensity = 0.3

[[distant_light]]
direction = [-0.3, -0.5, -1.0]
intensity = 1.0
shadows = false
"""

HAIR = """
[[sphere]]
name = "ball"
center = [0.0, 0.0, -3.0]
radius = 1.2

[[groom]]
surface = "ball"
count = {count}
length = 0.3
root_width = 0.002
tip_width = 0.001
root_color = [0.6, 0.5, 0.4]
"""

CLOUD = """
[[particles]]
emitter = "box"
min = [-2.0, -2.0, -1.0]
max = [2.0, 2.0, 1.0]
count = {count}
seed = 1
radius = {radius}
radius_distribution = "lognormal"
radius_spread = 0.3
velocity = [{vx}, {vy}, 0.0]
"""


def render(scene, d, threads):
    stats = d / "s.json"
    start = time.perf_counter()
    subprocess.run([str(PELT), "render", scene, "-o", d / "o.exr", "--stats", stats, "--threads", str(threads), "-q"],
                   check=True)
    wall = time.perf_counter() - start
    s = json.load(open(stats))
    frags = s["dalpha"]["fragments"] + (s.get("particle_dalpha") or {}).get("fragments", 0)
    # The render itself (setup to composited layers), without writing files.
    return s["timing"]["seconds"], frags, wall


def best(scene, d, threads, repeat):
    runs = [render(scene, d, threads) for _ in range(repeat)]
    return min(r[0] for r in runs), runs[0][1], min(r[2] for r in runs)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--particles", type=int, default=1_000_000)
    ap.add_argument("--hairs", type=int, default=60_000)
    ap.add_argument("--radius", type=float, default=0.003, help="world units; 128 px a unit")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)

        def scene(name, text):
            p = d / f"{name}.toml"
            p.write_text(CAMERA + text)
            return p

        hair = scene("hair", HAIR.format(count=a.hairs))
        for name, path, length in [("hair", hair, None)] + [
            (f"particles, {px} px streaks", scene(f"p{px}", CLOUD.format(count=a.particles, radius=a.radius,
                                                                          vx=0.8 * px / 128, vy=-0.6 * px / 128)), px)
            for px in (0, 2, 4, 8, 16, 32)
        ]:
            t, frags, wall = best(path, d, a.threads, a.repeat)
            rows.append({"what": name, "streak_px": length, "seconds": t, "wall_seconds": wall, "fragments": frags,
                         "fragments_per_second": frags / t})
            print(f"{name:26} {t:7.2f} s {frags:10d} fragments {frags / t / 1e6:6.2f} M/s", file=sys.stderr, flush=True)
    out = ROOT / "bench" / "results" / "particles.json"
    out.write_text(json.dumps({"machine": os.uname().nodename, "cores": os.cpu_count(), "threads": a.threads,
                               "particles": a.particles, "hairs": a.hairs, "radius_px": a.radius * 128,
                               "rows": rows}, indent=1))
    hair_rate = rows[0]["fragments_per_second"]
    print("| what | render (s) | wall (s) | visible fragments | M fragments/s | rate against hair | render time per particle (µs) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        per = "" if r["streak_px"] is None else f"{1e6 * r['seconds'] / a.particles:.2f}"
        print(f"| {r['what']} | {r['seconds']:.2f} | {r['wall_seconds']:.2f} | {r['fragments']} | {r['fragments_per_second'] / 1e6:.2f} | "
              f"{r['fragments_per_second'] / hair_rate:.2f}x | {per} |")
    print(f"wrote {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
