#!/usr/bin/env python3
"""Hostile inputs: exit code, time and peak memory for each, for one or two
pelt binaries side by side.

    python3 bench/hostile.py [--old OLD_PELT] [--new NEW_PELT] [--timeout 30]
                             [--memory-gib 8] [--markdown] [--only NAME]

The USD cases need usd-core: set PELT_PYTHON (e.g. target/py-venv/bin/python).

Each case is a scene, strand file or command built to make the work or the
memory run away, or to be read wrongly (issue 10). Every run gets a wall
clock limit (--timeout; "timeout" in the table) and an address-space limit
(--memory-gib), so that a run away case cannot take the machine down: under
the limit an allocation failure shows as SIGABRT (exit 134), as it does on
a machine without swap.

Build first: cargo build --release. Without --old only NEW runs.
"""

import argparse
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CAMERA = """
[camera]
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, -1.0]
fov = 60.0
resolution = [256, 256]

[ambient]
intensity = 1.0
"""

BALL = """
[camera]
position = [0.0, 0.0, 4.0]
look_at = [0.0, 0.0, 0.0]
resolution = [RES]

[ambient]
intensity = 1.0

[[sphere]]
name = "ball"
center = [0.0, 0.0, 0.0]
radius = 0.7
EXTRA_SPHERE

[[groom]]
surface = "ball"
count = COUNT
length = 0.3
root_width = 0.0004
root_color = [0.5, 0.4, 0.3]
EXTRA_GROOM

[render]
EXTRA_RENDER
"""


def ball(res="128, 128", count=2000, sphere="", groom="", render=""):
    return (BALL.replace("RES", res).replace("COUNT", str(count)).replace("EXTRA_SPHERE", sphere)
            .replace("EXTRA_GROOM", groom).replace("EXTRA_RENDER", render))


def strands_scene(file, extra="", camera=CAMERA):
    return camera + f'\n[[strands]]\nfile = "{file}"\nwidth = 0.001\nroot_color = [0.5, 0.4, 0.3]\n{extra}\n'


def obj(lines):
    return "\n".join(lines) + "\n"


