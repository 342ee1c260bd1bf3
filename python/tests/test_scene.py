"""voxdag.open, Scene queries, voxels() streaming, render: against the CLI and slow oracles."""

from __future__ import annotations

import ast
import json
import pathlib
import threading

import numpy as np
import pytest

import voxdag
from conftest import CLI, GOLDEN, cli_info, morton3, read_ply, run_cli

# The golden files, but those whose colors use the C++ tests' own codec ("test-solid").
FILES = sorted(p for p in GOLDEN.glob("*.vdag") if b"test-solid" not in p.read_bytes())


def all_voxels(scene: voxdag.Scene, chunk: int = 1 << 20) -> tuple[np.ndarray, np.ndarray]:
    pieces = list(scene.voxels(chunk=chunk))
    if not pieces:
        return np.zeros((0, 3), np.int32), np.zeros((0, 3), np.uint8)
    return np.concatenate([p[0] for p in pieces]), np.concatenate([p[1] for p in pieces])


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_info_is_the_cli_json(path: pathlib.Path) -> None:
    scene = voxdag.open(path)
    assert scene.info == cli_info(path)
    assert scene.resolution == scene.info["resolution"] == 1 << scene.levels
    assert scene.voxel_count == len(scene) == scene.info["voxel_count"]
    assert scene.codec == scene.info["codec"]
    assert scene.index == scene.info["index"] and scene.mips == scene.info["mips"]
    assert isinstance(scene.metadata, dict)
    assert repr(scene).startswith("<voxdag.Scene ")


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_voxels_and_colors_match_cli_export(path: pathlib.Path, tmp_path: pathlib.Path) -> None:
    scene = voxdag.open(path)
    run_cli("export", path, "-o", tmp_path / "out.ply")
    want_xyz, want_rgb = read_ply(tmp_path / "out.ply")
    xyz, rgb = all_voxels(scene)
    assert xyz.dtype == np.int32 and rgb.dtype == np.uint8
    assert xyz.shape == (scene.voxel_count, 3) and rgb.shape == (scene.voxel_count, 3)
    # The CLI writes Morton order too; compare as sets keyed by Morton code to be order-proof.
    order = np.argsort(morton3(want_xyz), kind="stable")
    np.testing.assert_array_equal(xyz, want_xyz[order])
    np.testing.assert_array_equal(rgb, want_rgb[order])
    codes = morton3(xyz)
    assert np.all(codes[1:] > codes[:-1]), "voxels() is not in increasing Morton order"
    colors, occupied = scene.colors(xyz)
    assert occupied.dtype == np.bool_ and occupied.all()
    np.testing.assert_array_equal(colors, rgb)
    assert scene.contains(xyz).all()


def test_colors_match_cli_query() -> None:
    path = GOLDEN / "sphere16_counts.vdag"
    scene = voxdag.open(path)
    xyz, _ = all_voxels(scene)
    rng = np.random.default_rng(3)
    probe = np.concatenate([xyz[rng.choice(len(xyz), 5, replace=False)],
                            rng.integers(0, 16, size=(5, 3))])
    colors, occupied = scene.colors(probe)
    for p, c, o in zip(probe, colors, occupied):
        out = run_cli("query", path, *p).strip()
        if out == "empty":
            assert not o
        else:
            assert o and [int(v) for v in out.split()[:3]] == list(c), out


