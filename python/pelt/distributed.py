"""Renders spread over a Dask cluster (`dask.distributed`).

    from dask.distributed import Client
    import pelt, pelt.distributed

    client = Client("tcp://scheduler:8786")          # or Client() for a local cluster
    scene = pelt.Scene.load("/shared/shots/fur.toml")
    layers = pelt.distributed.render(scene, client, renormalize=15, model="fragment")
    layers.write("fur.exr")                          # the bytes of a single-process render

    frames = [pelt.Scene.load(f"/shared/shots/fur.{i:04d}.toml") for i in range(1, 101)]
    pelt.distributed.render_frames(frames, client, outputs=[f"out/fur.{i:04d}.exr" for i in range(1, 101)])

`render` splits one frame's tiles into tasks; each worker renders its tiles
(hairs are grown and binned on every worker, tiles composited only where
they are owned), and the client pastes each task's tiles into the frame.
Tiles are independent in pelt, so the result is exactly a single-process
render: the same EXR bytes. `render_frames` sends each frame to a worker
whole.

Workers need the `pelt` package and read access to the files a scene names,
at the same paths; scenes and layers travel as pickles (a scene as its TOML
text, its path and any numpy strands; layers as EXR bytes). A worker that
dies mid-task is replaced by Dask and its task runs again elsewhere; tasks
are deterministic, so the retried result is the same. Outputs are written by
the client, atomically, so a failed render leaves no partial file.
"""

from __future__ import annotations

import os
from typing import Any, Dict, List, Optional, Sequence, Union

from . import _pelt

__all__ = ["render", "render_frames", "tile_groups"]

_Path = Union[str, "os.PathLike[str]"]


def tile_groups(scene: "_pelt.Scene", groups: int) -> List[List[int]]:
    """Splits the scene's tiles into `groups` sets, dealt round-robin in
    raster order so that each set holds tiles from all over the frame (hair
    is rarely spread evenly, and this balances the work)."""
    n = scene.tile_count
    groups = max(1, min(int(groups), n))
    return [list(range(g, n, groups)) for g in range(groups)]


def _worker_threads() -> Optional[int]:
    """The worker's own thread count, so that a pelt task on a worker of
    N threads uses N cores and no more."""
    try:
        from dask.distributed import get_worker

        return get_worker().state.nthreads
    except Exception:  # not on a worker (a synchronous scheduler)
        return None


def _render_tiles(scene, tiles, options):
    opts = dict(options)
    if opts.get("threads") is None:
        opts["threads"] = _worker_threads()
    return _pelt.render(scene, tiles=tiles, **opts)


def _render_frame(scene, options):
    opts = dict(options)
    if opts.get("threads") is None:
        opts["threads"] = _worker_threads()
    return _pelt.render(scene, **opts)


def _options(renormalize, model, density, hiding, threads, max_memory) -> Dict[str, Any]:
    return {
        "renormalize": renormalize,
        "model": model,
        "density": density,
        "hiding": hiding,
        "threads": threads,
        "max_memory": max_memory,
    }


def render(
    scene: "_pelt.Scene",
    client,
    tiles: bool = True,
    renormalize: Optional[float] = None,
    model: Optional[str] = None,
    density: float = 1.0,
    hiding: Optional[str] = None,
    threads: Optional[int] = None,
    max_memory: Optional[float] = None,
    tasks: Optional[int] = None,
    retries: int = 2,
    output: Optional[_Path] = None,
) -> "_pelt.Layers":
    """Renders one frame on the cluster behind `client` and returns its layers.

    With `tiles=True` the frame's tiles are split into `tasks` tasks (default:
    one a worker; at most one a tile); with `tiles=False` the whole frame is
    one task. Each task grows and bins every hair and composites its own
    tiles, so more tasks than workers add work (and balance it better). `threads` is each task's thread count (default: the
    worker's). `retries` re-runs a task whose worker raised; a task whose
    worker died is rerun by Dask itself. With `output`, the layers are also
    written there (atomically, by the client)."""
    opts = _options(renormalize, model, density, hiding, threads, max_memory)
    if not tiles:
        layers = client.submit(_render_frame, scene, opts, pure=False, retries=retries).result()
    else:
        if tasks is None:
            # One task a worker: every task grows and bins all the hairs
            # before compositing its own tiles, so more tasks cost more.
            tasks = max(1, len(client.nthreads()))
        groups = tile_groups(scene, tasks)
        futures = [client.submit(_render_tiles, scene, g, opts, pure=False, retries=retries) for g in groups]
        parts = client.gather(futures)
        layers = parts[0]
        for g, part in zip(groups[1:], parts[1:]):
            layers.paste(part, scene.tile_rects(g))
    if output is not None:
        layers.write(output)
    return layers


def render_frames(
    scenes: Sequence["_pelt.Scene"],
    client,
    renormalize: Optional[float] = None,
    model: Optional[str] = None,
    density: float = 1.0,
    hiding: Optional[str] = None,
    threads: Optional[int] = None,
    max_memory: Optional[float] = None,
    retries: int = 2,
    outputs: Optional[Sequence[_Path]] = None,
) -> List["_pelt.Layers"]:
    """Renders a sequence of scenes, one task a frame, and returns their
    layers in order; with `outputs` (one path a scene), each is also written
    there, atomically, as it arrives."""
    if outputs is not None and len(outputs) != len(scenes):
        raise ValueError(f"{len(scenes)} scenes but {len(outputs)} outputs")
    opts = _options(renormalize, model, density, hiding, threads, max_memory)
    futures = [client.submit(_render_frame, s, opts, pure=False, retries=retries) for s in scenes]
    if outputs is None:
        return client.gather(futures)
    from dask.distributed import as_completed

    index = {f.key: i for i, f in enumerate(futures)}
    results: List[Any] = [None] * len(futures)
    for future in as_completed(futures):
        i = index[future.key]
        results[i] = future.result()
        results[i].write(outputs[i])
    return results
