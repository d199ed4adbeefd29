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

USD files (`.usda`, `.usdc`, `.usdz`) are read with Pixar's usd-core
(`pip install usd-core`) under this same Python, unless `PELT_PYTHON`
names another.
"""

import os as _os
import sys as _sys

# The USD reader runs usd-core in a Python process: this one's interpreter,
# where the user installed usd-core beside pelt.
if _sys.executable:
    _os.environ.setdefault("PELT_PYTHON", _sys.executable)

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
