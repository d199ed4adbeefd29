#!/usr/bin/env python3
"""Tables and plots from bench/results/fidelity.json (see bench/fidelity.py).

    python3 bench/fidelity_report.py     # needs matplotlib

Writes docs/images/fidelity_error.png and docs/images/fidelity_time.png and
prints the Markdown tables for BENCHMARKS.md.
"""

import json
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
data = json.load(open(ROOT / "bench" / "results" / "fidelity.json"))
rows = data["results"]
scenes = list(dict.fromkeys(r["scene"] for r in rows))
methods = ["paper", "repeat", "fragment", "pooled", "widen"]
colors = {"paper": "C0", "repeat": "C1", "fragment": "C2", "pooled": "C4", "widen": "C3"}

# Error against RF: |relative mean luminance error|, whole image, σ = 2 px.
fig, axes = plt.subplots(1, len(scenes), figsize=(5 * len(scenes), 4), sharey=True)
for ax, scene in zip(axes if len(scenes) > 1 else [axes], scenes):
    for m in methods:
        pts = [(r["rf"], abs(r["sigma2"]["blurred"]["all"]) * 100) for r in rows
               if r["scene"] == scene and r["method"] == m and r["hiding"] == "depth"]
        if pts:
            ax.plot(*zip(*pts), "o-", color=colors[m], label=m)
    pts = [(r["rf"], abs(r["sigma2"]["blurred"]["all"]) * 100) for r in rows
           if r["scene"] == scene and r["method"] == "paper" and r["hiding"] == "unordered"]
    if pts:
        ax.plot(*zip(*pts), "s--", color="C0", alpha=0.6, label="paper, unordered hiding")
    ax.set_xscale("log")
    ax.set_yscale("log")
    rfs = sorted({r["rf"] for r in rows})
    ax.set_xticks(rfs, [f"{x:g}" for x in rfs])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_title(f"{scene} (paper and repeat overlap)")
    ax.set_xlabel("RenormalizationFactor RF")
    ax.axhline(2, color="grey", lw=0.8, ls=":")
    ax.grid(alpha=0.3)
axes[0].set_ylabel("|relative error of mean luminance| (%), blur σ = 2 px")
axes[0].legend(fontsize=8)
fig.suptitle("Stand-ins against brute force (--density RF)")
fig.tight_layout()
fig.savefig(ROOT / "docs" / "images" / "fidelity_error.png", dpi=90)

# Time against hair count: brute force against the stand-ins.
fig, ax = plt.subplots(figsize=(6, 4))
for scene, marker in zip(scenes, "osdv"):
    ref = sorted({(r["reference_hairs"], r["reference_seconds"]) for r in rows if r["scene"] == scene and r["hiding"] == "depth"})
    ax.plot(*zip(*ref), marker + "-", color="k", label=f"{scene}: brute force")
    st = sorted({(r["reference_hairs"], r["seconds"]) for r in rows if r["scene"] == scene and r["hiding"] == "depth" and r["method"] == "paper"})
    ax.plot(*zip(*st), marker + "--", color="C0", label=f"{scene}: renormalized (paper)")
ax.set_xscale("log")
ax.set_yscale("log")
ax.set_xlabel("hairs represented (n·RF)")
ax.set_ylabel("wall time (s), 2 cores")
ax.grid(alpha=0.3)
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(ROOT / "docs" / "images" / "fidelity_time.png", dpi=90)

print(f"Machine: {data['cores']} cores. Errors of the final image against brute force, blur σ = 2 px "
      "and without blur (RMSE sharp): relative error of mean luminance (blur keeps the whole-image mean); RMSE over R, G, B; SSIM of luminance.")
for scene in scenes:
    print()
    print(f"### {scene}")
    print()
    print("| hiding | RF | method | all | interior | edge | RMSE sharp | RMSE σ2 | SSIM | time (s) | brute force (s) | speed-up |")
    print("| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        if r["scene"] != scene:
            continue
        b, s = r["sigma2"]["blurred"], r["sigma2"]["sharp"]
        print(f"| {r['hiding']} | {r['rf']:.0f} | {r['method']} | {100 * b['all']:+.2f}% | {100 * b['interior']:+.2f}% | "
              f"{100 * b['edge']:+.2f}% | {s['rmse_rgb']:.4f} | {b['rmse_rgb']:.4f} | {r['sigma2']['ssim']:.3f} | "
              f"{r['seconds']:.2f} | {r['reference_seconds']:.2f} | {r['reference_seconds'] / r['seconds']:.1f}x |")
