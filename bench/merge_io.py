#!/usr/bin/env python3
"""The merge of partitioned builds before and after a change (issue 18): the same part files
merged by two voxdag binaries, one after the other, each under /usr/bin/time and with the
kernel's I/O counters of the merge process (/proc/<pid>/io of a shell that ran it: its reaped
child's counters are added to it). Per run: wall and CPU seconds, peak RSS, read_bytes and
write_bytes (bytes that went to or came from the block device: reads served by the page cache are
not counted, writes are counted when dirtied), rchar/wchar (bytes through read/write system calls;
reads of a mapped file do not appear there), the load average around it, and whether the merged
file is byte-identical to a single build (every section but META).

  python3 bench/merge_io.py --parts DIR [--parts DIR2 ...] --single-name single.vdag \\
      --before OLD/voxdag --after build/release/bin/voxdag --out bench/results/merge-io

DIR holds part-*.vdagp and the single build's file; the merged files are deleted after each run.
"""
import argparse, glob, json, os, struct, subprocess, sys, tempfile, time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from partition_bench import section_digests  # noqa: E402


def digests(path):
    """{tag: sha1} of a .vdag's sections but META (partition_bench.section_digests)."""
    return {t.decode(): d for t, d in section_digests(path).items() if t != b"META"}


def merge(cli, parts, out, memory, spill):
    """Runs one merge; returns its figures."""
    t = tempfile.NamedTemporaryFile(delete=False)
    t.close()
    io = t.name + ".io"
    cmd = (f"{cli} -q merge {' '.join(parts)} -o {out} --memory {memory} --spill-dir {spill} "
           f"> /dev/null; s=$?; cat /proc/$$/io > {io}; exit $s")
    load0 = os.getloadavg()[0]
    t0 = time.time()
    p = subprocess.run(["/usr/bin/time", "-f", "%e %U %S %M", "-o", t.name, "sh", "-c", cmd],
                       capture_output=True, text=True)
    wall = time.time() - t0
    if p.returncode != 0:
        sys.exit(f"merge failed ({p.returncode}): {cmd}\n{p.stderr[-2000:]}")
    e, u, s, m = open(t.name).read().split()[-4:]
    counters = dict(line.split(": ") for line in open(io).read().splitlines())
    os.unlink(t.name)
    os.unlink(io)
    return {"wall_s": wall, "cpu_s": float(u) + float(s), "user_s": float(u), "sys_s": float(s),
            "peak_rss_bytes": int(m) * 1024, "load_before": load0, "load_after": os.getloadavg()[0],
            **{k: int(counters[k]) for k in ("read_bytes", "write_bytes", "rchar", "wchar")}}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--parts", action="append", required=True)
    ap.add_argument("--single-name", default="single.vdag")
    ap.add_argument("--before", required=True)
    ap.add_argument("--after", required=True)
    ap.add_argument("--memory", default="4G")
    ap.add_argument("--out", default="bench/results/merge-io")
    a = ap.parse_args()
    res = {"runs": []}
    for d in a.parts:
        parts = sorted(glob.glob(os.path.join(d, "part-*.vdagp")))
        reference = digests(os.path.join(d, a.single_name))
        cols = 0
        for p in parts:  # the color count from each part's header (u64 at byte 64)
            with open(p, "rb") as f:
                cols += struct.unpack_from("<Q", f.read(72), 64)[0]
        for label, cli in (("before", a.before), ("after", a.after)):
            out = os.path.join(d, f"merged-{label}.vdag")
            r = merge(cli, parts, out, a.memory, d)
            r.update({"dir": d, "binary": label, "parts": len(parts), "colors": cols,
                      "part_bytes": sum(os.path.getsize(p) for p in parts),
                      "output_bytes": os.path.getsize(out),
                      "identical_to_single": digests(out) == reference})
            os.unlink(out)
            res["runs"].append(r)
            print(json.dumps(r), flush=True)
    json.dump(res, open(a.out + ".json", "w"), indent=1)
    L = ["| parts | colors | binary | wall s | CPU s | peak MiB | write_bytes | wchar | read_bytes | "
         "load | identical |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["runs"]:
        L.append(f"| {os.path.basename(r['dir'])} N={r['parts']} | {r['colors']:,} | "
                 f"{r['binary']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
                 f"{r['peak_rss_bytes'] / 2**20:.0f} | {r['write_bytes']:,} | {r['wchar']:,} | "
                 f"{r['read_bytes']:,} | {r['load_before']:.1f}–{r['load_after']:.1f} | "
                 f"{r['identical_to_single']} |")
    open(a.out + ".md", "w").write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
