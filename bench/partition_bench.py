#!/usr/bin/env python3
"""Partitioned builds of the jungle (issue 18): N = 1, 2, 4, 8 parts run one after another, and
`mpirun -np 2 ... --mpi`, against the single-process build of the same scene in the same run.

Per run: wall and CPU seconds (user + sys) and peak RSS of every process (/usr/bin/time), bytes
of the part files (what a scheduler moves to the merging machine: sub-DAG + colors), bytes the
MPI ranks exchanged (--json), the merge's share of the total, and whether the merged file is
byte-identical to the single build (every section but META). Writes
bench/results/partition-<res>.{json,md} with a projection to 128K^3 / 256K^3 on R machines from
the measured per-part rates (stated as a projection).

  python3 bench/partition_bench.py --resolution 4096 [--parts 1,2,4,8] [--codec raw]
"""
import argparse, hashlib, json, os, platform, struct, subprocess, sys, tempfile, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLI = os.path.join(ROOT, "build/release/bin/voxdag")
JUNGLE = os.path.join(ROOT, "../shared/data/mesh/jungle/scene.gltf")
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")


def timed(cmd):
    """Runs cmd under /usr/bin/time; returns wall, cpu seconds, peak RSS bytes, stdout."""
    t = tempfile.NamedTemporaryFile(delete=False)
    t.close()
    t0 = time.time()
    p = subprocess.run(["/usr/bin/time", "-f", "%e %U %S %M", "-o", t.name] + cmd, env=ENV,
                       capture_output=True, text=True)
    wall = time.time() - t0
    if p.returncode != 0:
        sys.exit(f"failed ({p.returncode}): {' '.join(cmd)}\n{p.stderr[-2000:]}")
    e, u, s, m = open(t.name).read().split()[-4:]
    os.unlink(t.name)
    return {"wall_s": wall, "cpu_s": float(u) + float(s), "peak_rss_bytes": int(m) * 1024,
            "stdout": p.stdout}


def sections(path):
    """The section table of a .vdag: {tag: (offset, size)} (read without loading the file)."""
    with open(path, "rb") as f:
        head = f.read(40)
        n = struct.unpack_from("<I", head, 16)[0]
        table = f.read(32 * n)
    out = {}
    for i in range(n):
        tag, _, off, size, _ = struct.unpack_from("<4sIQQQ", table, 32 * i)
        out[tag] = (off, size)
    return out


def section_digests(path, chunk=64 << 20):
    """{tag: sha1 of the section's bytes} of a .vdag, read in 64 MiB pieces (files of 32K³
    scenes exceed memory; keeping digests lets the single build's file go before the parts)."""
    out = {}
    with open(path, "rb") as f:
        for tag, (off, size) in sections(path).items():
            h = hashlib.sha1()
            f.seek(off)
            while size > 0:
                b = f.read(min(size, chunk))
                h.update(b)
                size -= len(b)
            out[tag] = h.hexdigest()
    return out


def identical(reference, path):
    """Whether the .vdag at path has the sections of `reference` (section_digests), META aside."""
    d = section_digests(path)
    return set(d) == set(reference) and all(d[t] == reference[t] for t in d if t != b"META")


