"""pelt.distributed on a real Dask cluster of two worker processes: a
frame split by tiles merges into exactly the bytes of a single-process
render, frames farm out, scenes and layers pickle, and a worker killed in
mid-render is replaced and its task rerun, with the same bytes and no
partial file."""

import os
import pickle
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import pelt
import pelt.distributed

distributed = pytest.importorskip("dask.distributed")

ROOT = Path(__file__).resolve().parents[2]
SPHERE = ROOT / "scenes" / "sphere.toml"
PAPER = ROOT / "scenes" / "paper.toml"


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_scenes_strands_and_layers_pickle():
    scene = pelt.Scene.load(SPHERE)
    strands = pelt.Strands(np.array([[0.0, 0.0, 0.5], [0.1, 0.1, 0.9]]), [2])
    scene.add_strands(strands, width=0.002, root_color=[0.9, 0.1, 0.1])
    again = pickle.loads(pickle.dumps(scene))
    assert again.hairs == scene.hairs == 60_001
    a, b = pelt.render(scene, threads=1), pelt.render(again, threads=1)
    assert a.to_bytes() == b.to_bytes()
    back = pickle.loads(pickle.dumps(a))
    assert back.to_bytes() == a.to_bytes()
    np.testing.assert_array_equal(back.beauty, a.beauty)


def test_tiles_pasted_together_are_the_whole_render():
    scene = pelt.Scene.load(SPHERE)
    whole = pelt.render(scene, renormalize=8, model="fragment")
    groups = pelt.distributed.tile_groups(scene, 3)
    assert sorted(t for g in groups for t in g) == list(range(scene.tile_count))
    parts = [pelt.render(scene, renormalize=8, model="fragment", tiles=g) for g in groups]
    assert parts[0].to_bytes() != whole.to_bytes()
    merged = parts[0]
    for g, p in zip(groups[1:], parts[1:]):
        merged.paste(p, scene.tile_rects(g))
    assert merged.to_bytes() == whole.to_bytes()
    with pytest.raises(ValueError, match="tile"):
        pelt.render(scene, tiles=[scene.tile_count])


def test_a_frame_split_over_the_cluster_has_the_bytes_of_a_local_render(client, tmp_path):
    scene = pelt.Scene.load(SPHERE)
    local = pelt.render(scene, renormalize=10, model="fragment")
    out = tmp_path / "dist.exr"
    layers = pelt.distributed.render(scene, client, renormalize=10, model="fragment", output=out)
    assert layers.to_bytes() == local.to_bytes()
    local.write(tmp_path / "local.exr")
    assert out.read_bytes() == (tmp_path / "local.exr").read_bytes()
    whole = pelt.distributed.render(scene, client, tiles=False, renormalize=10, model="fragment")
    assert whole.to_bytes() == local.to_bytes()


def test_frames_farm_out_in_order(client, tmp_path):
    scenes = [pelt.Scene.load(SPHERE), pelt.Scene.load(PAPER)]
    outs = [tmp_path / "a.exr", tmp_path / "b.exr"]
    got = pelt.distributed.render_frames(scenes, client, outputs=outs)
    for s, g, o in zip(scenes, got, outs):
        want = pelt.render(s).to_bytes()
        assert g.to_bytes() == want
        assert o.read_bytes() == want
    with pytest.raises(ValueError, match="2 scenes but 1 outputs"):
        pelt.distributed.render_frames(scenes, client, outputs=outs[:1])


def test_a_worker_killed_mid_render_is_replaced_and_the_bytes_are_the_same(client, tmp_path):
    # The paper's scene at density 3 takes a few seconds a task on one core.
    scene = pelt.Scene.load(PAPER)
    want = pelt.render(scene, density=3, renormalize=5, model="fragment").to_bytes()
    out = tmp_path / "killed.exr"
    result = {}

    def run():
        try:
            result["layers"] = pelt.distributed.render(
                scene, client, density=3, renormalize=5, model="fragment", tasks=4, output=out
            )
        except BaseException as e:  # reported below
            result["error"] = e

    t = threading.Thread(target=run)
    t.start()
    # Wait for a worker to start on a task, then kill its process outright.
    victim = None
    deadline = time.time() + 60
    while victim is None and time.time() < deadline:
        busy = [w for w, tasks in client.processing().items() if tasks]
        if busy:
            victim = busy[0]
        time.sleep(0.05)
    assert victim is not None, "no task started"
    time.sleep(0.5)
    pids = client.run(os.getpid)
    os.kill(pids[victim], signal.SIGKILL)
    assert not out.exists(), "written before every tile was rendered"
    t.join(timeout=300)
    assert not t.is_alive()
    assert "error" not in result, result.get("error")
    assert result["layers"].to_bytes() == want
    assert out.read_bytes() == want
    assert sorted(p.name for p in tmp_path.iterdir()) == ["killed.exr"]
    # The killed worker was replaced: two workers again.
    client.wait_for_workers(2, timeout=60)
    assert victim not in client.run(os.getpid)