def cases(d: Path):
    """(name, argv builder(pelt) -> argv, what it shows)."""
    def w(name, text):
        (d / name).write_text(text)
        return d / name

    out = str(d / "out.exr")
    render = lambda scene, *more: lambda: ["render", str(scene), "-o", out, "-q", *more]
    c = []
    # 1. near the camera plane
    c.append(("hair to depth 1.5e-6", render(w("near.toml", strands_scene(w("near.obj", obj(
        ["v 0.3 0 -1", "v 1000 0 -1.5e-6", "l 1 2"])))))))
    c.append(("vertex at depth 2e-6", render(w("near2.toml", strands_scene(w("near2.obj", obj(
        ["v 0.01 0.01 -2e-6", "v 0.05 0.02 -1", "v 0.1 0.05 -2", "l 1 2 3"])))))))
    # 2. behind the camera: the root behind, the tip in front
    c.append(("root behind the camera", lambda: ["render", str(w("behind.toml", strands_scene(w("behind.obj", obj(
        ["v 0.05 0 1", "v 0.05 0 -1", "v 0.05 0.2 -2", "l 1 2 3"]))))), "-o", out, "--stats", str(d / "behind.json"), "-q"]))
    # 3. values that abort
    c.append(("resolution 16384²", render(w("res.toml", ball(res="16384, 16384")))))
    c.append(("segments = 1e8", render(w("seg.toml", ball(groom="segments = 100000000")))))
    c.append(("tessellation = 1e5", render(w("tess.toml", ball(sphere="tessellation = 100000")))))
    c.append(("follow_hairs = 4294967294", render(w("follow.toml", strands_scene(w("f.obj", obj(
        ["v 0 0 -1", "v 0 0.1 -1", "l 1 2"])), "follow_hairs = 4294967294")))))
    c.append(("tile_size = 1 at 512²", render(w("tile.toml", ball(res="512, 512", render="tile_size = 1")))))
    c.append(("OBJ l line of 10M indices", lambda: render(w("long.toml", strands_scene(long_obj(d))))()))
    # 4. run away
    c.append(("count = 4294967295", render(w("count.toml", ball(count=4294967295)))))
    c.append(("--density 1e9", render(w("dens.toml", ball()), "--density", "1e9")))
    c.append(("max_segment_length = 1e-300", render(w("msl.toml", ball(render="max_segment_length = 1e-300")))))
    c.append(("exact hiding, 200k hairs in 16 pixels", render(w("exact.toml", ball(
        res="4, 4", count=200000, render='hiding = "exact"')))))
    c.append(("root_width = 1e30", render(w("wide.toml", ball().replace("root_width = 0.0004", "root_width = 1e30")))))
    c.append(("width_scale = 1e308", render(w("ws.toml", strands_scene(w("ws.obj", obj(
        ["# width 0.01", "v 0 0 -1", "v 0 0.1 -1", "l 1 2"])), "width_scale = 1e308").replace("width = 0.001\n", "")))))
    # 5. special files
    fifo = d / "fifo.obj"
    os.mkfifo(fifo)
    c.append(("FIFO as strand file", render(w("fifo.toml", strands_scene(fifo)))))
    c.append(("FIFO as scene", lambda: ["render", str(d / "fifo.obj"), "-o", out, "-q"]))
    c.append(("/dev/zero as mesh", render(w("zero.toml", CAMERA + '[[mesh]]\nname = "m"\nfile = "/dev/zero"\n'))))
    side = w("side.obj", obj(["v 0 0 -1", "v 0 0.1 -1", "l 1 2"]))
    (d / "side.obj.widths").mkdir()
    c.append((".obj.widths is a folder", render(w("side.toml", strands_scene(side).replace("width = 0.001\n", "")))))
    # 6. header attributes
    c.append(("header background NaN", lambda: bad_header(d, "background=NaN,0e0,0e0,1e0") + ["--factor", "2", "-o", str(d / "r.exr"), "--quiet"]))
    c.append(("header RF -5 (compare)", lambda: ["compare", str(bad_header(d, "rf")[1]), str(good_render(d))]))
    # 7. outputs
    c.append(("--png is a folder", lambda: ["render", str(w("png.toml", ball())), "-o", out, "--png", str(d), "-q"]))
    c.append(("-o x.png", lambda: ["render", str(w("xpng.toml", ball())), "-o", str(d / "x.png"), "-q"]))
    # 9. garbage
    c.append(("resolution [256, 256, 99]", render(w("res3.toml", ball(res="256, 256, 99")))))
    c.append(("width 1.7e308", render(w("w308.toml", strands_scene(w("w.obj", obj(["v 0 0 -1", "v 0 0.1 -1", "l 1 2"])))
                                           .replace("width = 0.001", "width = 1.7e308")))))
    c.append(("compare --blur 1e6", lambda: ["compare", str(good_render(d)), str(good_render(d)), "--blur", "1e6", "-q"]))
    # 11. particles: counts, sizes and motions that would run away, and point files that lie
    def cloud(extra):
        return (CAMERA.replace("[ambient]", "shutter = [0.0, 1.0]\n\n[ambient]")
                + '\n[[particles]]\nemitter = "box"\nmin = [-1.0, -1.0, -3.0]\nmax = [1.0, 1.0, -2.0]\n' + extra + "\n")
    c.append(("particles count = 5e9", render(w("pcount.toml", cloud("count = 5000000000\nradius = 0.01")))))
    c.append(("particles radius 1e6 at the eye", render(w("pbig.toml", cloud("count = 50\nradius = 1000000.0")))))
    c.append(("particles lognormal spread 3", render(w("pspread.toml", cloud(
        "count = 2000\nradius = 0.001\nradius_distribution = \"lognormal\"\nradius_spread = 3.0")))))
    c.append(("particles velocity 1e300", render(w("pfast.toml", cloud("count = 2000\nradius = 0.005\nvelocity = [1e300, 0.0, 0.0]")))))
    c.append(("particles velocity 1e6 (1e8 px streaks)", render(w("pstreak.toml", cloud("count = 2000\nradius = 0.005\nvelocity = [1e6, 3e5, 0.0]")))))
    ply = d / "liar.ply"
    ply.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
                    b"property float y\nproperty float z\nend_header\n" + bytes(24))
    c.append(("PLY claims 4e9 vertices in 100 bytes", render(w("pliar.toml", CAMERA + f'\n[[particles]]\nfile = "{ply}"\nradius = 0.01\n'))))
    ply2 = d / "liar2.ply"
    ply2.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 400000000\nproperty float x\n"
                     b"property float y\nproperty float z\nend_header\n" + bytes(24))
    c.append(("PLY claims 4e8 vertices in 100 bytes", render(w("pliar2.toml", CAMERA + f'\n[[particles]]\nfile = "{ply2}"\nradius = 0.01\n'))))
    c.append(("/dev/zero as point file", render(w("pzero.toml", CAMERA + '\n[[particles]]\nfile = "/dev/zero"\nradius = 0.01\n'))))
    # 12. USD (needs usd-core in PELT_PYTHON): files that lie or explode
    usd_curve = '#usda 1.0\ndef BasisCurves "c" {{\n  uniform token type = "linear"\n{}\n}}\n'
    c.append(("USD counts promise 1e9 points", render(w("ucount.toml", strands_scene(w("count.usda", usd_curve.format(
        "  int[] curveVertexCounts = [1000000000]\n  point3f[] points = [(0,0,-1), (0,0.1,-1)]")))))))
    inst = ", ".join(f"({i % 500}, {i // 500}, -1000)" for i in range(200_000))
    c.append(("USD instancer: 2e5 copies of 1000 points", render(w("uinst.toml", strands_scene(w("inst.usda",
        '#usda 1.0\ndef PointInstancer "p" {\n  point3f[] positions = [' + inst + ']\n'
        '  int[] protoIndices = [' + ", ".join(["0"] * 200_000) + ']\n  rel prototypes = [</p/c>]\n'
        '  def BasisCurves "c" {\n    uniform token type = "linear"\n    int[] curveVertexCounts = [1000]\n'
        '    point3f[] points = [' + ", ".join(f"(0, 0, {k / 1000})" for k in range(1000)) + ']\n  }\n}\n'))))))
    (d / "crate.usdc").write_bytes(b"PXR-USDC" + bytes([0, 8, 0, 0, 0, 0, 0, 0]) + os.urandom(200))
    c.append(("USD crate file of random bytes", render(w("ucrate.toml", strands_scene(d / "crate.usdc")))))
    ufifo = d / "fifo.usda"
    os.mkfifo(ufifo)
    c.append(("FIFO as USD file", render(w("ufifo.toml", strands_scene(ufifo)))))
    return c


