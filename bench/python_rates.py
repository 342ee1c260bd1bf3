#!/usr/bin/env python3
"""Rates of the Python module against the C++ library on the same input, in the same run.

    PYTHONPATH=build/release/python /usr/bin/python3 bench/python_rates.py \
        [--bin build/release/bin] [--runs 3] [--rounds 3] [--json bench/results/python.json] [FILE.vdag ...]

Per file (default: `voxdag demo --resolution 1024` built into a temporary folder: raw, vbr,
and raw with --mips):
- lookup: 10^6 coordinates (half voxels of the scene, half uniform in the grid), timed as
  scene.colors(xyz) in Python and, on the very same coordinates (written to a file), as a C++
  loop of Scene::color and as lookup_colors in voxdag_bench_lookup; ratio Python / C++ loop;
- streaming: every voxel through scene.voxels() (pieces of 65536) in Python vs VoxelCursor and
  Dag::for_each_voxel in C++, in M voxels/s.
Medians over --rounds alternating rounds (C++ program, then Python) of --runs runs each. The
machine's load average is printed with the results.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

import voxdag


def median_time(runs: int, fn) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return sorted(times)[len(times) // 2]


def probe_coords(scene: voxdag.Scene, n: int, rng: np.random.Generator) -> np.ndarray:
    """n coordinates: half drawn from the scene's voxels, half uniform in the grid."""
    need = n // 2
    voxels = []
    stride = max(1, scene.voxel_count // (4 * need))
    got = 0
    for coords, _ in scene.voxels(chunk=1 << 20):
        voxels.append(coords[::stride])
        got += len(voxels[-1])
    pool = np.concatenate(voxels)
    occupied = pool[rng.choice(len(pool), need, replace=len(pool) < need)].astype(np.int64)
    uniform = rng.integers(0, scene.resolution, size=(n - need, 3), dtype=np.int64)
    xyz = np.concatenate([occupied, uniform])
    rng.shuffle(xyz)
    return np.ascontiguousarray(xyz)


def measure(path: pathlib.Path, bench: pathlib.Path, runs: int, rounds: int,
            tmp: pathlib.Path) -> dict:
    scene = voxdag.open(path)
    rng = np.random.default_rng(1)
    xyz = probe_coords(scene, 1_000_000, rng)
    coords_file = tmp / "coords.bin"
    xyz.tofile(coords_file)
    # Alternating rounds of the C++ program and the Python calls, so that both see the same
    # share of a noisy machine; medians over all rounds.
    cpp_runs, py_colors, py_stream = [], [], []
    for _ in range(rounds):
        cpp_runs.append(json.loads(subprocess.run(
            [str(bench), str(path), str(coords_file), "--runs", str(runs)], check=True,
            capture_output=True, text=True).stdout))
        py_colors.append(median_time(runs, lambda: scene.colors(xyz)))
        py_stream.append(median_time(runs, lambda: sum(len(c) for c, _ in
                                                       scene.voxels())))
    med = lambda v: sorted(v)[len(v) // 2]  # noqa: E731
    cpp = {k: med([c[k] for c in cpp_runs]) for k in cpp_runs[0] if k.endswith("_per_s")}
    cpp["found"] = cpp_runs[0]["found"]
    t_colors, t_stream = med(py_colors), med(py_stream)
    colors, occupied = scene.colors(xyz)
    assert int(occupied.sum()) == cpp["found"], (occupied.sum(), cpp["found"])
    py_lookup = len(xyz) / t_colors / 1e6
    py_stream = scene.voxel_count / t_stream / 1e6
    return {
        "file": path.name, "codec": scene.codec, "index": scene.index, "mips": scene.mips,
        "voxels": scene.voxel_count, "lookups": len(xyz), "found": int(occupied.sum()),
        "python_colors_mlookups_per_s": py_lookup,
        "cpp_scene_color_mlookups_per_s": cpp["scene_color_mlookups_per_s"],
        "cpp_lookup_colors_mlookups_per_s": cpp["lookup_colors_mlookups_per_s"],
        "lookup_ratio_python_over_cpp_loop": py_lookup / cpp["scene_color_mlookups_per_s"],
        "python_voxels_mvoxels_per_s": py_stream,
        "cpp_voxel_cursor_mvoxels_per_s": cpp["voxel_cursor_mvoxels_per_s"],
        "cpp_for_each_voxel_mvoxels_per_s": cpp["for_each_voxel_mvoxels_per_s"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*", type=pathlib.Path)
    ap.add_argument("--bin", type=pathlib.Path, default=pathlib.Path("build/release/bin"))
    ap.add_argument("--runs", type=int, default=3, help="timed runs per round (median)")
    ap.add_argument("--rounds", type=int, default=3, help="alternating C++ / Python rounds")
    ap.add_argument("--resolution", type=int, default=1024, help="of the default demo scene")
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args()
    bench = args.bin / "voxdag_bench_lookup"
    with tempfile.TemporaryDirectory() as d:
        tmp = pathlib.Path(d)
        files = list(args.files)
        if not files:
            demo = tmp / "demo.vdag"
            subprocess.run([str(args.bin / "voxdag"), "--quiet", "demo", "-o", str(demo),
                            "--resolution", str(args.resolution)], check=True,
                           capture_output=True)
            voxdag.open(demo).recode("vbr:threshold=0.03").save(tmp / "demo-vbr.vdag")
            subprocess.run([str(args.bin / "voxdag"), "--quiet", "demo", "-o",
                            str(tmp / "demo-mips.vdag"), "--resolution", str(args.resolution),
                            "--mips"], check=True, capture_output=True)
            files = [demo, tmp / "demo-vbr.vdag", tmp / "demo-mips.vdag"]
        rows = [measure(f, bench, args.runs, args.rounds, tmp) for f in files]
    load = os.getloadavg()
    result = {"load_average": load, "cpus": os.cpu_count(), "runs": args.runs,
              "rounds": args.rounds, "results": rows}
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs; "
          f"medians of {args.rounds} alternating rounds of {args.runs} runs")
    print(f"{'file':<16} {'codec':<5} {'voxels':>10} | {'py colors':>9} {'C++ loop':>9} "
          f"{'C++ batch':>9} {'ratio':>6} | {'py voxels':>9} {'C++ cursor':>10} "
          f"{'C++ each':>9}  (M/s)")
    for r in rows:
        print(f"{pathlib.Path(r['file']).name:<16} {r['codec']:<5} {r['voxels']:>10} | "
              f"{r['python_colors_mlookups_per_s']:>9.2f} {r['cpp_scene_color_mlookups_per_s']:>9.2f} "
              f"{r['cpp_lookup_colors_mlookups_per_s']:>9.2f} "
              f"{r['lookup_ratio_python_over_cpp_loop']:>6.2f} | "
              f"{r['python_voxels_mvoxels_per_s']:>9.1f} {r['cpp_voxel_cursor_mvoxels_per_s']:>10.1f} "
              f"{r['cpp_for_each_voxel_mvoxels_per_s']:>9.1f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
