#!/usr/bin/env python3
"""pelt.distributed against a local render, side by side in one run (this
machine's speed drifts, so only same-run ratios mean much).

    target/py-venv/bin/python bench/dask_cluster.py [--scene scenes/paper.toml] [--density 4] [--repeat 3]

Needs the test environment (scripts/test builds it: pelt, dask.distributed).
Rows, each the median of --repeat wall times of `render` returning layers
to the caller:
1. local: pelt.render in this process, on every core;
2. 1 worker x all cores, whole frame as one task (`tiles=False`): the
   overhead of going through Dask (pickling the scene, reading its files on
   the worker, sending the layers back as EXR bytes);
3. 1 worker x all cores, split by tiles;
4. N workers x 1 core, split by tiles (N = cores): the speed-up of tiles
   over workers, where every worker grows and bins all hairs and composites
   only its own tiles;
5. N workers x 1 core, N frames farmed out (render_frames), per frame.
Every distributed result is checked byte for byte against the local one.
Writes bench/results/dask_cluster.json and prints a Markdown table.
"""

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import pelt
import pelt.distributed
from dask.distributed import Client, LocalCluster

ROOT = Path(__file__).resolve().parents[1]


def timed(f, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "paper.toml"))
    ap.add_argument("--density", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    cores = os.cpu_count() or 1
    scene = pelt.Scene.load(a.scene)
    opts = dict(density=a.density, renormalize=5, model="fragment")
    rows = []
    local_s, local = timed(lambda: pelt.render(scene, **opts), a.repeat)
    want = local.to_bytes()
    rows.append(("local pelt.render", cores, local_s))

    def check(layers):
        assert layers.to_bytes() == want, "distributed result differs from the local render"

    with LocalCluster(n_workers=1, threads_per_worker=cores, processes=True, dashboard_address=None,
                      silence_logs=40) as cluster, Client(cluster) as client:
        pelt.distributed.render(scene, client, tiles=False, **opts)  # warm the worker (imports)
        s, l = timed(lambda: pelt.distributed.render(scene, client, tiles=False, **opts), a.repeat)
        check(l)
        rows.append((f"1 worker x {cores} threads, whole frame", cores, s))
        s, l = timed(lambda: pelt.distributed.render(scene, client, **opts), a.repeat)
        check(l)
        rows.append((f"1 worker x {cores} threads, tiles", cores, s))
        one_worker_tiles = s
    with LocalCluster(n_workers=cores, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=40) as cluster, Client(cluster) as client:
        pelt.distributed.render(scene, client, **opts)
        s, l = timed(lambda: pelt.distributed.render(scene, client, **opts), a.repeat)
        check(l)
        rows.append((f"{cores} workers x 1 thread, tiles", cores, s))
        n_workers_tiles = s
        s, ls = timed(lambda: pelt.distributed.render_frames([scene] * cores, client, **opts), a.repeat)
        for l in ls:
            check(l)
        rows.append((f"{cores} workers x 1 thread, {cores} frames (per frame)", cores, s / cores))
    # One worker with one thread: the base of the speed-up from workers.
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=40) as cluster, Client(cluster) as client:
        pelt.distributed.render(scene, client, **opts)
        s, l = timed(lambda: pelt.distributed.render(scene, client, **opts), a.repeat)
        check(l)
        rows.append(("1 worker x 1 thread, tiles", 1, s))
        one_core = s

    print(f"scene {Path(a.scene).name} at density {a.density} (hairs {scene.hairs * a.density:.0f}), "
          f"RF 5 fragment, {cores} cores, median of {a.repeat}")
    print("| configuration | cores | seconds | against local |")
    print("|---|---:|---:|---:|")
    for name, c, s in rows:
        print(f"| {name} | {c} | {s:.2f} | {s / local_s:.2f}x |")
    print(f"speed-up of {cores} workers over 1 (1 thread each, tiles): {one_core / n_workers_tiles:.2f}x")
    out = ROOT / "bench" / "results" / "dask_cluster.json"
    out.write_text(json.dumps({
        "scene": a.scene, "density": a.density, "cores": cores, "repeat": a.repeat,
        "rows": [{"configuration": n, "cores": c, "seconds": s} for n, c, s in rows],
        "speedup_workers": one_core / n_workers_tiles,
        "one_worker_tiles_vs_whole": one_worker_tiles,
    }, indent=2) + "\n")


if __name__ == "__main__":
    main()
