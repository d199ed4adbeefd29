#!/usr/bin/env python3
"""The camera's tile phase of one or more pelt builds on the same scenes,
side by side: each build renders each scene in turn, `--repeat` rounds,
and the best tile-phase time (`--stats`: `timing.phases.tiles`, where the
hairs are grown, shaded, rasterized and composited) is reported with the
visible fragments per second it makes.

    python3 bench/tiles.py SCENE.toml... [--pelt BUILD]... [--repeat 3]

Builds alternate within each round, so that the machine's drift between
runs falls on every build alike. The tile phase leaves out loading the
scene and writing the EXR, which the wall time of bench/render.py keeps.
For the peers benchmark's dome without Mitsuba:

    target/py-venv/bin/python bench/peers/coverage.py --scenes-only /tmp/dome
    python3 bench/tiles.py /tmp/dome/depth-round.toml /tmp/dome/exact-round.toml
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from render import ROOT, cpu_name  # noqa: E402


def tiles(build, scene, out, threads=None):
    """(tile seconds, visible fragments) of one render, on `threads`
    threads (default: all)."""
    stats = out.with_suffix(".json")
    extra = ["--threads", str(threads)] if threads else []
    subprocess.run([build, "render", scene, "-o", out, "-q", "--stats", stats, *extra], check=True)
    s = json.loads(stats.read_text())
    frags = sum(m["fragments"] for m in (s["dalpha"], s["particle_dalpha"]) if m)
    return s["timing"]["phases"]["tiles"], frags


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--pelt", action="append", help="a pelt binary (repeatable; default target/release/pelt)")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    builds = a.pelt or [str(ROOT / "target" / "release" / "pelt")]
    best = {}
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "tiles.exr"
        for _ in range(a.repeat):
            for scene in a.scenes:
                for b in builds:
                    t, frags = tiles(b, scene, out)
                    key = (b, scene)
                    if key not in best or t < best[key][0]:
                        best[key] = (t, frags)
    print(f"Machine: {cpu_name()}, {os.cpu_count()} cores; best of {a.repeat} rounds; "
          f"command: python3 bench/tiles.py {' '.join(sys.argv[1:])}")
    print()
    print("| scene | build | visible fragments | tiles (s) | fragments/s |")
    print("| --- | --- | ---: | ---: | ---: |")
    for scene in a.scenes:
        for b in builds:
            t, frags = best[(b, scene)]
            print(f"| {Path(scene).name} | {Path(b).name} | {frags:,.0f} | {t:.2f} | {frags / t / 1e6:.2f} M |")


if __name__ == "__main__":
    main()
