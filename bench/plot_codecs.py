#!/usr/bin/env python3
"""Rate-distortion plots of voxdag_bench_codecs results: one PNG per scene.

Usage: bench/plot_codecs.py LEAF.json [MIPS.json] --out DIR [--summary FILE.md]
--summary writes, per scene and color kind, each codec at its default setting and the bits per
color each swept codec needs for 38.5 dB RGB-PSNR (linear in PSNR between the two sweep points
around 38.5 dB, on log bits; "-" when the sweep does not reach 38.5 dB on both sides).
Each PNG (DIR/codecs-rd-SCENE.png) has one panel per JSON file (leaf colors, all levels):
RGB-PSNR against bits per color (log scale) with one line per codec family over its quality
knob, bc1 as a point, lossless codings as markers on the top edge, and the 38.5 dB line of
../shared/REFERENCES.md; on the leaf panels of the jungle, the robot and scene_store8 also the
TMC13 RAHT points of ../shared/REFERENCES.md (measured on the same voxels, sequential).
"""
import argparse
import json
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402


def family(r):
    """Series name of a result row."""
    if r["codec"] == "block":
        variants = [v for v in r["setting"].split(",") if not v.startswith("psnr=")]
        return "block" + ("" if not variants else " " + ",".join(variants))
    if r["codec"] == "image":
        fmt = r["setting"].split(":")[0]
        return f"image {fmt}" + (" lossy" if "q=" in r["setting"] else " lossless")
    return r["codec"]


def swept(r):
    """Whether a row is a point of a quality sweep (vbr thresholds, image q, block psnr)."""
    return r["codec"] in ("vbr", "TMC13 RAHT") or "q=" in r["setting"] or (
        r["codec"] == "block" and "psnr=" in r["setting"])


STYLE = {
    "vbr": ("tab:red", "o-"),
    "bc1": ("black", "s"),
    "raw": ("gray", "x"),
    "image avif lossy": ("tab:blue", "^-"),
    "image webp lossy": ("tab:green", "v-"),
    "image jxl lossy": ("tab:purple", "D-"),
    "image jpeg lossy": ("tab:orange", "P-"),
    "image png lossless": ("tab:brown", "*"),
    "image webp lossless": ("tab:green", "*"),
    "image jxl lossless": ("tab:purple", "*"),
    "block": ("tab:cyan", "h-"),
    "block lossless": ("tab:cyan", "*"),
    "palette": ("tab:pink", "*"),
    "TMC13 RAHT": ("darkgoldenrod", "X:"),
}

# MPEG G-PCC TMC13 v23 RAHT on voxdag's own leaf voxels (../shared/REFERENCES.md, "MPEG G-PCC
# TMC13 ... on voxdag's own voxels"): (bits per color, RGB-PSNR dB) at attribute QP 16..34.
# Sequential, not randomly accessible: the anchor, not a competitor of the same kind.
RAHT = {
    "jungle-1024": [(1.545, 45.57), (0.821, 42.04), (0.579, 40.24), (0.387, 38.38), (0.245, 36.57),
                    (0.151, 34.94)],
    "steampunk-robot-1024": [(2.358, 45.17), (1.424, 40.71), (1.084, 38.62), (0.786, 36.41),
                             (0.538, 34.15), (0.359, 32.14)],
    "scene_store8.vox": [(1.209, 50.27), (0.794, 44.42), (0.632, 42.48), (0.512, 40.60),
                         (0.401, 37.88), (0.298, 35.80)],
}


def raht_rows(scene):
    return [{"codec": "TMC13 RAHT", "setting": "qp", "bits_per_color": b, "rgb_psnr": p}
            for b, p in RAHT.get(scene, [])]


def xs_all(rows):
    return [r["bits_per_color"] for r in rows] or [1]


def panel(ax, rows, title):
    finite = [r["rgb_psnr"] for r in rows if r["rgb_psnr"] is not None]
    top = (max(finite) if finite else 50) + 3
    series = {}
    for r in rows:
        series.setdefault(family(r), []).append(r)
    for name, rs in series.items():
        color, style = STYLE.get(name, ("gray", "o-"))
        rs = sorted(rs, key=lambda r: r["bits_per_color"])
        xs = [r["bits_per_color"] for r in rs]
        ys = [r["rgb_psnr"] if r["rgb_psnr"] is not None else top for r in rs]
        lossless = all(r["rgb_psnr"] is None for r in rs)
        label = name + (" (top edge = lossless)" if lossless else "")
        if name == "vbr":
            label += " (threshold sweep)"
        ax.plot(xs, ys, style, color=color, label=label, markersize=7 if lossless else 5,
                linewidth=1.2)
    ax.axhline(38.5, color="gray", linestyle="--", linewidth=0.8, label="38.5 dB")
    ax.set_xscale("log")
    ticks = [t for t in (0.25, 0.5, 1, 2, 4, 8, 16) if min(xs_all(rows)) / 1.5 <= t <= max(xs_all(rows)) * 1.5]
    ax.set_xticks(ticks)
    ax.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("bits per color (whole payload)")
    ax.set_ylabel("RGB-PSNR (dB)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", linewidth=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)


