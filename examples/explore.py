#!/usr/bin/env python3
"""Open a scene, sample its colors, render a view and plot the rate-distortion of a few codecs.

    PYTHONPATH=build/release/python /usr/bin/python3 examples/explore.py [SCENE] [-o out.png]

SCENE: a .vdag file, or any input `voxdag build` reads (.vox, .ply, glTF ...; built here).
Without one, a scene of colored spheres is made from numpy arrays. Writes one picture: the
rendered view beside the bits-per-color / PSNR curve of the vbr, bc1 and image codecs.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import voxdag  # noqa: E402

CODECS = {
    "vbr": [f"vbr:threshold={t}" for t in (0.005, 0.01, 0.02, 0.04, 0.08)],
    "bc1": ["bc1"],
    "image:avif": [f"image:avif:q={q}" for q in (30, 50, 70, 90)],
    "image:jpeg": [f"image:jpeg:q={q}" for q in (50, 75, 90)],
}


def sphere_scene(n: int = 128) -> voxdag.Scene:
    """Three colored sphere shells in an n^3 grid, from numpy arrays."""
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    keep = np.zeros(len(g), bool)
    rgb = np.zeros((len(g), 3), np.uint8)
    for center, radius, color in [((0.35, 0.4, 0.35), 0.25, (220, 80, 60)),
                                  ((0.7, 0.6, 0.3), 0.2, (60, 160, 220)),
                                  ((0.5, 0.5, 0.75), 0.18, (240, 200, 70))]:
        d = np.linalg.norm(g - np.array(center) * n, axis=1)
        shell = np.abs(d - radius * n) < 0.9
        shade = np.clip(0.6 + 0.4 * (g[:, 2] / n), 0, 1)[:, None]
        stripes = (1 + 0.25 * np.sin(g[:, 0] / 3.0))[:, None]
        rgb[shell] = np.clip(np.array(color) * shade[shell] * stripes[shell], 0, 255)
        keep |= shell
    return voxdag.build(g[keep], rgb[keep])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene", nargs="?", type=pathlib.Path)
    ap.add_argument("-o", "--output", type=pathlib.Path, default=pathlib.Path("explore.png"))
    ap.add_argument("--resolution", type=int, help="grid for inputs that are not .vdag files")
    args = ap.parse_args()

    if args.scene is None:
        scene, name = sphere_scene(), "numpy spheres"
    elif args.scene.suffix == ".vdag":
        scene, name = voxdag.open(args.scene), args.scene.name
    else:
        scene, name = voxdag.build_file(args.scene, resolution=args.resolution), args.scene.name
    info = scene.info
    print(f"{name}: {scene.resolution}^3, {scene.voxel_count} voxels, "
          f"{info['bits_per_voxel']:.3f} bits/voxel, codec {scene.codec}")

    # Sample colors: 10^5 random cells, and the mean color of the occupied ones.
    rng = np.random.default_rng(0)
    xyz = rng.integers(0, scene.resolution, size=(100_000, 3))
    t0 = time.perf_counter()
    colors, occupied = scene.colors(xyz)
    dt = time.perf_counter() - t0
    coords, rgb = next(iter(scene.voxels(chunk=1000)))  # the first 1000 voxels, Morton order
    first, sample = coords[0], scene.colors(coords[:1])[0][0]
    assert (sample == rgb[0]).all()
    print(f"colors(): {len(xyz)} random cells in {dt * 1e3:.1f} ms, {occupied.mean():.2%} "
          f"occupied; voxel {tuple(first)} has color {tuple(sample)}")

    t0 = time.perf_counter()
    image = scene.render(view="iso", width=640, height=480)
    print(f"render(): 640x480 in {time.perf_counter() - t0:.2f} s")

    curves = {}
    for family, specs in CODECS.items():
        points = []
        for spec in specs:
            try:
                err = scene.recode(spec).info
            except voxdag.Error as e:
                print(f"{spec}: {e}")
                continue
            psnr = err["color_error"]["rgb_psnr"]  # None (JSON null) when lossless
            print(f"{spec:<22} {err['bits_per_color']:6.2f} bits/color  "
                  + (f"{psnr:6.2f} dB RGB-PSNR" if psnr is not None else "lossless"))
            if psnr is not None:
                points.append((err["bits_per_color"], psnr, spec))
        curves[family] = points

    fig, (ax_img, ax_rd) = plt.subplots(1, 2, figsize=(12, 4.6),
                                        gridspec_kw={"width_ratios": [1.25, 1]})
    ax_img.imshow(image)
    ax_img.set_title(f"{name}: {scene.resolution}³, {scene.voxel_count:,} voxels (iso view)")
    ax_img.axis("off")
    for family, points in curves.items():
        if points:
            bits, psnr, _ = zip(*points)
            ax_rd.plot(bits, psnr, "o-", label=family)
    ax_rd.set_xlabel("bits per color")
    ax_rd.set_ylabel("RGB-PSNR (dB)")
    ax_rd.set_title("rate–distortion of the color codecs (scene.recode)")
    ax_rd.grid(alpha=0.3)
    ax_rd.legend()
    fig.tight_layout()
    fig.savefig(args.output, dpi=80)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
