"""voxdag.build / build_file / save / recode, errors from broken files, interrupted builds."""

from __future__ import annotations

import json
import os
import pathlib
import signal

import numpy as np
import pytest

import voxdag
from conftest import GOLDEN, SHARED_DATA, TEST_DATA, cli_info, morton3, read_ply, run_cli


def expected_last(xyz: np.ndarray, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unique cells in Morton order, each with the color given last (the oracle)."""
    last = {}
    for p, c in zip(map(tuple, xyz.tolist()), rgb):
        last[p] = c
    cells = np.array(list(last.keys()), np.int64).reshape(-1, 3)
    colors = np.array(list(last.values()), np.uint8).reshape(-1, 3)
    order = np.argsort(morton3(cells))
    return cells[order], colors[order]


def scene_voxels(scene: voxdag.Scene) -> tuple[np.ndarray, np.ndarray]:
    pieces = list(scene.voxels(chunk=999))
    return np.concatenate([p[0] for p in pieces]), np.concatenate([p[1] for p in pieces])


@pytest.mark.parametrize("index", ["counts", "prefix"])
@pytest.mark.parametrize("mips", [False, True])
def test_build_round_trip(random_voxels, tmp_path: pathlib.Path, index: str, mips: bool) -> None:
    xyz, rgb = random_voxels
    scene = voxdag.build(xyz, rgb, index=index, mips=mips)
    assert scene.resolution == 64 and scene.index == index and scene.mips == mips
    want_xyz, want_rgb = expected_last(xyz, rgb)
    got_xyz, got_rgb = scene_voxels(scene)
    np.testing.assert_array_equal(got_xyz, want_xyz)
    np.testing.assert_array_equal(got_rgb, want_rgb)
    # save -> CLI export -> the same voxels; save -> open -> the same info.
    scene.save(tmp_path / "s.vdag")
    run_cli("export", tmp_path / "s.vdag", "-o", tmp_path / "s.ply")
    ply_xyz, ply_rgb = read_ply(tmp_path / "s.ply")
    np.testing.assert_array_equal(ply_xyz, want_xyz)
    np.testing.assert_array_equal(ply_rgb, want_rgb)
    again = voxdag.open(tmp_path / "s.vdag")
    assert again.info == scene.info == cli_info(tmp_path / "s.vdag")
    # build_file on the CLI's export gives the same scene.
    from_ply = voxdag.build_file(tmp_path / "s.ply", index=index, mips=mips)
    np.testing.assert_array_equal(scene_voxels(from_ply)[1], want_rgb)


def test_build_resolution_duplicates_and_dtypes(random_voxels) -> None:
    xyz, rgb = random_voxels
    assert voxdag.build(xyz, rgb, resolution=256).resolution == 256
    assert voxdag.build(xyz.astype(np.uint16), rgb).voxel_count == len(np.unique(xyz, axis=0))
    assert voxdag.build(xyz[:1] * 0, rgb[:1]).resolution == 4  # smallest grid
    # "average": a cell given twice gets the mean (here of equal colors: the color itself).
    two = np.array([[1, 2, 3], [1, 2, 3]])
    same = np.array([[10, 20, 30], [10, 20, 30]], np.uint8)
    avg = voxdag.build(two, same, duplicates="average")
    assert avg.voxel_count == 1 and list(avg.colors(two[:1])[0][0]) == [10, 20, 30]
    last = voxdag.build(two, np.array([[1, 1, 1], [9, 9, 9]], np.uint8))
    assert list(last.colors(two[:1])[0][0]) == [9, 9, 9]
    empty = voxdag.build(np.zeros((0, 3), np.int64), np.zeros((0, 3), np.uint8))
    assert empty.voxel_count == 0


def test_build_rejects_bad_input(random_voxels) -> None:
    xyz, rgb = random_voxels
    with pytest.raises(voxdag.InvalidArgumentError, match="negative"):
        voxdag.build(np.array([[0, -1, 0]]), rgb[:1])
    with pytest.raises(voxdag.InvalidArgumentError, match="outside"):
        voxdag.build(xyz, rgb, resolution=32)
    with pytest.raises(voxdag.InvalidArgumentError, match="power of two"):
        voxdag.build(xyz, rgb, resolution=100)
    with pytest.raises(voxdag.InvalidArgumentError, match="rows"):
        voxdag.build(xyz, rgb[:-1])
    with pytest.raises(TypeError, match="uint8"):
        voxdag.build(xyz, rgb.astype(np.float32) / 255)
    with pytest.raises(TypeError):
        voxdag.build(xyz.astype(float), rgb)
    with pytest.raises(voxdag.InvalidArgumentError):
        voxdag.build(xyz, rgb, codec="nonsense")
    with pytest.raises(voxdag.InvalidArgumentError):
        voxdag.build(xyz, rgb, index="hash")
    with pytest.raises(voxdag.InvalidArgumentError):
        voxdag.build(xyz, rgb, duplicates="first")
    with pytest.raises(voxdag.TooLargeError):
        voxdag.build(np.array([[2**21, 0, 0]]), rgb[:1])


def test_recode(random_voxels) -> None:
    xyz, rgb = random_voxels
    raw = voxdag.build(xyz, rgb)
    assert {"raw", "vbr", "bc1", "image", "palette", "block"} <= set(voxdag.codecs())
    vbr = raw.recode("vbr:threshold=0.05")
    assert vbr.codec == "vbr" and vbr.voxel_count == raw.voxel_count
    err = vbr.info["color_error"]
    assert err["rgb_psnr"] > 20
    a, _ = raw.colors(scene_voxels(raw)[0])
    b, _ = vbr.colors(scene_voxels(raw)[0])
    mse = np.mean((a.astype(float) - b.astype(float)) ** 2)
    assert mse > 0
    np.testing.assert_allclose(10 * np.log10(255**2 / mse), err["rgb_psnr"], rtol=1e-6)
    with pytest.raises(voxdag.InvalidArgumentError):
        raw.recode("vbr:threshold=banana")


def test_save_errors_name_the_file(random_voxels, tmp_path: pathlib.Path) -> None:
    xyz, rgb = random_voxels
    scene = voxdag.build(xyz[:10], rgb[:10])
    target = tmp_path / "missing-folder" / "s.vdag"
    with pytest.raises(voxdag.IoError) as e:
        scene.save(target)
    assert e.value.code == 1 and e.value.code_name == "io"
    assert "missing-folder" in str(e.value)
    assert not target.exists()


# ---- errors from broken files -------------------------------------------------------------------

REJECT = TEST_DATA / "format" / "reject"
EXPECTED = json.loads((REJECT / "expected.json").read_text())


@pytest.mark.parametrize("name", sorted(EXPECTED), ids=str)
def test_reject_corpus(name: str) -> None:
    want = EXPECTED[name]
    with pytest.raises(voxdag.Error) as e:
        voxdag.open(REJECT / name)
    err = e.value
    assert err.code_name == want["code"]
    assert want["message"] in err.message
    assert err.file and err.file.endswith(name)
    assert type(err).code == err.code and type(err) is not voxdag.Error


def test_truncated_file_carries_offset(tmp_path: pathlib.Path) -> None:
    data = (GOLDEN / "checker64_prefix.vdag").read_bytes()
    (tmp_path / "cut.vdag").write_bytes(data[: len(data) // 2])
    with pytest.raises(voxdag.TruncatedError) as e:
        voxdag.open(tmp_path / "cut.vdag")
    assert e.value.code == 2 and isinstance(e.value.offset, int) and e.value.offset >= 0
    assert "cut.vdag" in e.value.file and "at byte" in str(e.value)
    with pytest.raises(voxdag.IoError) as e:
        voxdag.open(tmp_path / "nope.vdag")
    assert e.value.file.endswith("nope.vdag") and e.value.offset is None
    (tmp_path / "bad.ply").write_text("ply\nformat ascii 1.0\nelement vertex 5\nend_header\n1 2\n")
    with pytest.raises(voxdag.Error) as e:
        voxdag.build_file(tmp_path / "bad.ply")
    assert "bad.ply" in e.value.file


# ---- progress and interruption ------------------------------------------------------------------

def big_ply(tmp_path: pathlib.Path) -> pathlib.Path:
    """A PLY of a 2^17-voxel scene, written by the CLI from a build of ours."""
    g = np.stack(np.meshgrid(np.arange(64), np.arange(64), np.arange(32), indexing="ij"),
                 -1).reshape(-1, 3)
    rgb = (g * 4).astype(np.uint8)
    voxdag.build(g, rgb).save(tmp_path / "big.vdag")
    run_cli("export", tmp_path / "big.vdag", "-o", tmp_path / "big.ply")
    return tmp_path / "big.ply"


def test_progress_is_reported(tmp_path: pathlib.Path) -> None:
    calls = []
    scene = voxdag.build_file(big_ply(tmp_path),
                              progress=lambda s, d, t: calls.append((s, d, t)))
    assert scene.voxel_count == 64 * 64 * 32
    stages = {s for s, _, _ in calls}
    assert "dag" in stages, calls[:10]
    for s, d, t in calls:
        assert t == 0 or d <= t


def test_build_interrupted_by_callback(tmp_path: pathlib.Path) -> None:
    ply = big_ply(tmp_path)
    with pytest.raises(voxdag.InterruptedError) as e:
        voxdag.build_file(ply, progress=lambda s, d, t: False)
    assert e.value.code == 10 and e.value.code_name == "interrupted"
    g = np.argwhere(np.ones((16, 16, 16), bool))
    with pytest.raises(voxdag.InterruptedError):
        voxdag.build(g, np.zeros_like(g, dtype=np.uint8), progress=lambda s, d, t: False)


def test_callback_exception_propagates(tmp_path: pathlib.Path) -> None:
    class Stop(Exception):
        pass

    def stop(stage, done, total):
        raise Stop(stage)

    with pytest.raises(Stop):
        voxdag.build_file(big_ply(tmp_path), progress=stop)


def test_ctrl_c_stops_a_build(tmp_path: pathlib.Path) -> None:
    ply = big_ply(tmp_path)
    sent = []

    def sigint_once(stage, done, total):
        if not sent:
            sent.append(stage)
            os.kill(os.getpid(), signal.SIGINT)
        return True

    with pytest.raises(KeyboardInterrupt):
        voxdag.build_file(ply, progress=sigint_once)
    assert sent


def test_parse_size_and_memory_budget(tmp_path: pathlib.Path) -> None:
    assert voxdag.parse_size("2G") == 2 << 30 and voxdag.parse_size("512m") == 512 << 20
    assert voxdag.parse_size(None) == 0 and voxdag.parse_size(123) == 123
    assert voxdag.parse_size("1.5K") == 1536
    with pytest.raises(voxdag.InvalidArgumentError):
        voxdag.parse_size("lots")
    with pytest.raises(TypeError):
        voxdag.parse_size(1.5)


def test_build_file_mesh(tmp_path: pathlib.Path) -> None:
    mesh = TEST_DATA / "voxelize" / "checker_quad.gltf"
    scene = voxdag.build_file(mesh, resolution=64, memory="64M", spill_dir=tmp_path)
    assert scene.resolution == 64 and scene.voxel_count > 0
    assert scene.metadata.get("up_axis") == "y"


def test_build_file_shared_vox() -> None:
    files = sorted((SHARED_DATA / "vox").glob("*/*.vox"))[:2]
    if not files:
        pytest.skip("shared data absent")
    for f in files:
        scene = voxdag.build_file(f)
        assert scene.voxel_count > 0
        xyz = np.concatenate([c for c, _ in scene.voxels()])
        assert scene.contains(xyz).all()
