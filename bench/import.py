#!/usr/bin/env python3
"""Strand import speed: megabytes and strands per second for each format.

    python3 bench/import.py [--repeat N]

Reads the real TressFX files in ../shared/data/real (v3 and v4), and .hair,
OBJ-polyline and TressFX v2 text files written here from the bear's fur
(48,113 strands), with `pelt strands --json`, which times the read alone.
The best of N runs is kept. Build first: cargo build --release.
"""

import argparse
import json
import struct
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PELT = ROOT / "target" / "release" / "pelt"
REAL = ROOT.parent / "shared" / "data" / "real"


def read_tfx_v3(path):
    b = path.read_bytes()
    n, nv = struct.unpack_from("<II", b, 4)
    off = struct.unpack_from("<I", b, 144)[0]
    pts = struct.unpack_from(f"<{n * nv * 3}f", b, off)
    return [[pts[3 * (s * nv + k): 3 * (s * nv + k) + 3] for k in range(nv)] for s in range(n)]


def write_hair(strands, path):
    npts = sum(len(s) for s in strands)
    head = b"HAIR" + struct.pack("<IIIIff3f", len(strands), npts, 1 | 2 | 4, 0, 1.0, 0.0, 1.0, 1.0, 1.0)
    head += b"bench".ljust(88, b"\0")
    body = struct.pack(f"<{len(strands)}H", *[len(s) - 1 for s in strands])
    body += struct.pack(f"<{npts * 3}f", *[c for s in strands for p in s for c in p])
    body += struct.pack(f"<{npts}f", *[0.1] * npts)
    path.write_bytes(head + body)


def write_obj(strands, path):
    lines, k = ["# width 0.05"], 1
    for s in strands:
        lines += [f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}" for p in s]
        lines.append("l " + " ".join(str(k + i) for i in range(len(s))))
        k += len(s)
    path.write_text("\n".join(lines) + "\n")


def write_tfx_text(strands, path):
    lines = ["version 2.0", "scale 1.0", "rotation 0 0 0", "translation 0 0 0", f"numStrands {len(strands)}", "is sorted 1"]
    for i, s in enumerate(strands):
        lines.append(f"strand {i} numVerts {len(s)} texcoord 0.0 0.0")
        lines += [f"{p[0]:.6f} {p[1]:.6f} {p[2]:.6f}" for p in s]
    path.write_text("\n".join(lines) + "\n")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--pelt", default=str(PELT), help="the pelt binary to time (default: this checkout's release build)")
    ap.add_argument("--extra", nargs="*", default=[], metavar="FILE",
                    help="more strand files to time, e.g. the peers benchmark's OBJ (bench/peers/coverage.py --scenes-only)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        bear = read_tfx_v3(REAL / "tressfx3-amd/bear/bear.tfx")
        write_hair(bear, d / "bear.hair")
        write_obj(bear, d / "bear.obj")
        write_tfx_text(bear, d / "bear_v2.tfx")
        files = [
            REAL / "tressfx3-amd/bear/bear.tfx",
            REAL / "sintel-frostbitten/SintelHairOriginal-sintel_hair.16points.tfx",
            REAL / "tressfx4-ratboy/Ratboy_mohawk.tfx",
            d / "bear.hair",
            d / "bear_v2.tfx",
            d / "bear.obj",
        ] + [Path(f) for f in a.extra]
        extra = " --extra " + " ".join(a.extra) if a.extra else ""
        print(f"Command: python3 bench/import.py --repeat {a.repeat}{extra}; best of {a.repeat} reads each.")
        print()
        print("| file | format | size (MB) | strands | read (ms) | MB/s | strands/s |")
        print("| --- | --- | ---: | ---: | ---: | ---: | ---: |")
        for f in files:
            runs = []
            for _ in range(a.repeat):
                out = subprocess.run([a.pelt, "strands", "--json", str(f)], check=True, capture_output=True, text=True)
                runs.append(json.loads(out.stdout))
            best = min(runs, key=lambda r: r["seconds"])
            name = f.name if f.parent != d else f"{f.name} (written from bear.tfx)"
            print(f"| {name} | {best['format']} | {best['bytes'] / 1e6:.2f} | {best['strands']:,} | "
                  f"{best['seconds'] * 1e3:.1f} | {best['megabytes_per_second']:.0f} | {best['strands_per_second'] / 1e6:.1f} M |")


if __name__ == "__main__":
    main()
