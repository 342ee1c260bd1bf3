#!/usr/bin/env python3
"""Crops of a smooth surface rendered with raw colors and with each lossy codec (issue 11).

Usage: bench/codec_crops.py [--vdag RAW.vdag] [--codecs SPEC,...] [--camera ...] [--out PREFIX]

Recodes one raw .vdag (default: the steampunk robot built at 1024³ with --codec raw into the work
folder) with every codec spec (`voxdag recode --codec SPEC --json`: bits per color and RGB-PSNR of
the stored colors), renders the same camera from every file (`voxdag render`, flat shading, one
sample per pixel, so the only difference between tiles is the colors), and writes
PREFIX.png (a grid of the renders, each labelled with its codec, bits per color and PSNR, at 2x
with nearest-neighbour upscaling so blocks stay visible), PREFIX.json and PREFIX.md. The default
camera looks at the robot's dome, a smooth brown gradient with dark weathering.

Besides the pictures, a number for the blotches: over a region of the renders (--region, default
the dome's left half, where the patches show), the RMS difference to the raw render per pixel and
of its 8x8-pixel means ("low-frequency"): flat patches on a gradient are errors that persist over
many neighbouring pixels, so they raise the second; per-pixel noise averages out of it. In 8-bit
units of the rendered image.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.image  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLI = os.path.join(ROOT, "build/release/bin/voxdag")
ROBOT = os.path.join(ROOT, "../shared/data/mesh/steampunk-robot/scene.gltf")
# vbr:psnr=38.5 writes payload version 3; version=1 spells out the earlier default and the paper.
DEFAULT_CODECS = ("raw;bc1;vbr;vbr:psnr=38.5,error=max,refine=0,version=1;"
                  "vbr:psnr=38.5,version=1;vbr:psnr=38.5,version=2;vbr:psnr=38.5;block:psnr=38.5;"
                  "image:avif:psnr=38.5")


def run(args):
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed ({r.returncode}): {' '.join(args)}\n{r.stderr}")
    return r.stdout


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vdag", help="a .vdag with raw colors (default: build the robot at 1024³)")
    ap.add_argument("--codecs", default=DEFAULT_CODECS,
                    help="codec specs separated by ',' or, when a spec has options, by ';'")
    ap.add_argument("--camera", default="472,615,700,472,615,512,0,1,0")
    ap.add_argument("--fov", default="30")
    ap.add_argument("--width", type=int, default=480)
    ap.add_argument("--height", type=int, default=320)
    ap.add_argument("--region", default="20,40,240,200",
                    help="x0,y0,x1,y1 of the renders over which the error to raw is measured")
    ap.add_argument("--cli", default=CLI)
    ap.add_argument("--work", default=None, help="folder for the files (default: a temp dir)")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench/results/crops-robot-1024"))
    a = ap.parse_args()
    work = a.work or tempfile.mkdtemp(prefix="voxdag-crops-")
    os.makedirs(work, exist_ok=True)
    raw = a.vdag
    if not raw:
        raw = os.path.join(work, "robot-1024-raw.vdag")
        if not os.path.exists(raw):
            run([a.cli, "-q", "build", ROBOT, "-r", "1024", "--codec", "raw", "-o", raw])
    rows = []
    # Specs are separated by ';' when the list has one (specs with options such as
    # "vbr:psnr=38.5,refine=1" hold commas), else by ','.
    for spec in a.codecs.split(";" if ";" in a.codecs else ","):
        name = spec.replace(":", "_").replace("=", "")
        vdag = raw
        row = {"codec": spec, "bits_per_color": 24.0, "rgb_psnr": None}
        if spec != "raw":
            vdag = os.path.join(work, name + ".vdag")
            j = json.loads(run([a.cli, "recode", raw, "-o", vdag, "--codec", spec, "--json"]))
            row["bits_per_color"] = j["bits_per_color"]
            row["rgb_psnr"] = j["rgb_psnr"]
            row["y_psnr"] = j.get("y_psnr")
            row["max_euclidean_error"] = j.get("max_euclidean_error")
        png = os.path.join(work, name + ".png")
        run([a.cli, "-q", "render", vdag, "-o", png, "--camera", a.camera, "--fov", a.fov,
             "--width", str(a.width), "--height", str(a.height)])
        row["png"] = png
        rows.append(row)
        print(f"{spec}: {row['bits_per_color']:.3f} bits/color, PSNR {row['rgb_psnr']}", flush=True)

    x0, y0, x1, y1 = (int(v) for v in a.region.split(","))
    raws = [row for row in rows if row["codec"] == "raw"]
    ref = 255.0 * matplotlib.image.imread(raws[0]["png"])[y0:y1, x0:x1, :3] if raws else None
    for row in rows if raws else []:
        if row is raws[0]:
            continue
        d = 255.0 * matplotlib.image.imread(row["png"])[y0:y1, x0:x1, :3] - ref
        h, w = d.shape[0] // 8 * 8, d.shape[1] // 8 * 8
        m = d[:h, :w].reshape(h // 8, 8, w // 8, 8, 3).mean(axis=(1, 3))
        row["render_rms"] = float(np.sqrt((d ** 2).mean()))
        row["render_lowfreq_rms"] = float(np.sqrt((m ** 2).mean()))

    cols = 3
    lines = (len(rows) + cols - 1) // cols
    scale = 2 / 100  # inches per pixel at dpi 100, 2x upscaling
    fig, axes = plt.subplots(lines, cols, figsize=(cols * a.width * scale, lines * (a.height * scale + 0.5)),
                             squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, row in zip(axes.flat, rows):
        ax.imshow(matplotlib.image.imread(row["png"]), interpolation="nearest")
        psnr = "exact" if row["rgb_psnr"] is None else f"{row['rgb_psnr']:.2f} dB"
        ax.set_title(f"{row['codec']}: {row['bits_per_color']:.2f} bits/color, {psnr}", fontsize=14)
    fig.tight_layout()
    fig.savefig(a.out + ".png", dpi=100)
    for row in rows:
        del row["png"]
    meta = {"input": raw, "camera": a.camera, "fov": a.fov, "width": a.width, "height": a.height,
            "region": a.region, "rows": rows}
    json.dump(meta, open(a.out + ".json", "w"), indent=1)
    with open(a.out + ".md", "w") as f:
        f.write(f"# Crops: one camera, raw colors against each codec ({os.path.basename(a.out)}.png)\n\n")
        f.write(f"`bench/codec_crops.py`; camera `{a.camera}`, fov {a.fov}, {a.width}x{a.height}, "
                "flat shading, 1 sample per pixel. Bits per color and RGB-PSNR are those of "
                "`voxdag recode --json` over all the scene's leaf colors (exact, whatever the load).\n\n")
        f.write(f"Render error against raw over the region {a.region} (x0,y0,x1,y1; 8-bit units): per pixel, "
                "and of 8x8-pixel means (low-frequency: flat patches on a gradient raise it, noise "
                "averages out).\n\n")
        f.write("| codec | bits/color | RGB-PSNR dB | Y-PSNR dB | max euclidean error | render RMS | "
                "render low-frequency RMS |\n|---|---|---|---|---|---|---|\n")
        for r in rows:
            p = "exact" if r["rgb_psnr"] is None else f"{r['rgb_psnr']:.2f}"
            y = "" if r.get("y_psnr") is None else f"{r['y_psnr']:.2f}"
            e = "" if r.get("max_euclidean_error") is None else f"{r['max_euclidean_error']:.4f}"
            rr = "" if r.get("render_rms") is None else f"{r['render_rms']:.2f}"
            lf = "" if r.get("render_lowfreq_rms") is None else f"{r['render_lowfreq_rms']:.2f}"
            f.write(f"| {r['codec']} | {r['bits_per_color']:.3f} | {p} | {y} | {e} | {rr} | {lf} |\n")
    print(f"wrote {a.out}.png, .json, .md")


if __name__ == "__main__":
    main()
