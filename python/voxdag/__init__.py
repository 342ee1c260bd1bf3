"""voxdag: colored sparse voxel DAGs from Python, numpy in and out.

    import voxdag
    scene = voxdag.open("model.vdag")
    scene.info["bits_per_voxel"]
    colors, occupied = scene.colors(xyz)           # xyz: (N, 3) integers
    for coords, rgb in scene.voxels():                # Morton order, 65536 at a time
        ...
    image = scene.render(view="iso", width=800, height=600)   # (600, 800, 3) uint8
    small = scene.recode("vbr:threshold=0.03")
    voxdag.build(coords, colors, mips=True).save("points.vdag")

The functions and the Scene class are the C++ library's (voxdag._voxdag, built by the project's
CMake); failures raise subclasses of voxdag.Error (voxdag.errors). The project README's section
"Python" says how to build, install and import it.
"""

from __future__ import annotations

import os as _os
import re as _re
from typing import Callable, Optional, Union

from . import errors
from .errors import (BadMagicError, ChecksumError, CorruptError, EmptyError, Error,
                     InterruptedError, InvalidArgumentError, IoError, TooLargeError,
                     TruncatedError, UnsupportedError)
from ._voxdag import Scene, VoxelIterator, build, codecs, open
from ._voxdag import build_file as _build_file

__all__ = [
    "Scene", "VoxelIterator", "open", "build", "build_file", "codecs", "parse_size", "errors",
    "Error", "IoError", "TruncatedError", "BadMagicError", "UnsupportedError", "CorruptError",
    "ChecksumError", "TooLargeError", "InvalidArgumentError", "EmptyError", "InterruptedError",
]

_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


def parse_size(size: Union[int, str, None]) -> int:
    """Bytes of a size given as an int or a string such as "512M", "2G", "1.5G" (binary units,
    as the CLI's --memory). None and 0 mean no limit (0). Raises InvalidArgumentError."""
    if size is None:
        return 0
    if isinstance(size, bool) or not isinstance(size, (int, str)):
        raise TypeError(f"a size must be an int or a string like '2G', not {type(size).__name__}")
    if isinstance(size, int):
        if size < 0:
            raise InvalidArgumentError(f"size {size} is negative")
        return size
    m = _re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([KMGT]?)(?:i?B)?\s*", size, _re.IGNORECASE)
    if not m:
        raise InvalidArgumentError(f"size {size!r} is not a number with an optional K/M/G/T unit")
    return int(float(m.group(1)) * _UNITS[m.group(2).upper()])


def build_file(path: Union[str, "_os.PathLike[str]"], resolution: Optional[int] = None,
               codec: str = "raw", mips: bool = False, index: str = "counts",
               memory: Union[int, str, None] = None,
               spill_dir: Union[str, "_os.PathLike[str]", None] = None, threads: int = 0,
               chunk: int = 0,
               progress: Optional[Callable[[str, int, int], Optional[bool]]] = None) -> Scene:
    """Builds a scene from a voxel, point or mesh file, as `voxdag build` does.

    path: .vox, .ply (points or meshes), .binvox, glTF/GLB, OBJ, FBX, DAE ...
    resolution: grid size per axis (power of two); None: the file's native grid, 1024 for meshes.
    codec: "raw", "vbr[:threshold=..]", "bc1", "image:avif:q=60" ...; mips: colors at every
    level; index: "counts" or "prefix".
    memory: budget (bytes, or "2G") past which mesh builds spill colors to temporary files in
    spill_dir (default: the system's temporary folder); None: no budget.
    threads: 0 for all cores; chunk: mesh sub-volume edge (0: 64).
    progress: callable(stage, done, total) called a few hundred times per stage ("import",
    "voxelize", "dag", "colors"; total == 0 means `done` is a count of items); returning False
    stops the build with InterruptedError, an exception it raises propagates. Ctrl-C raises
    KeyboardInterrupt. The GIL is released while the build runs.
    """
    return _build_file(path, resolution=resolution, codec=codec, mips=mips, index=index,
                       memory=parse_size(memory), spill_dir=spill_dir or "", threads=threads,
                       chunk=chunk, progress=progress)