def long_obj(d: Path) -> Path:
    p = d / "long.obj"
    if not p.exists():
        with open(p, "w") as f:
            f.write("v 0 0 -1\nv 0 0.1 -1\n")
            f.write("l " + " ".join("1 2" for _ in range(5_000_000)) + "\n")
    return p


GOOD = {}


def good_render(d: Path) -> Path:
    """A small valid render, made once with the binary under test."""
    p = d / f"good-{GOOD['tag']}.exr"
    if not p.exists():
        scene = d / "good.toml"
        scene.write_text(ball())
        subprocess.run([GOOD["pelt"], "render", str(scene), "-o", str(p), "-q"], check=True)
    return p


def bad_header(d: Path, what: str):
    """A render whose `pelt` attribute says `what`: patched in place (the
    attribute is plain text in an uncompressed header)."""
    src = good_render(d).read_bytes()
    old = b"renormalization_factor=1e0"
    if what == "rf":
        new = b"renormalization_factor=-5"
    else:
        i = src.index(b"background=")
        j = src.index(b"\x00", i)
        field = src[i:j].split(b" ")[0]
        new_bg = what.encode()
        # Keep the attribute's length: pad the new value to the old one's.
        new_bg = b"background=" + new_bg[len(b"background="):] if new_bg.startswith(b"background=") else new_bg
        new_bg = new_bg[: len(field)].ljust(len(field), b" ")
        patched = src.replace(field, new_bg, 1)
        p = d / f"bad-bg-{GOOD['tag']}.exr"
        p.write_bytes(patched)
        return ["renormalize", str(p)]
    new = new.ljust(len(old), b" ")[: len(old)]
    p = d / f"bad-rf-{GOOD['tag']}.exr"
    p.write_bytes(src.replace(old, new, 1))
    return ["renormalize", p]