def main():
    global CLI
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=4096)
    ap.add_argument("--parts", default="1,2,4,8")
    ap.add_argument("--codec", default="raw")
    ap.add_argument("--memory", default="4G")
    ap.add_argument("--mpi", type=int, default=2, help="ranks for the mpirun run (0: none)")
    ap.add_argument("--work", default=None, help="folder for the files (default: a temp dir)")
    ap.add_argument("--cli", default=CLI, help="the voxdag binary (default: build/release)")
    ap.add_argument("--from-json", default=None, help="only rewrite the .md of a results .json")
    ap.add_argument("--resume", action="store_true",
                    help="keep the runs already in bench/results/partition-<res>.json (saved after "
                         "every run) and do only the missing ones")
    a = ap.parse_args()
    CLI = a.cli
    if a.from_json:
        res = json.load(open(a.from_json))
        open(a.from_json[:-len(".json")] + ".md", "w").write(markdown(res))
        print(markdown(res))
        return
    work = a.work or tempfile.mkdtemp(prefix="voxdag-partbench-")
    os.makedirs(work, exist_ok=True)
    common = ["-q", "build", JUNGLE, "-r", str(a.resolution), "--codec", a.codec,
              "--memory", a.memory, "--spill-dir", work]
    out = os.path.join(ROOT, "bench/results", f"partition-{a.resolution}")
    load = os.getloadavg()
    res = {"resolution": a.resolution, "codec": a.codec, "memory": a.memory,
           "load_average_start": load, "machine": platform.node(), "cpus": os.cpu_count(),
           "runs": []}
    if a.resume and os.path.exists(out + ".json"):
        res = json.load(open(out + ".json"))
        assert res["codec"] == a.codec and res["memory"] == a.memory, "other settings in the file"

    def save():  # after every run: a long benchmark that stops keeps what it measured
        json.dump(res, open(out + ".json", "w"), indent=1)

    if "reference_digests" not in res:
        single = os.path.join(work, "single.vdag")
        s = timed([CLI] + common + ["-o", single, "--json"])
        info = json.loads(s["stdout"].strip().splitlines()[-1])
        res["single"] = {k: s[k] for k in ("wall_s", "cpu_s", "peak_rss_bytes")}
        res["voxels"] = info["voxel_count"]
        res["single_file_bytes"] = os.path.getsize(single)
        res["reference_digests"] = {t.decode(): d for t, d in section_digests(single).items()}
        os.unlink(single)
        res["load_average_after_single"] = os.getloadavg()
        save()
    reference = {t.encode(): d for t, d in res["reference_digests"].items()}
    voxels = res["voxels"]
    print(f"single: {voxels} voxels, {res['single']['wall_s']:.1f} s wall, "
          f"{res['single']['cpu_s']:.1f} s CPU, {res['single']['peak_rss_bytes'] / 2**20:.0f} MiB",
          flush=True)
    done = {(r["engine"], r["n"]) for r in res["runs"]}

    for n in [int(x) for x in a.parts.split(",")]:
        if ("parts, one after another", n) in done:
            continue
        parts, files = [], []
        for i in range(n):
            f = os.path.join(work, f"part-{i}.vdagp")
            r = timed([CLI] + common[:-4] + ["--memory", a.memory, "--spill-dir", work,
                                             "--part", f"{i}/{n}", "-o", f, "--json"])
            j = json.loads(r["stdout"].strip().splitlines()[-1])
            parts.append({"index": i, "voxels": j["voxels"], "estimated_voxels":
                          j["estimated_voxels"], "file_bytes": os.path.getsize(f),
                          **{k: r[k] for k in ("wall_s", "cpu_s", "peak_rss_bytes")}})
            files.append(f)
        merged = os.path.join(work, f"merged-{n}.vdag")
        m = timed([CLI, "-q", "merge"] + files + ["-o", merged, "--memory", a.memory,
                                                   "--spill-dir", work, "--json"])
        same = identical(reference, merged)
        part_wall = sum(p["wall_s"] for p in parts)
        run = {"engine": "parts, one after another", "n": n, "parts": parts,
               "merge": {k: m[k] for k in ("wall_s", "cpu_s", "peak_rss_bytes")},
               "bytes_moved": sum(p["file_bytes"] for p in parts),
               "merge_share": m["wall_s"] / (part_wall + m["wall_s"]),
               "identical_to_single": same}
        res["runs"].append(run)
        print(f"N={n}: parts {part_wall:.1f} s wall (max part {max(p['wall_s'] for p in parts):.1f}"
              f" s), merge {m['wall_s']:.1f} s, share {run['merge_share']:.2f}, identical {same}",
              flush=True)
        for f in files:
            os.unlink(f)
        os.unlink(merged)
        res["load_average_end"] = os.getloadavg()
        save()

    if a.mpi and (f"mpirun -np {a.mpi}", a.mpi) not in done:
        mpi_out = os.path.join(work, "mpi.vdag")
        r = timed(["mpirun", "-np", str(a.mpi), "--oversubscribe", CLI] + common +
                  ["-o", mpi_out, "--mpi", "--json"])
        j = json.loads(r["stdout"].strip().splitlines()[-1])
        res["runs"].append({"engine": f"mpirun -np {a.mpi}", "n": a.mpi,
                            "wall_s": r["wall_s"], "cpu_s_rank0_and_mpirun": r["cpu_s"],
                            "peak_rss_bytes_largest_process": r["peak_rss_bytes"],
                            "mpi": j["mpi"], "identical_to_single": identical(reference, mpi_out)})
        print(f"mpirun -np {a.mpi}: {r['wall_s']:.1f} s wall, {j['mpi']}", flush=True)
        os.unlink(mpi_out)
    res["load_average_end"] = os.getloadavg()
    save()
    open(out + ".md", "w").write(markdown(res))
    print(markdown(res))


