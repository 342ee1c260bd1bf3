"""Shared fixtures of the voxdag Python tests: paths (from the environment ctest sets, else the
repository layout), the CLI runner and small generated scenes."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
TEST_DATA = pathlib.Path(os.environ.get("VOXDAG_TEST_DATA", ROOT / "tests" / "data"))
SHARED_DATA = pathlib.Path(os.environ.get("VOXDAG_SHARED_DATA", ROOT.parent / "shared" / "data"))
CLI = pathlib.Path(os.environ.get("VOXDAG_CLI", ROOT / "build" / "release" / "bin" / "voxdag"))
GOLDEN = TEST_DATA / "format" / "v1"


def run_cli(*args: object) -> str:
    """Runs the voxdag CLI and returns its stdout; fails the test on a non-zero exit."""
    if not CLI.exists():
        pytest.skip(f"voxdag CLI not built at {CLI}")
    r = subprocess.run([str(CLI), *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, f"voxdag {' '.join(map(str, args))}: {r.stderr}"
    return r.stdout


def read_ply(path: pathlib.Path) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates (int32) and colors (uint8) of a binary PLY as `voxdag export` writes it:
    int x y z, uchar red green blue, little endian."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode()
    assert "format binary_little_endian 1.0" in header
    props = [line.split()[-2:] for line in header.splitlines() if line.startswith("property")]
    assert props == [["int", "x"], ["int", "y"], ["int", "z"], ["uchar", "red"],
                     ["uchar", "green"], ["uchar", "blue"]], props
    count = int(next(line.split()[2] for line in header.splitlines()
                     if line.startswith("element vertex")))
    rec = np.dtype([("xyz", "<i4", 3), ("rgb", "u1", 3)])
    arr = np.frombuffer(data, dtype=rec, count=count, offset=end)
    return np.ascontiguousarray(arr["xyz"]), np.ascontiguousarray(arr["rgb"])


def morton3(xyz: np.ndarray) -> np.ndarray:
    """3D Morton codes of (N, 3) coordinates below 2^21 (slow, obviously correct)."""
    xyz = xyz.astype(np.uint64)
    code = np.zeros(len(xyz), dtype=np.uint64)
    for bit in range(21):
        for axis in range(3):
            code |= ((xyz[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return code


def cli_info(path: pathlib.Path) -> dict:
    return json.loads(run_cli("info", path, "--json"))


@pytest.fixture(scope="session")
def random_voxels() -> tuple[np.ndarray, np.ndarray]:
    """3000 random voxels (some cells twice) in a 64^3 grid, with random colors."""
    rng = np.random.default_rng(7)
    xyz = rng.integers(0, 64, size=(3000, 3), dtype=np.int64)
    xyz[:40] = xyz[100:140]  # duplicates
    rgb = rng.integers(0, 256, size=(3000, 3), dtype=np.uint8)
    return xyz, rgb