def peak_rss(pelt, argv, timeout, memory):
    """Runs under /usr/bin/time for the peak resident set, in MiB."""
    t = shutil.which("time") or "/usr/bin/time"
    tmp = tempfile.mktemp()
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        os.setsid()
    start = time.perf_counter()
    p = subprocess.Popen([t, "-f", "%M", "-o", tmp, pelt, *map(str, argv)], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, preexec_fn=limit, cwd=ROOT)
    try:
        _, err = p.communicate(timeout=timeout)
        code = p.returncode
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        _, err = p.communicate()
        code = "timeout"
    seconds = time.perf_counter() - start
    try:
        text = Path(tmp).read_text().strip().splitlines()
        rss = int(text[-1]) / 1024
        # time(1) reports a signal death as "Command terminated by signal N".
        for line in text:
            if "terminated by signal" in line:
                code = 128 + int(line.split()[-1])
    except (OSError, ValueError, IndexError):
        rss = float("nan")
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    # The error line (clap adds a usage hint after it).
    msg = [l for l in err.decode(errors="replace").strip().splitlines() if l.strip()]
    first = next((l for l in msg if "error" in l), msg[-1] if msg else "")
    return code, seconds, rss, first


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--old")
    ap.add_argument("--new", default=str(ROOT / "target" / "release" / "pelt"))
    ap.add_argument("--timeout", type=float, default=30)
    ap.add_argument("--memory-gib", type=float, default=8)
    ap.add_argument("--only", help="run only the cases whose name contains this")
    a = ap.parse_args()
    memory = int(a.memory_gib * (1 << 30))
    sides = [("before", a.old), ("after", a.new)] if a.old else [("after", a.new)]
    results = {}
    with tempfile.TemporaryDirectory() as t:
        d = Path(t)
        for tag, pelt in sides:
            GOOD.update(tag=tag, pelt=pelt)
            sub = d / tag
            sub.mkdir()
            for name, argv in cases(sub):
                if a.only and a.only not in name:
                    continue
                args = argv()
                code, seconds, rss, msg = peak_rss(pelt, args, a.timeout, memory)
                left = sorted(p.name for p in sub.iterdir() if p.name.startswith(("out", "x.png", "r.exr")) or p.suffix == ".tmp")
                stats = sub / "behind.json"
                if stats.exists():
                    import json
                    msg = f"{json.loads(stats.read_text())['dalpha']['fragments']} visible fragments"
                    stats.unlink()
                results.setdefault(name, {})[tag] = (code, seconds, rss, msg, left)
                print(f"{tag:6} {name:32} exit {code!s:7} {seconds:7.2f} s {rss:8.1f} MiB  {msg[:110]}", file=sys.stderr, flush=True)
                for p in sub.iterdir():
                    if p.name.startswith("out") or p.name in ("x.png", "r.exr") or p.name.startswith(".out"):
                        p.unlink()
    head = "| case | " + " | ".join(f"{t}: exit, time, peak" for t, _ in sides) + " | message after |"
    print(head)
    print("|" + " --- |" * (len(sides) + 2))
    for name, r in results.items():
        cells = []
        for t, _ in sides:
            code, seconds, rss, msg, left = r[t]
            failed = code != 0
            cells.append(f"{code}, {seconds:.2f} s, {rss:.0f} MiB" + (f", left {' '.join(left)}" if left and failed else ""))
        msg = r["after"][3].replace("|", "\\|")
        if "before" in r and "fragments" in r["before"][3]:
            msg = f"before {r['before'][3]}, after {msg}"
        msg = msg if len(msg) < 140 else msg[:137] + "…"
        print(f"| {name} | " + " | ".join(cells) + f" | {msg} |")


if __name__ == "__main__":
    main()