# Settings equal to each codec's default spec (docs/codecs.md).
DEFAULTS = [("vbr", "threshold=0.05", "vbr"), ("bc1", "-", "bc1"),
            ("image", "webp", "image (= image:webp, lossless)"), ("image", "png", "image:png"),
            ("image", "jxl", "image:jxl (lossless)"), ("image", "avif:q=60", "image:avif (q=60)"),
            ("image", "jpeg:q=90", "image:jpeg (q=90)"), ("palette", "-", "palette (lossless)"),
            ("block", "lossless", "block:lossless"), ("block", "psnr=38.5", "block:psnr=38.5")]


def bits_at(rows, target=38.5):
    """Interpolated bits per color at `target` dB over a sweep, or None."""
    pts = sorted((r["rgb_psnr"], r["bits_per_color"]) for r in rows if r["rgb_psnr"] is not None)
    for (p0, b0), (p1, b1) in zip(pts, pts[1:]):
        if p0 <= target <= p1 and p1 > p0:
            t = (target - p0) / (p1 - p0)
            return math.exp(math.log(b0) + t * (math.log(b1) - math.log(b0)))
    return None


def summary(data, scenes, path):
    lines = ["| scene | colors | codec (default) | bits/color | RGB-PSNR dB |", "|---|---|---|--:|--:|"]
    rd = ["| scene | colors | codec sweep | bits/color at 38.5 dB |", "|---|---|---|--:|"]
    for scene in scenes:
        for d in data:
            kind = "mips" if d.get("mips") else "leaf"
            rows = [r for r in d["results"] if r["scene"] == scene]
            for codec, setting, label in DEFAULTS:
                for r in rows:
                    if r["codec"] == codec and r["setting"] == setting:
                        psnr = "lossless" if r["rgb_psnr"] is None else f"{r['rgb_psnr']:.2f}"
                        lines.append(f"| {scene} | {kind} | {label} | {r['bits_per_color']:.3f} | {psnr} |")
            fams = {}
            for r in rows + ([] if kind == "mips" else raht_rows(scene)):
                if swept(r):
                    fams.setdefault(family(r), []).append(r)
            for name, rs in fams.items():
                b = bits_at(rs)
                rd.append(f"| {scene} | {kind} | {name} | {'-' if b is None else f'{b:.3f}'} |")
            bc1 = [r for r in rows if r["codec"] == "bc1"]
            if bc1:
                rd.append(f"| {scene} | {kind} | bc1 (fixed: {bc1[0]['rgb_psnr']:.2f} dB) | 4.000 |")
    with open(path, "w") as f:
        f.write("Each codec at its default setting:\n\n" + "\n".join(lines) + "\n\n")
        f.write("Bits per color for 38.5 dB RGB-PSNR, interpolated over each sweep (-: the sweep "
                "does not bracket 38.5 dB):\n\n")
        f.write("\n".join(rd) + "\n")
    print("wrote", path)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("json", nargs="+")
    p.add_argument("--out", required=True)
    p.add_argument("--summary")
    a = p.parse_args()
    data = []
    for path in a.json:
        with open(path) as f:
            data.append(json.load(f))
    scenes = []
    for d in data:
        for r in d["results"]:
            if r["scene"] not in scenes:
                scenes.append(r["scene"])
    for scene in scenes:
        fig, axes = plt.subplots(1, len(data), figsize=(8.5 * len(data), 5), squeeze=False)
        for ax, d in zip(axes[0], data):
            rows = [r for r in d["results"] if r["scene"] == scene and r["codec"] != "raw"]
            n = rows[0]["colors"] if rows else 0
            if not d.get("mips"):
                rows += raht_rows(scene)
            kind = "all levels (--mips)" if d.get("mips") else "leaf colors"
            panel(ax, rows, f"{scene}: {kind}, {n:,} colors")
        fig.tight_layout()
        out = os.path.join(a.out, f"codecs-rd-{scene}.png")
        fig.savefig(out, dpi=110)
        plt.close(fig)
        print("wrote", out)
    if a.summary:
        summary(data, scenes, a.summary)


if __name__ == "__main__":
    main()
