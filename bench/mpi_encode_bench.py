#!/usr/bin/env python3
"""Distributed encoding under MPI (issue 18): `mpirun -np R voxdag build --mpi` of the jungle with
each rank encoding the codec blocks of its range (rank 0 stitching), against the same run with
VOXDAG_MPI_CENTRAL_ENCODE=1 (every color sent to rank 0, encoded there), in the same script.

Per run: wall seconds, CPU seconds of every rank (getrusage, --json), bytes the encoding
exchanged (boundary colors and codes, the block codec's sample and table, the payloads to rank 0)
against the colors sent to rank 0 by the central encoding, per color; and whether the two files
are byte-identical (every section but META). Writes bench/results/mpi-encode.{json,md}.

  python3 bench/mpi_encode_bench.py --resolutions 1024,2048 --codecs block:lossless,vbr --ranks 2
"""
import argparse, json, os, sys, tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from partition_bench import CLI, ENV, JUNGLE, section_digests, timed  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(res, codec, ranks, central, out):
    env = ["-x", "VOXDAG_MPI_CENTRAL_ENCODE"]
    ENV["VOXDAG_MPI_CENTRAL_ENCODE"] = "1" if central else "0"  # timed() runs with ENV
    t = timed(["mpirun", "-np", str(ranks), "--oversubscribe"] + env +
              [CLI, "-q", "build", JUNGLE, "-r", str(res), "--codec", codec, "-o", out, "--mpi",
               "--json"])
    j = json.loads([l for l in t["stdout"].splitlines() if l.startswith("{")][-1])
    m = j["mpi"]
    colors = j["color_count"]
    moved = m["encode_bytes_exchanged"] + m["color_bytes_to_rank0"]
    return {"resolution": res, "codec": codec, "ranks": ranks,
            "encoding": "central" if central else "distributed", "colors": colors,
            "wall_s": t["wall_s"], "cpu_s_per_rank": m["cpu_seconds_per_rank"],
            "encode_cpu_s_per_rank": m.get("encode_cpu_seconds_per_rank"),
            "encode_bytes": m["encode_bytes_exchanged"], "colors_to_rank0_bytes":
            m["color_bytes_to_rank0"], "bytes_per_color": moved / max(colors, 1),
            "dag_bytes": m["dag_bytes_exchanged"], "file_bytes": os.path.getsize(out)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolutions", default="1024,2048")
    ap.add_argument("--codecs", default="block:lossless,vbr")
    ap.add_argument("--ranks", default="2")
    ap.add_argument("--dir", default="/work/tmp/parts3/bench")
    ap.add_argument("--out", default="bench/results/mpi-encode", help="results path, no suffix")
    a = ap.parse_args()
    os.makedirs(a.dir, exist_ok=True)
    rows = []
    load = os.getloadavg()
    for res in map(int, a.resolutions.split(",")):
        for codec in a.codecs.split(","):
            for ranks in map(int, a.ranks.split(",")):
                outs = {}
                for central in (False, True):
                    out = os.path.join(a.dir, f"{res}-{ranks}-{'c' if central else 'd'}.vdag")
                    r = run(res, codec, ranks, central, out)
                    outs[central] = section_digests(out)
                    os.unlink(out)
                    rows.append(r)
                    print(json.dumps(r), flush=True)
                same = outs[False] == {**outs[True], b"META": outs[False][b"META"]}
                rows[-1]["identical"] = rows[-2]["identical"] = same
    res_json = {"load_before": load, "load_after": os.getloadavg(), "rows": rows}
    base = os.path.join(ROOT, a.out)
    with open(base + ".json", "w") as f:
        json.dump(res_json, f, indent=1)
    L = ["# Distributed encoding under MPI: jungle, `mpirun -np R voxdag build --mpi`", "",
         f"Load average {load[0]:.1f} before, {os.getloadavg()[0]:.1f} after (loaded machine: "
         "wall and CPU seconds are not idle figures; bytes are exact). `central`: "
         "VOXDAG_MPI_CENTRAL_ENCODE=1, the colors sent to rank 0 and encoded there.", "",
         "| grid | codec | R | encoding | colors | wall s | CPU s per rank | bytes moved for the "
         "colors | per color | identical |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        moved = r["encode_bytes"] + r["colors_to_rank0_bytes"]
        L.append(f"| {r['resolution']}³ | {r['codec']} | {r['ranks']} | {r['encoding']} | "
                 f"{r['colors']:,} | {r['wall_s']:.1f} | "
                 f"{' / '.join(f'{c:.1f}' for c in r['cpu_s_per_rank'])} | {moved:,} | "
                 f"{r['bytes_per_color']:.3f} | {'yes' if r.get('identical') else 'NO'} |")
    with open(base + ".md", "w") as f:
        f.write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