def test_mip_levels_match_cli_query() -> None:
    path = GOLDEN / "sphere16_prefix_mips.vdag"
    scene = voxdag.open(path)
    for level in range(scene.levels + 1):
        n = 1 << level
        grid = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
        colors, occupied = scene.colors(grid, level=level)
        assert occupied.any()
        for i in np.flatnonzero(occupied)[:: max(1, occupied.sum() // 4)]:
            out = run_cli("query", path, *grid[i], "--level", level).split()
            assert [int(v) for v in out[:3]] == list(colors[i])
        np.testing.assert_array_equal(scene.contains(grid, level=level), occupied)
    default = scene.colors(grid)
    at_leaf = scene.colors(grid, level=scene.levels)
    np.testing.assert_array_equal(default[0], at_leaf[0])
    with pytest.raises(voxdag.InvalidArgumentError):
        scene.colors(grid, level=scene.levels + 1)
    leaf_only = voxdag.open(GOLDEN / "sphere16_counts.vdag")
    with pytest.raises(voxdag.InvalidArgumentError, match="mips"):
        leaf_only.colors(grid, level=2)


# ---- dtype, shape and layout edge cases ---------------------------------------------------------

@pytest.fixture(scope="module")
def sphere() -> tuple[voxdag.Scene, np.ndarray, np.ndarray]:
    scene = voxdag.open(GOLDEN / "sphere16_counts.vdag")
    xyz, rgb = all_voxels(scene)
    return scene, xyz, rgb


@pytest.mark.parametrize("dtype", [np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16,
                                   np.uint32, np.uint64])
def test_every_integer_dtype(sphere, dtype) -> None:
    scene, xyz, rgb = sphere
    colors, occupied = scene.colors(xyz.astype(dtype))
    assert occupied.all()
    np.testing.assert_array_equal(colors, rgb)


def test_non_contiguous_and_fortran_inputs(sphere) -> None:
    scene, xyz, rgb = sphere
    wide = np.zeros((len(xyz), 6), np.int64)
    wide[:, ::2] = xyz
    strided = wide[:, ::2]
    assert not strided.flags.c_contiguous
    np.testing.assert_array_equal(scene.colors(strided)[0], rgb)
    fortran = np.asfortranarray(xyz)
    np.testing.assert_array_equal(scene.colors(fortran)[0], rgb)
    every_other = xyz[::2]
    np.testing.assert_array_equal(scene.colors(every_other)[0], rgb[::2])
    np.testing.assert_array_equal(scene.colors(xyz.tolist())[0], rgb)  # nested lists
    reversed_cols = xyz[:, ::-1]
    np.testing.assert_array_equal(scene.colors(reversed_cols)[0], scene.colors(
        np.ascontiguousarray(reversed_cols))[0])


def test_outputs_are_fresh_contiguous_arrays(sphere) -> None:
    scene, xyz, _ = sphere
    colors, occupied = scene.colors(xyz)
    for a in (colors, occupied):
        assert a.flags.c_contiguous and a.flags.owndata and a.flags.writeable
    assert colors.shape == (len(xyz), 3) and occupied.shape == (len(xyz),)


def test_wrong_dtype_and_shape(sphere) -> None:
    scene, xyz, _ = sphere
    with pytest.raises(TypeError, match="integers"):
        scene.colors(xyz.astype(np.float64))
    with pytest.raises(TypeError):
        scene.colors(xyz.astype(np.bool_))
    with pytest.raises(TypeError):
        scene.colors("not an array")
    for bad in (xyz[:, :2], xyz.reshape(-1), xyz.reshape(-1, 3, 1), np.zeros((3, 4), np.int32)):
        with pytest.raises(voxdag.InvalidArgumentError, match=r"shape \(N, 3\)"):
            scene.colors(bad)
    with pytest.raises(ValueError):  # InvalidArgumentError is a ValueError too
        scene.contains(xyz[:, :1])


def test_empty_input(sphere) -> None:
    scene, _, _ = sphere
    colors, occupied = scene.colors(np.zeros((0, 3), np.int64))
    assert colors.shape == (0, 3) and colors.dtype == np.uint8
    assert occupied.shape == (0,) and occupied.dtype == np.bool_


def test_negative_and_out_of_grid_cells_are_empty(sphere) -> None:
    scene, xyz, rgb = sphere
    n = scene.resolution
    outside = np.array([[-1, 0, 0], [0, -5, 3], [n, 0, 0], [0, 0, n + 100], [2**40, 1, 1],
                        [-(2**62), 0, 0]], np.int64)
    mixed = np.concatenate([xyz[:10], outside, xyz[10:20]])
    colors, occupied = scene.colors(mixed)
    np.testing.assert_array_equal(occupied, [True] * 10 + [False] * 6 + [True] * 10)
    np.testing.assert_array_equal(colors[10:16], 0)
    np.testing.assert_array_equal(colors[:10], rgb[:10])
    big = np.array([[2**64 - 1, 0, 0], [2**63, 2, 2]], np.uint64)
    assert not scene.colors(big)[1].any()


def test_lookup_agrees_with_a_dense_oracle(sphere) -> None:
    scene, xyz, rgb = sphere
    n = scene.resolution
    dense = np.zeros((n, n, n, 3), np.uint8)
    full = np.zeros((n, n, n), bool)
    dense[tuple(xyz.T)] = rgb
    full[tuple(xyz.T)] = True
    rng = np.random.default_rng(5)
    probe = rng.integers(-2, n + 2, size=(20000, 3))
    colors, occupied = scene.colors(probe)
    inside = np.all((probe >= 0) & (probe < n), axis=1)
    want_occ = np.zeros(len(probe), bool)
    want_occ[inside] = full[tuple(probe[inside].T)]
    np.testing.assert_array_equal(occupied, want_occ)
    want_rgb = np.zeros((len(probe), 3), np.uint8)
    want_rgb[inside] = dense[tuple(probe[inside].T)]
    np.testing.assert_array_equal(colors, want_rgb)


# ---- voxels() streaming -------------------------------------------------------------------------

@pytest.mark.parametrize("chunk", [1, 7, 64, 1000, 1 << 16, 1 << 20])
def test_voxels_chunks(sphere, chunk: int) -> None:
    scene, xyz, rgb = sphere
    it = scene.voxels(chunk=chunk)
    assert len(it) == scene.voxel_count
    sizes = []
    got_xyz, got_rgb = [], []
    for c, r in it:
        assert c.dtype == np.int32 and r.dtype == np.uint8
        assert c.flags.c_contiguous and r.flags.c_contiguous and c.flags.owndata
        sizes.append(len(c))
        got_xyz.append(c)
        got_rgb.append(r)
    assert all(s == chunk for s in sizes[:-1]) and 0 < sizes[-1] <= chunk
    assert len(it) == 0
    np.testing.assert_array_equal(np.concatenate(got_xyz), xyz)
    np.testing.assert_array_equal(np.concatenate(got_rgb), rgb)
    with pytest.raises(StopIteration):
        next(it)


def test_voxels_of_mips_file_and_empty_file() -> None:
    mips = voxdag.open(GOLDEN / "sphere16_prefix_mips.vdag")
    xyz, rgb = all_voxels(mips, chunk=13)
    np.testing.assert_array_equal(mips.colors(xyz)[0], rgb)
    empty = voxdag.open(GOLDEN / "empty8_counts.vdag")
    assert empty.voxel_count == 0 and list(empty.voxels()) == []
    with pytest.raises(voxdag.InvalidArgumentError):
        empty.voxels(chunk=0)


def test_iterator_keeps_scene_alive() -> None:
    it = voxdag.open(GOLDEN / "checker64_prefix.vdag").voxels(chunk=100)
    import gc
    gc.collect()
    assert sum(len(c) for c, _ in it) > 0


def test_lookups_run_in_threads(sphere) -> None:
    scene, xyz, rgb = sphere
    results = [None] * 4

    def work(i: int) -> None:
        results[i] = scene.colors(np.tile(xyz, (50, 1)))[0]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        np.testing.assert_array_equal(r, np.tile(rgb, (50, 1)))


# ---- render -------------------------------------------------------------------------------------

def test_render_matches_cli_png(tmp_path: pathlib.Path) -> None:
    import matplotlib.image
    path = GOLDEN / "sphere16_counts.vdag"
    scene = voxdag.open(path)
    for view in ("iso", "front", "top"):
        image = scene.render(view=view, width=96, height=64)
        assert image.shape == (64, 96, 3) and image.dtype == np.uint8 and image.flags.c_contiguous
        assert image.base is not None  # the library's pixel buffer, not a copy
        run_cli("render", path, "-o", tmp_path / "v.png", "--view", view, "--width", 96,
                "--height", 64)
        cli = (matplotlib.image.imread(tmp_path / "v.png")[..., :3] * 255).round()
        np.testing.assert_array_equal(image, cli.astype(np.uint8), err_msg=view)
    assert (image != image[0, 0]).any(), "the render shows nothing"


def test_render_camera_and_errors() -> None:
    scene = voxdag.open(GOLDEN / "sphere16_prefix_mips.vdag")
    cam = {"eye": (40, -30, 30), "target": (8, 8, 8), "up": (0, 0, 1), "fov": 40}
    image = scene.render(camera=cam, width=40, height=30)
    assert image.shape == (30, 40, 3)
    lod = scene.render(width=40, height=30, lod=4)
    assert lod.shape == (30, 40, 3)
    with pytest.raises(voxdag.InvalidArgumentError):
        scene.render(view="sideways")
    with pytest.raises(voxdag.InvalidArgumentError):
        scene.render(camera={"eye": (1, 1, 1), "target": (1, 1, 1)})
    with pytest.raises(voxdag.InvalidArgumentError, match="unknown key"):
        scene.render(camera={"eye": (1, 1, 1), "target": (2, 2, 2), "zoom": 3})
    with pytest.raises(voxdag.InvalidArgumentError):
        scene.render(width=0)
    with pytest.raises(voxdag.InvalidArgumentError):
        scene.render(background=(0, 0, 300))
    with pytest.raises(voxdag.InvalidArgumentError):
        voxdag.open(GOLDEN / "sphere16_counts.vdag").render(lod=2)  # LOD needs mips


# ---- documentation and stubs --------------------------------------------------------------------

def test_docstrings_everywhere() -> None:
    public = [voxdag.open, voxdag.build, voxdag.build_file, voxdag.codecs, voxdag.parse_size,
              voxdag.Scene, voxdag.VoxelIterator, voxdag.Error, voxdag.errors]
    members = ["colors", "contains", "voxels", "save", "recode", "render", "info", "metadata",
               "resolution", "levels", "voxel_count", "color_count", "mips", "index", "codec"]
    public += [getattr(voxdag.Scene, m) for m in members]
    for obj in public:
        assert obj.__doc__ and len(obj.__doc__.strip()) > 10, obj
    for cls in voxdag.errors._BY_CODE.values():
        assert cls.__doc__, cls


def test_stub_names_exist() -> None:
    stub = pathlib.Path(voxdag.__file__).with_name("_voxdag.pyi")
    tree = ast.parse(stub.read_text())
    from voxdag import _voxdag
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            assert hasattr(_voxdag, node.name), node.name
            if isinstance(node, ast.ClassDef):
                for item in node.body:
                    if isinstance(item, ast.FunctionDef) and not item.name.startswith("__"):
                        assert hasattr(getattr(_voxdag, node.name), item.name), item.name
    assert (pathlib.Path(voxdag.__file__).with_name("py.typed")).exists()


def test_lookups_release_the_gil() -> None:
    """While one thread is inside scene.colors, this thread keeps running Python code."""
    scene = voxdag.open(GOLDEN / "checker64_prefix.vdag")
    xyz = np.random.default_rng(2).integers(0, 64, size=(3_000_000, 3))
    inside = threading.Event()
    done = threading.Event()

    def work() -> None:
        inside.set()
        scene.colors(xyz)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    inside.wait()
    ticks = 0
    while not done.is_set():
        ticks += 1
    t.join()
    # Holding the GIL, the call would allow at most a few iterations (one switch interval
    # before it starts); released, this loop spins for the whole call.
    assert ticks > 1000, ticks

