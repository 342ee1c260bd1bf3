"""Type stubs of voxdag._voxdag, the C++ extension behind `import voxdag`."""

from __future__ import annotations

import os
from typing import Callable, Iterator, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, os.PathLike[str]]
_Progress = Optional[Callable[[str, int, int], Optional[bool]]]
_Coords = npt.ArrayLike  # (N, 3) integers; int32 / int64 C-contiguous are read in place

class VoxelIterator(Iterator[Tuple[npt.NDArray[np.int32], npt.NDArray[np.uint8]]]):
    """(coords, colors) pieces of a scene in Morton order: (n, 3) int32 and (n, 3) uint8."""
    def __iter__(self) -> VoxelIterator: ...
    def __next__(self) -> Tuple[npt.NDArray[np.int32], npt.NDArray[np.uint8]]: ...
    def __len__(self) -> int:
        """Voxels still to come."""

class Scene:
    """An opened .vdag scene. Immutable; queries are thread-safe and release the GIL."""
    @property
    def resolution(self) -> int:
        """Grid size per axis (2**levels)."""
    @property
    def levels(self) -> int:
        """Tree levels L."""
    @property
    def voxel_count(self) -> int:
        """Number of set voxels."""
    @property
    def color_count(self) -> int:
        """Color slots: voxels, plus every node with mips."""
    @property
    def mips(self) -> bool:
        """True when every node has a color."""
    @property
    def index(self) -> str:
        """"counts" or "prefix"."""
    @property
    def codec(self) -> str:
        """Color codec name."""
    @property
    def info(self) -> dict:
        """The object `voxdag info --json` prints."""
    @property
    def metadata(self) -> dict:
        """The file's META object."""
    def __len__(self) -> int: ...
    def colors(self, xyz: _Coords, level: Optional[int] = None
               ) -> Tuple[npt.NDArray[np.uint8], npt.NDArray[np.bool_]]:
        """(N, 3) uint8 colors and (N,) bool occupancy of N cells; empty or out-of-grid cells
        (negative, >= 2**level) are unoccupied with color 0. level: None for voxels, smaller for
        node cells (needs mips)."""
    def contains(self, xyz: _Coords, level: Optional[int] = None) -> npt.NDArray[np.bool_]:
        """(N,) bool occupancy; nothing decoded."""
    def voxels(self, chunk: int = 65536) -> VoxelIterator:
        """Every voxel in Morton order, in pieces of `chunk` voxels (65536: fastest)."""
    def save(self, path: _Path) -> None:
        """Writes a .vdag atomically."""
    def recode(self, codec: str) -> Scene:
        """The same DAG with colors re-encoded by `codec`."""
    def render(self, view: str = "iso", camera: Optional[Mapping[str, object]] = None,
               width: int = 1024, height: int = 768, lod: float = 0.0,
               up: Optional[str] = None, fov: float = 50.0,
               background: Sequence[int] = (40, 44, 52), threads: int = 0
               ) -> npt.NDArray[np.uint8]:
        """(height, width, 3) uint8 image. view "iso" | "front" | "top"; camera {"eye", "target",
        "up", "fov"} in voxel units; lod in pixels (mips scenes)."""

def open(path: _Path) -> Scene:
    """Opens a .vdag file."""

def build(coords: _Coords, colors: npt.ArrayLike, resolution: Optional[int] = None,
          codec: str = "raw", mips: bool = False, index: str = "counts",
          duplicates: str = "last", threads: int = 0, progress: _Progress = None) -> Scene:
    """A scene from (N, 3) non-negative integer coords and (N, 3) uint8 colors."""

def build_file(path: _Path, resolution: Optional[int] = None, codec: str = "raw",
               mips: bool = False, index: str = "counts", memory: int = 0,
               spill_dir: _Path = "", threads: int = 0, chunk: int = 0,
               progress: _Progress = None) -> Scene:
    """A scene from a file (use voxdag.build_file, which also takes memory="2G")."""

def codecs() -> list[str]:
    """Registered codec names."""
