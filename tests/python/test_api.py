"""pelt's Python API (crates/pelt-py, python/pelt): numpy in and out, the
same bytes as the CLI, located exceptions, progress, Ctrl-C and the GIL."""

import filecmp
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import pelt  # noqa: E402  (installed by scripts/test: pip install .)

ROOT = Path(__file__).resolve().parents[2]
PELT = Path(os.environ.get("PELT", ROOT / "target" / "release" / "pelt"))

# Orthographic, 80 px over 4 units: 20 px a unit, ambient light only.
ORTHO = {
    "camera": {
        "projection": "orthographic",
        "position": [0.0, 0.0, 10.0],
        "look_at": [0.0, 0.0, 0.0],
        "width": 4.0,
        "resolution": [80, 80],
    },
    "ambient": {"intensity": 1.0},
}


def test_numpy_strands_render_to_numpy_with_their_exact_coverage():
    # Two vertical ribbons, 0.4 px wide and 20 px long, apart: the hair
    # layer's alpha sums to their area, 2 · 0.4 · 20 px².
    points = np.array([[-0.51, -0.5, 0.0], [-0.51, 0.5, 0.0], [0.53, -0.5, 0.0], [0.53, 0.5, 0.0]])
    colors = np.array([[1.0, 0.0, 0.0]] * 2 + [[0.0, 0.0, 1.0]] * 2)
    strands = pelt.Strands(points, np.array([2, 2]), widths=np.full(4, 0.02), colors=colors)
    assert len(strands) == 2 and strands.point_count == 4
    scene = pelt.Scene.from_dict(ORTHO).add_strands(strands, diffuse=0.0, specular=0.0)
    assert scene.hairs == 2 and scene.resolution == (80, 80)
    layers = pelt.render(scene, threads=1)
    hair = layers.hair
    assert hair.shape == (80, 80, 4) and hair.dtype == np.float32
    assert abs(hair[..., 3].sum() - 2 * 0.4 * 20) < 1e-4
    # Ambient light times albedo, premultiplied: red on the left, blue on the right.
    left, right = hair[:, :40], hair[:, 40:]
    assert abs(left[..., 0].sum() - left[..., 3].sum()) < 1e-4 and left[..., 2].sum() == 0
    assert abs(right[..., 2].sum() - right[..., 3].sum()) < 1e-4 and right[..., 0].sum() == 0
    assert set(np.unique(layers.n)) == {0.0, 1.0}
    np.testing.assert_array_equal(layers.dalpha[layers.n == 0], 0)


def test_a_render_writes_the_same_bytes_as_the_cli(tmp_path):
    scene = ROOT / "scenes" / "sphere.toml"
    layers = pelt.render(pelt.Scene.load(scene), renormalize=10, model="fragment")
    layers.write(tmp_path / "py.exr")
    subprocess.run([str(PELT), "render", str(scene), "-o", str(tmp_path / "cli.exr"),
                    "--renormalize", "10", "--model", "fragment", "-q"], check=True)
    assert filecmp.cmp(tmp_path / "py.exr", tmp_path / "cli.exr", shallow=False)
    # Renormalizing again in numpy-land is `pelt renormalize`.
    subprocess.run([str(PELT), "renormalize", str(tmp_path / "cli.exr"), "--factor", "4", "--model", "paper",
                    "-o", str(tmp_path / "rf4.exr"), "-q"], check=True)
    again = pelt.read(tmp_path / "cli.exr").compose(4, "paper")
    np.testing.assert_array_equal(again.beauty, pelt.read(tmp_path / "rf4.exr").beauty)
    assert again.renormalization_factor == 4
    c = pelt.compare(layers, pelt.read(tmp_path / "cli.exr"))
    assert c["image"]["blurred"]["rmse"] == [0.0, 0.0, 0.0, 0.0]


def test_a_dict_scene_is_the_toml_scene():
    tomllib = pytest.importorskip("tomllib")
    path = ROOT / "scenes" / "orthographic.toml"
    with open(path, "rb") as f:
        d = tomllib.load(f)
    a = pelt.render(pelt.Scene.load(path))
    b = pelt.render(pelt.Scene.from_dict(d, base=path.parent))
    np.testing.assert_array_equal(a.beauty, b.beauty)
    np.testing.assert_array_equal(a.n, b.n)


