// voxdag_bench_lookup: the C++ side of the Python module's rate targets (bench/python_rates.py).
//
//   voxdag_bench_lookup FILE.vdag COORDS.bin [--runs 5] [--json OUT]
//
// COORDS.bin holds N x 3 little-endian int64 coordinates (numpy's tofile of an (N, 3) int64
// array). Times, on those coordinates, a loop of Scene::color (the one-point C++ lookup) and
// lookup_colors (the batch call the Python module makes), and streaming every voxel with
// Dag::for_each_voxel + ColorDecoder::at and with VoxelCursor in pieces of 2^20. Prints the
// medians over --runs runs as JSON (rates in millions per second).
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bench_util.hpp"
#include "voxdag/batch.hpp"
#include "voxdag/io.hpp"
#include "voxdag/scene.hpp"

using namespace voxdag;

namespace {

template <class F>
double median_seconds(int runs, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < runs; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return bench::median(t);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    fmt::print(stderr, "usage: voxdag_bench_lookup FILE.vdag COORDS.bin [--runs N] [--json OUT]\n");
    return 2;
  }
  int runs = 5;
  std::string json_out;
  for (int i = 3; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--runs")) runs = std::max(1, std::atoi(argv[i + 1]));
    if (!std::strcmp(argv[i], "--json")) json_out = argv[i + 1];
  }
  auto scene = Scene::open(argv[1]);
  if (!scene) {
    fmt::print(stderr, "{}\n", scene.error().to_string());
    return 1;
  }
  auto bytes = read_file_bytes(argv[2]);
  if (!bytes || bytes->size() % 24 != 0) {
    fmt::print(stderr, "{}: cannot read N x 3 int64 coordinates\n", argv[2]);
    return 1;
  }
  std::vector<std::int64_t> xyz(bytes->size() / 8);
  std::memcpy(xyz.data(), bytes->data(), bytes->size());
  const std::size_t n = xyz.size() / 3;
  std::vector<Rgb8> colors(n);
  std::vector<std::uint8_t> occupied(n);

  std::uint64_t found_loop = 0;
  const double t_loop = median_seconds(runs, [&] {
    found_loop = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const auto c = scene->color(static_cast<std::uint32_t>(xyz[3 * i]),
                                  static_cast<std::uint32_t>(xyz[3 * i + 1]),
                                  static_cast<std::uint32_t>(xyz[3 * i + 2]));
      occupied[i] = c.has_value();
      colors[i] = c.value_or(Rgb8{});
      found_loop += c.has_value();
    }
  });
  std::uint64_t found_batch = 0;
  const double t_batch = median_seconds(runs, [&] {
    found_batch =
        *lookup_colors(*scene, std::span<const std::int64_t>(xyz), std::nullopt, colors, occupied);
  });

  const std::uint64_t voxels = scene->dag().voxel_count();
  std::uint64_t sum = 0;
  const double t_each = median_seconds(runs, [&] {
    scene->dag().for_each_voxel([&](std::uint64_t code, std::uint64_t slot) {
      const Rgb8 c = scene->colors().at(slot);
      sum += code + c.r;
    });
  });
  constexpr std::size_t kChunk = std::size_t{1} << 20;
  std::vector<std::uint32_t> pxyz(3 * kChunk);
  std::vector<Rgb8> pcol(kChunk);
  const double t_cursor = median_seconds(runs, [&] {
    VoxelCursor cursor(*scene);
    while (const std::size_t got = cursor.next(kChunk, pxyz, pcol)) sum += pxyz[0] + got;
  });

  const nlohmann::json j{{"file", argv[1]},
                         {"codec", scene->codec()},
                         {"index", std::string(index_variant_name(scene->dag().index_variant()))},
                         {"mips", scene->dag().mips()},
                         {"lookups", n},
                         {"found", found_loop},
                         {"found_batch", found_batch},
                         {"runs", runs},
                         {"scene_color_mlookups_per_s", n / t_loop / 1e6},
                         {"lookup_colors_mlookups_per_s", n / t_batch / 1e6},
                         {"voxels", voxels},
                         {"for_each_voxel_mvoxels_per_s", voxels / t_each / 1e6},
                         {"voxel_cursor_mvoxels_per_s", voxels / t_cursor / 1e6},
                         {"checksum", sum % 1000}};
  fmt::print("{}\n", j.dump());
  if (!json_out.empty()) std::ofstream(json_out) << j.dump(2) << "\n";
  return found_loop == found_batch ? 0 : 1;
}
