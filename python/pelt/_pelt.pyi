"""Type stubs of pelt's compiled module (crates/pelt-py)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, "PathLike[str]"]

__version__: str

class Error(Exception):
    """Any error pelt reports."""

class InputError(Error):
    """Bad input, with its place: `file`, `line`, `column` (0 when unknown), `key`, `message`."""

    file: str
    line: int
    column: int
    key: str
    message: str

class LimitError(Error):
    """A render larger than the limits or the memory budget allow."""

class Strands:
    """Strand geometry: every point in `points` (P, 3), the points per strand in
    `counts`, optional per-point `widths` (P,) and linear `colors` (P, 3)."""

    def __init__(
        self,
        points: npt.ArrayLike,
        counts: npt.ArrayLike,
        widths: Optional[npt.ArrayLike] = None,
        colors: Optional[npt.ArrayLike] = None,
    ) -> None: ...
    @staticmethod
    def read(path: _Path, prim: Optional[str] = None, time: Optional[float] = None) -> "Strands":
        """Reads a strand file (.hair, .tfx, .obj, .usda, .usdc, .usdz); for USD,
        `prim` picks the curves at or under one prim and `time` the time code. Splines are evaluated and
        transforms applied: the result is world-space polylines."""
    @property
    def points(self) -> npt.NDArray[np.float32]:
        """Every point, (P, 3)."""
    @property
    def counts(self) -> npt.NDArray[np.int64]:
        """Points per strand, (S,)."""
    @property
    def widths(self) -> Optional[npt.NDArray[np.float32]]:
        """Width per point, (P,), or None."""
    @property
    def colors(self) -> Optional[npt.NDArray[np.float32]]:
        """Linear colour per point, (P, 3), or None."""
    @property
    def prims(self) -> List[Dict[str, Any]]:
        """For strands read from USD: one dict per BasisCurves prim (`prim`, `kind`,
        `curves`, `control_points`, `skipped`, `instances`)."""
    def __len__(self) -> int: ...
    @property
    def point_count(self) -> int: ...

class Scene:
    """A validated scene: TOML keys from a file or a dict, plus strands from arrays."""

    @staticmethod
    def load(path: _Path) -> "Scene": ...
    @staticmethod
    def from_dict(scene: Dict[str, Any], base: Optional[_Path] = None) -> "Scene": ...
    def add_strands(self, strands: Strands, **options: Any) -> "Scene":
        """Adds `strands`, styled by the keys of a `[[strands]]` entry (not `file`)."""
    @property
    def hairs(self) -> int: ...
    @property
    def particles(self) -> int: ...
    @property
    def resolution(self) -> Tuple[int, int]: ...
    @property
    def tile_count(self) -> int:
        """Tiles in the camera's grid: the units `render(tiles=...)` takes."""
    def tile_rects(self, tiles: List[int]) -> List[Tuple[int, int, int, int]]:
        """Pixel rectangles (x0, y0, x1, y1), ends exclusive, of the given tiles."""

class Layers:
    """Every layer of a render; arrays are float32 copies, (H, W[, 4])."""

    @property
    def beauty(self) -> "np.ndarray[Any, np.dtype[np.float32]]": ...
    @property
    def hair(self) -> "np.ndarray[Any, np.dtype[np.float32]]": ...
    @property
    def surface(self) -> "np.ndarray[Any, np.dtype[np.float32]]": ...
    @property
    def n(self) -> "np.ndarray[Any, np.dtype[np.float32]]": ...
    @property
    def dalpha(self) -> "np.ndarray[Any, np.dtype[np.float32]]": ...
    @property
    def z(self) -> "np.ndarray[Any, np.dtype[np.float32]]": ...
    @property
    def resolution(self) -> Tuple[int, int]: ...
    @property
    def renormalization_factor(self) -> float: ...
    def compose(self, rf: float, model: str = "paper") -> "Layers": ...
    def write(self, path: _Path) -> None: ...
    def paste(self, other: "Layers", rects: List[Tuple[int, int, int, int]]) -> None:
        """Copies every layer inside each rectangle from `other`, a render of the
        same scene and options: tile renders pasted together are the whole render."""
    def to_bytes(self) -> bytes:
        """The EXR file's bytes, as `write` writes them (pickles use them too)."""

def render(
    scene: Scene,
    renormalize: Optional[float] = None,
    model: Optional[str] = None,
    density: float = 1.0,
    hiding: Optional[str] = None,
    threads: Optional[int] = None,
    max_memory: Optional[float] = None,
    progress: Optional[Callable[[int, int], Any]] = None,
    tiles: Optional[List[int]] = None,
) -> Layers:
    """Renders `scene`; with `tiles`, composites only those tiles of
    `Scene.tile_count` (the others stay background), for `Layers.paste`."""
def read(path: _Path) -> Layers: ...
def compare(test: Layers, reference: Layers, blur: float = 2.0) -> Dict[str, Any]: ...