def test_bad_input_raises_located_exceptions(tmp_path):
    bad = dict(ORTHO, camera=dict(ORTHO["camera"], resolution=[0, 80]))
    with pytest.raises(pelt.InputError) as e:
        pelt.Scene.from_dict(bad)
    assert e.value.key == "camera.resolution" and e.value.line > 0 and "out of range" in e.value.message
    (tmp_path / "s.toml").write_text('[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\nresolution = [8, 8]\n'
                                     '[[strands]]\nfile = "missing.hair"\nwidth = 0.01\n')
    with pytest.raises(pelt.InputError) as e:
        pelt.Scene.load(tmp_path / "s.toml")
    assert e.value.key == "strands[0].file" and e.value.line == 6 and "missing.hair" in str(e.value)
    with pytest.raises(pelt.InputError) as e:
        pelt.Scene.load(tmp_path / "nothing.toml")
    assert "nothing.toml" in str(e.value)
    scene = pelt.Scene.from_dict(ORTHO)
    pts = np.zeros((2, 3))
    pts[1, 1] = 1
    with pytest.raises(pelt.InputError) as e:
        scene.add_strands(pelt.Strands(pts, [2]), width=-1.0)
    assert e.value.key == "strands[0].width"
    with pytest.raises(ValueError):
        pelt.Strands(pts, [3])  # counts disagree with the points
    with pytest.raises(ValueError):
        pelt.Strands(np.zeros((2, 2)), [2])  # not (P, 3)
    with pytest.raises(ValueError):
        pelt.Strands([[0, 0, 0], [np.nan, 0, 0]], [2])
    with pytest.raises(ValueError):
        pelt.render(scene, model="nonsense")
    with pytest.raises(ValueError):
        pelt.render(scene, density=-1)
    with pytest.raises(pelt.LimitError):
        pelt.render(pelt.Scene.load(ROOT / "scenes" / "sphere.toml"), max_memory=0.001)
    assert issubclass(pelt.InputError, pelt.Error) and issubclass(pelt.LimitError, pelt.Error)


def test_progress_is_reported_and_an_exception_in_it_stops_the_render():
    scene = pelt.Scene.load(ROOT / "scenes" / "sphere.toml")
    seen = []
    pelt.render(scene, progress=lambda done, total: seen.append((done, total)))
    assert seen and all(0 < d <= t for d, t in seen)
    assert all(a[0] <= b[0] for a, b in zip(seen, seen[1:]))

    def stop(done, total):
        raise RuntimeError("enough")

    with pytest.raises(RuntimeError, match="enough"):
        pelt.render(scene, density=4, progress=stop)


def test_the_gil_is_released_while_rendering():
    scene = pelt.Scene.load(ROOT / "scenes" / "sphere.toml")
    ticks = []
    done = threading.Event()
    worker = threading.Thread(target=lambda: (pelt.render(scene, density=2), done.set()))
    start = time.perf_counter()
    worker.start()
    while not done.is_set():
        ticks.append(time.perf_counter() - start)
        time.sleep(0.01)
    worker.join()
    # Python ran all along: many ticks, none waiting for the render.
    assert len(ticks) > 20
    assert max(b - a for a, b in zip(ticks, ticks[1:])) < 0.5


def test_ctrl_c_interrupts_a_render():
    # A shell's background jobs (CI launched from one, say) inherit SIGINT
    # ignored, and Python then leaves it so: give the child the handler an
    # interactive Python has.
    code = textwrap.dedent(f"""
        import pelt, signal, sys
        signal.signal(signal.SIGINT, signal.default_int_handler)
        scene = pelt.Scene.load({str(ROOT / "scenes" / "sphere.toml")!r})
        print("ready", flush=True)
        try:
            pelt.render(scene, density=60)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(3)
        print("finished", flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(1.5)
    start = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 3 and "interrupted" in out, out
    assert time.perf_counter() - start < 20
