#!/usr/bin/env python3
"""vbr rate-distortion sweep: bits per color and RGB-PSNR of `voxdag recode --codec vbr:...` over
thresholds for a few option sets, and the bits at a target PSNR interpolated (linear in
log(bits)) between the two thresholds that bracket it.

Usage: bench/vbr_rd.py IN.vdag [--voxdag BIN] [--target 38.5] [--variants 'A;B'] [--thresholds ..]
       [--json OUT]
Each variant is a vbr option list without threshold (e.g. "refine=1,error=rms"); "" is the paper's
encoder. Writes a markdown table to stdout."""
import argparse, json, math, os, subprocess, tempfile


def run(voxdag, src, spec, out):
    r = subprocess.run([voxdag, "recode", src, "-o", out, "--codec", spec, "--json"],
                       capture_output=True, text=True, check=True)
    d = json.loads(r.stdout)
    return d["bits_per_color"], d["rgb_psnr"], d["max_euclidean_error"]


def at_target(points, target):
    pts = sorted(points, key=lambda p: p[0])  # by bits
    for (b0, p0), (b1, p1) in zip(pts, pts[1:]):
        if p0 <= target <= p1 and p1 > p0:
            f = (target - p0) / (p1 - p0)
            return math.exp(math.log(b0) + f * (math.log(b1) - math.log(b0)))
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("input")
    ap.add_argument("--voxdag", default="build/release/bin/voxdag")
    ap.add_argument("--target", type=float, default=38.5)
    ap.add_argument("--variants", default=";refine=1")
    ap.add_argument("--thresholds", default="0.03,0.04,0.05,0.06")
    ap.add_argument("--json")
    a = ap.parse_args()
    rows, summary = [], []
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "out.vdag")
        for v in a.variants.split(";"):
            pts = []
            for t in a.thresholds.split(","):
                spec = "vbr:threshold=" + t + ("," + v if v else "")
                bits, psnr, mx = run(a.voxdag, a.input, spec, out)
                rows.append({"variant": v, "threshold": float(t), "bits_per_color": bits,
                             "rgb_psnr": psnr, "max_euclidean_error": mx})
                pts.append((bits, psnr))
            summary.append({"variant": v, "bits_at_target": at_target(pts, a.target)})
    print("| variant | threshold | bits/color | RGB-PSNR dB | max error |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| `{r['variant'] or 'paper'}` | {r['threshold']} | {r['bits_per_color']:.3f} | "
              f"{r['rgb_psnr']:.2f} | {r['max_euclidean_error']:.4f} |")
    print()
    print(f"| variant | bits/color at {a.target} dB (interpolated) |")
    print("|---|---|")
    for s in summary:
        b = s["bits_at_target"]
        print(f"| `{s['variant'] or 'paper'}` | {'not bracketed' if b is None else f'{b:.3f}'} |")
    if a.json:
        with open(a.json + ".tmp", "w") as f:
            json.dump({"input": a.input, "target": a.target, "rows": rows, "summary": summary}, f,
                      indent=1)
        os.replace(a.json + ".tmp", a.json)


if __name__ == "__main__":
    main()
