"""pelt: renormalized rendering of unresolved objects (hair, fur, particles).

    import pelt
    scene = pelt.Scene.load("scenes/paper.toml")
    layers = pelt.render(scene, renormalize=15, model="fragment")
    rgba = layers.beauty            # (H, W, 4) float32, premultiplied linear
    rf5 = layers.compose(5)         # renormalize again without rendering
    layers.write("fur.exr")         # the same bytes as `pelt render`

Scenes take the keys of pelt's TOML scene format (docs/scene-format.md),
from a file (`Scene.load`) or a dict (`Scene.from_dict`). Strands can be
given as numpy arrays (`Strands`, `Scene.add_strands`). Errors in the input
raise `InputError`, whose `file`, `line`, `column` and `key` say where.
"""

from ._pelt import (  # noqa: F401
    Error,
    InputError,
    Layers,
    LimitError,
    Scene,
    Strands,
    __version__,
    compare,
    read,
    render,
)

__all__ = [
    "Error",
    "InputError",
    "Layers",
    "LimitError",
    "Scene",
    "Strands",
    "compare",
    "read",
    "render",
    "__version__",
]