def markdown(res):
    L = []
    r = res["resolution"]
    L.append(f"# Partitioned builds: jungle at {r}³, codec {res['codec']}, --memory {res['memory']}")
    L.append("")
    L.append(f"Machine: {res['cpus']} cores, load average "
             f"{res['load_average_start'][0]:.1f} at the start, {res['load_average_end'][0]:.1f} at "
             "the end (wall times grow with the load; CPU times and bytes are the steadier figures). "
             f"{res['voxels']:,} voxels. Single-process build: {res['single']['wall_s']:.1f} s wall, "
             f"{res['single']['cpu_s']:.1f} s CPU, peak {res['single']['peak_rss_bytes'] / 2**20:.0f}"
             " MiB.")
    L.append("")
    L.append("| run | parts | sum of part wall s | largest part wall s | sum of part CPU s | "
             "peak part MiB | merge wall s | merge CPU s | merge peak MiB | bytes moved | "
             "merge share | identical |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for run in sorted(res["runs"], key=lambda r: ("parts" not in r, r["n"])):
        if "parts" in run:
            p = run["parts"]
            L.append(f"| {run['engine']} | {run['n']} | {sum(x['wall_s'] for x in p):.1f} | "
                     f"{max(x['wall_s'] for x in p):.1f} | {sum(x['cpu_s'] for x in p):.1f} | "
                     f"{max(x['peak_rss_bytes'] for x in p) / 2**20:.0f} | "
                     f"{run['merge']['wall_s']:.1f} | {run['merge']['cpu_s']:.1f} | "
                     f"{run['merge']['peak_rss_bytes'] / 2**20:.0f} | {run['bytes_moved']:,} | "
                     f"{run['merge_share']:.2f} | {run['identical_to_single']} |")
        else:
            m = run["mpi"]
            L.append(f"| {run['engine']} | {run['n']} | {run['wall_s']:.1f} (job) | | | "
                     f"{run['peak_rss_bytes_largest_process'] / 2**20:.0f} (largest process) | "
                     f"{m['merge_seconds']:.1f} (rank 0) | | | "
                     f"{m['dag_bytes_exchanged']:,} sub-DAG + {m['color_bytes_to_rank0']:,} colors | "
                     f"{m['merge_seconds'] / m['total_seconds']:.2f} | {run['identical_to_single']} |")
    L.append("")
    L.append("Per part (voxels, estimated voxels from the binned triangles, wall s):")
    L.append("")
    for run in res["runs"]:
        if "parts" in run and run["n"] > 1:
            L.append(f"- N={run['n']}: " + ", ".join(
                f"{x['voxels']:,} ({x['estimated_voxels']:,} est.) {x['wall_s']:.1f} s"
                for x in run["parts"]))
    L.append("")
    L += projection(res)
    return "\n".join(L) + "\n"


def projection(res):
    """Projection from CPU seconds (wall times depend on the load): per-part
    fixed cost (load + bin) and voxel rate from the N=1 and largest-N runs, the merge's CPU rate,
    plus the merge's disk traffic at an assumed 1 GB/s; 4x the voxels per doubling. The merge
    reads the parts' colors in place since bench/merge_io.py's change (raw: read the parts once,
    write the output: 6 bytes per color; it was 15 with the temporary copy of the stream); a run
    measured with the older merge (res["merge_copied_stream"], the default for results without
    the key) has its merge CPU taken as it is, an upper bound of the in-place merge's."""
    runs = sorted((x for x in res["runs"] if "parts" in x), key=lambda x: x["n"])
    if not runs:
        return []
    a, b = runs[0], runs[-1]
    a_name = f"N={a['n']}"
    if len(runs) == 1:  # the single build stands for N=1 (the same work: one range, all chunks)
        a = {"n": 1, "parts": [{"cpu_s": res["single"]["cpu_s"]}]}
        a_name = "single-build"
        if b["n"] == 1:
            return []
    wa = sum(x["cpu_s"] for x in a["parts"]) / a["n"]
    wb = sum(x["cpu_s"] for x in b["parts"]) / b["n"]
    va, vb = res["voxels"] / a["n"], res["voxels"] / b["n"]
    rate = (va - vb) / max(wa - wb, 1e-9)  # voxels per CPU second of one part
    fixed = max(wa - va / rate, 0.0)
    merge_cpu = sum(x["merge"]["cpu_s"] for x in runs) / len(runs)
    merge_rate = res["voxels"] / max(merge_cpu, 1e-9)  # colors per CPU second
    disk = 1e9  # bytes per second, assumed
    traffic = 6  # bytes per color: read the parts' COLS in place (3), write the output (3), raw
    copied = res.get("merge_copied_stream", True)
    cpu_note = (" (measured with the older merge that copied the stream to a temporary file "
                "first: an upper bound of the in-place merge's CPU)" if copied else "")
    L = ["## Projection (not measured)", "",
         f"From the CPU seconds (wall times depend on the load): a part costs "
         f"{fixed:.1f} CPU s fixed (loading the mesh and binning every triangle, paid by every "
         f"part; from the {a_name} and N={b['n']} runs) plus {rate / 1e6:.2f} M voxels per CPU "
         f"second; the merge costs {merge_rate / 1e6:.0f} M colors per CPU second{cpu_note} "
         "(raw: hash-consing plus copying; vbr or bc1 would add their encoding, which a single "
         "build pays too) plus its disk traffic, taken at 1 GB/s: 6 bytes per color (the merge "
         "reads the parts' colors in place, once, while writing the output; it was 15 with the "
         "temporary copy of the stream). Voxels scale 4x per doubling "
         "of the resolution (surface), so 128K³ is 1024x and 256K³ 4096x this run's voxels. One "
         "part per machine on one core, parts in parallel (a part's own threads would divide its "
         "time by its cores); the merge on one machine. Binning grows with the triangle/chunk "
         "pairs and is taken as fixed, so the parts are optimistic at high R.", "",
         "| grid | voxels | machines R | voxels per part | part s | merge s | total s | "
         "merge share |", "|---|---|---|---|---|---|---|---|"]
    base = res["resolution"]
    for grid in (131072, 262144):
        v = res["voxels"] * (grid // base) ** 2
        for R in (16, 64, 256, 1024):
            part = fixed + v / R / rate
            merge = v / merge_rate + traffic * v / disk
            L.append(f"| {grid // 1024}K³ | {v:.3g} | {R} | {v / R:.3g} | {part:,.0f} | "
                     f"{merge:,.0f} | {part + merge:,.0f} | {merge / (part + merge):.2f} |")
    L.append("")
    L += projection_distributed(base, res["voxels"], fixed, rate, merge_rate, disk)
    L.append("")
    L.append("Disk per part (its .vdagp: 3 bytes per color plus its sub-DAG) and for the merge "
             "(the parts and the output; no temporary copy of the stream any more) follow the "
             "same 4x; at 128K³ the raw stream is ~190 GB. The merge is sequential and dominates "
             "from R = 16 on. Under --mpi the ranks now encode their own codec blocks (vbr, bc1, "
             "block; mpi_build.hpp), which the second table projects for block:lossless; what "
             "stays sequential on rank 0 is hash-consing the sub-DAGs, stitching and writing, "
             "and for raw the colors themselves (its payload is the stream).")
    return L


# block:lossless under `--mpi` with distributed encoding (bench/results/mpi-encode.md,
# merge-io.md; loaded figures, so a projection): encoding CPU per color on one core (the 16384³
# in-place merge: 77 CPU s for 974.5 M colors, hash-consing included, so an upper bound), payload
# bytes per color (3.4 bits at 16384³), and the sample and table (~256 blocks of 4096 colors, 11
# bytes each: colors and voxel codes) that the block codec gathers on rank 0 per build.
BLOCK_ENCODE_RATE = 974.5e6 / 77.0
BLOCK_PAYLOAD_BYTES = 3.4 / 8
BLOCK_SAMPLE_BYTES = 256 * 4096 * 11


def projection_distributed(base, voxels, fixed, rate, merge_rate, disk):
    """The same grids with block:lossless encoded by the ranks (mpi_build.hpp): each part also
    encodes its range (its colors / BLOCK_ENCODE_RATE), rank 0 hash-conses (the raw merge's CPU
    rate, which also copies 3 bytes per color: an upper bound) and receives and writes the
    payload (BLOCK_PAYLOAD_BYTES per color at `disk`), against rank 0 encoding every color."""
    L = ["### block:lossless with the encoding on the ranks (projection, not measured)", "",
         f"Each part adds its colors at {BLOCK_ENCODE_RATE / 1e6:.1f} M colors per CPU s (the "
         "16384³ in-place merge's rate, loaded, hash-consing included: an upper bound of the "
         "encoding's cost); rank 0 hash-conses at the raw merge's rate (an upper bound: it also "
         f"copied 3 bytes per color) and writes {BLOCK_PAYLOAD_BYTES:.3f} bytes of payload per "
         f"color at 1 GB/s; the block codec's sample ({BLOCK_SAMPLE_BYTES / 1e6:.1f} MB) and the "
         "boundary colors are a fixed cost per build. Central: rank 0 encodes every color.", "",
         "| grid | machines R | part s | rank 0 s, distributed | total s | rank 0 s, central | "
         "total s, central |", "|---|---|---|---|---|---|---|"]
    for grid in (131072, 262144):
        v = voxels * (grid // base) ** 2
        for R in (16, 64, 256, 1024):
            part = fixed + v / R / rate + v / R / BLOCK_ENCODE_RATE
            rank0 = v / merge_rate + BLOCK_PAYLOAD_BYTES * v / disk + BLOCK_SAMPLE_BYTES / disk
            central = v / BLOCK_ENCODE_RATE + 3 * v / disk
            part_c = fixed + v / R / rate
            L.append(f"| {grid // 1024}K³ | {R} | {part:,.0f} | {rank0:,.0f} | "
                     f"{part + rank0:,.0f} | {central:,.0f} | {part_c + central:,.0f} |")
    return L


if __name__ == "__main__":
    main()
