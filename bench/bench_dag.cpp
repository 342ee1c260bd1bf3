// voxdag_bench_dag — DAG build throughput, peak memory, size and color-lookup speed of both index
// variants, on the built-in demo scene at several resolutions and on any files given.
//
// Usage: voxdag_bench_dag [--runs N] [--json OUT.json] [--demo 256,512,1024] [FILE ...]
// Every figure is the median of N runs (default 5) in this process; build memory is the peak RSS
// of a forked child that does one build minus its resident size at the fork (what the build
// adds, the input voxel set excluded).
#include <malloc.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "voxdag/dag.hpp"
#include "voxdag/import.hpp"
#include "voxdag/io.hpp"
#include "voxdag/scene.hpp"

#include "bench_util.hpp"

namespace {

using namespace voxdag;
using Clock = std::chrono::steady_clock;

using bench::median;

using bench::time_s;

// Memory a build adds at its peak (bytes): the peak RSS of a forked child that builds the DAG
// once, less the resident size it started with (the parent's, shared at fork).
std::uint64_t build_peak_rss(const VoxelSet& v, const DagBuildSettings& s) {
  malloc_trim(0);  // return freed heap pages, so the child's growth is its own
  const std::uint64_t base = current_rss_bytes();
  const pid_t pid = fork();
  if (pid == 0) {
    auto dag = Dag::build(v, s);
    _exit(dag ? 0 : 1);
  }
  int status = 0;
  rusage u{};
  wait4(pid, &status, 0, &u);
  const std::uint64_t peak = static_cast<std::uint64_t>(u.ru_maxrss) * 1024;
  return peak > base ? peak - base : 0;
}

struct Queries {
  std::vector<Coord3> random, coherent;
};

Queries make_queries(const VoxelSet& v, std::size_t n) {
  Queries q;
  std::mt19937_64 rng(42);
  for (std::size_t i = 0; i < n; ++i) q.random.push_back(morton_decode3(v.codes[rng() % v.size()]));
  const std::size_t start = v.size() > n ? rng() % (v.size() - n) : 0;
  for (std::size_t i = 0; i < n; ++i)
    q.coherent.push_back(morton_decode3(v.codes[(start + i) % v.size()]));
  return q;
}

double lookups_per_s(const Dag& dag, const std::vector<Coord3>& qs, int runs, std::uint64_t& sink) {
  std::vector<double> t;
  for (int r = 0; r < runs; ++r) {
    t.push_back(time_s([&] {
      for (const Coord3& c : qs) sink += dag.voxel_index(c.x, c.y, c.z).value_or(0);
    }));
  }
  return static_cast<double>(qs.size()) / median(t);
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 5;
  std::string json_path;
  std::vector<std::uint32_t> demo = {256, 512, 1024};
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) {
      runs = std::max(1, std::stoi(argv[++i]));
    } else if (a == "--json" && i + 1 < argc) {
      json_path = argv[++i];
    } else if (a == "--demo" && i + 1 < argc) {
      demo.clear();
      std::string list = argv[++i];
      for (std::size_t p = 0; p < list.size();) {
        const std::size_t q = std::min(list.find(',', p), list.size());
        if (q > p) demo.push_back(static_cast<std::uint32_t>(std::stoul(list.substr(p, q - p))));
        p = q + 1;
      }
    } else if (a == "--help" || a == "-h") {
      fmt::print(
          "usage: voxdag_bench_dag [--runs N] [--json OUT.json] [--demo 256,512] [FILE ...]\n");
      return 0;
    } else {
      files.push_back(a);
    }
  }

  struct Scene {
    std::string name;
    VoxelSet voxels;
  };
  std::vector<Scene> scenes;
  for (std::uint32_t r : demo) {
    scenes.push_back(
        {fmt::format("demo-{}", r), demo_voxels(static_cast<std::uint32_t>(std::countr_zero(r)))});
  }
  for (const auto& f : files) {
    auto v = load_voxels(f, BuildSettings{});
    if (!v) {
      fmt::print(stderr, "skipping {}: {}\n", f, v.error().to_string());
      continue;
    }
    scenes.push_back({std::filesystem::path(f).filename().string(), std::move(*v)});
  }

  nlohmann::json out = nlohmann::json::array();
  std::uint64_t sink = 0;
  fmt::print("{:<18} {:>6} {:>10} {:>7} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9}\n", "scene", "grid",
             "voxels", "index", "nodes", "DAG KiB", "bits/vox", "Mvox/s", "+MiB", "rand M/s");
  fmt::print("{:<18} {:>6} {:>10} {:>7} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9}\n", "", "", "", "", "",
             "", "", "build", "build", "coh M/s");
  for (const Scene& s : scenes) {
    const Queries q = make_queries(s.voxels, 1 << 20);
    for (IndexVariant index : {IndexVariant::kCounts, IndexVariant::kPrefix}) {
      for (bool mips : {false, true}) {
        DagBuildSettings ds;
        ds.index = index;
        ds.mips = mips;
        std::vector<double> t;
        const std::uint64_t rss = build_peak_rss(s.voxels, ds);
        Result<Dag> dag = Dag::build(s.voxels, ds);  // warm-up
        for (int r = 0; r < runs; ++r) t.push_back(time_s([&] { dag = Dag::build(s.voxels, ds); }));
        const double build_s = median(t);
        const double rnd = lookups_per_s(*dag, q.random, runs, sink);
        const double coh = lookups_per_s(*dag, q.coherent, runs, sink);
        const double bpv = 8.0 * static_cast<double>(dag->byte_size()) / s.voxels.size();
        const std::string label =
            fmt::format("{}{}", index_variant_name(index), mips ? "+mip" : "");
        fmt::print("{:<18} {:>6} {:>10} {:>7} {:>9} {:>9.1f} {:>9.3f} {:>8.1f} {:>9.1f} {:>9.2f}\n",
                   s.name, s.voxels.resolution(), s.voxels.size(), label, dag->node_count(),
                   dag->byte_size() / 1024.0, bpv, s.voxels.size() / build_s / 1e6,
                   rss / (1024.0 * 1024), rnd / 1e6);
        fmt::print("{:<18} {:>6} {:>10} {:>7} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9.2f}\n", "", "", "",
                   "", "", "", "", "", "", coh / 1e6);
        out.push_back({{"scene", s.name},
                       {"resolution", s.voxels.resolution()},
                       {"voxels", s.voxels.size()},
                       {"index", index_variant_name(index)},
                       {"mips", mips},
                       {"nodes", dag->node_count()},
                       {"nodes_per_level", dag->nodes_per_level()},
                       {"dag_bytes", dag->byte_size()},
                       {"bits_per_voxel", bpv},
                       {"build_seconds_median", build_s},
                       {"build_voxels_per_s", s.voxels.size() / build_s},
                       {"build_added_peak_rss_bytes", rss},
                       {"random_lookups_per_s", rnd},
                       {"coherent_lookups_per_s", coh},
                       {"runs", runs}});
      }
    }
  }
  if (!json_path.empty()) {
    const std::string text = out.dump(2) + "\n";
    auto w = write_file_atomic(json_path,
                               {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
    if (!w) {
      fmt::print(stderr, "error: {}\n", w.error().to_string());
      return 1;
    }
    fmt::print("wrote {}\n", json_path);
  }
  return sink == 42 ? 2 : 0;  // keeps the lookups from being optimized away
}
