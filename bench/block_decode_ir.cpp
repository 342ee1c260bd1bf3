// voxdag_block_decode_ir — decodes a .vdag's whole color stream (decode(0, all)), or looks up
// bench_codecs' random or coherent slot orders through at(), in out-of-line loops, for callgrind:
//
//   valgrind --tool=callgrind --toggle-collect='*decode_all*' \
//     voxdag_block_decode_ir FILE.vdag [RUNS]
//   valgrind --tool=callgrind --toggle-collect='*lookup_all*' \
//     voxdag_block_decode_ir FILE.vdag 1 random|coherent [LOOKUPS]
//
// LOOKUPS (random only, default 2^20): how many uniform slots to look up (big blocks: a miss
// decodes a whole block, so 2^20 of them take minutes).
//
// With a block-coded file the collected instructions over the color count (lookup count) are
// the instructions per decoded color (per lookup), exact whatever the load. Also prints the CPU
// time per run (loaded machine: read ratios) and, decoding, a hash of the decoded colors.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "voxdag/scene.hpp"

namespace {
double cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}
}  // namespace

// Out of line so that callgrind can collect exactly this call.
[[gnu::noinline]] std::uint64_t decode_all(const voxdag::ColorDecoder& dec,
                                           std::vector<voxdag::Rgb8>& out) {
  dec.decode(0, out);
  return out.empty() ? 0 : out[out.size() / 2].g;
}

// FNV-1a of every decoded byte: equal hashes across builds show bit-identical decodes.
std::uint64_t hash_colors(const std::vector<voxdag::Rgb8>& c) {
  std::uint64_t h = 1469598103934665603ull;
  for (const voxdag::Rgb8& x : c)
    for (const std::uint8_t b : {x.r, x.g, x.b}) h = (h ^ b) * 1099511628211ull;
  return h;
}

// Lookups through at() (the per-thread cache): `order` in turn. Out of line for callgrind.
[[gnu::noinline]] std::uint64_t lookup_all(const voxdag::ColorDecoder& dec,
                                           const std::vector<std::uint64_t>& order) {
  std::uint64_t sink = 0;
  for (const std::uint64_t i : order) sink += dec.at(i).g;
  return sink;
}

// bench_codecs' lookup orders: "random", `random_count` uniform slots (1M by default);
// "coherent", 4096 walks of 256 steps of -8..+8 slots from a random start.
std::vector<std::uint64_t> lookup_order(const std::string& kind, std::uint64_t count,
                                        std::uint64_t random_count) {
  std::mt19937_64 rng(12345);
  std::vector<std::uint64_t> order;
  if (kind == "random") {
    for (std::uint64_t k = 0; k < random_count; ++k) order.push_back(rng() % count);
    return order;
  }
  for (int w = 0; w < 4096; ++w) {
    std::int64_t i = static_cast<std::int64_t>(rng() % count);
    for (int k = 0; k < 256; ++k) {
      i = std::clamp<std::int64_t>(i + static_cast<std::int64_t>(rng() % 17) - 8, 0,
                                   static_cast<std::int64_t>(count) - 1);
      order.push_back(static_cast<std::uint64_t>(i));
    }
  }
  return order;
}

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs("usage: voxdag_block_decode_ir FILE.vdag [RUNS [random|coherent [LOOKUPS]]]\n",
               stderr);
    return 2;
  }
  const int runs = argc > 2 ? std::atoi(argv[2]) : 1;
  const std::string lookups = argc > 3 ? argv[3] : "";
  auto scene = voxdag::Scene::open(argv[1]);
  if (!scene) {
    fmt::print(stderr, "{}\n", scene.error().to_string());
    return 1;
  }
  const voxdag::ColorDecoder& dec = scene->colors();
  if (!lookups.empty()) {  // LOOKUPS: random or coherent, through at()
    const std::uint64_t random_count = argc > 4 ? std::strtoull(argv[4], nullptr, 10) : 1u << 20;
    const auto order = lookup_order(lookups, dec.size(), random_count);
    for (int r = 0; r < runs; ++r) {
      const double t0 = cpu_seconds();
      const std::uint64_t sink = lookup_all(dec, order);
      const double t = cpu_seconds() - t0;
      fmt::print("{} {} lookups, {:.3f} s CPU, {:.2f} M lookups/s, sink {}\n", order.size(),
                 lookups, t, static_cast<double>(order.size()) / t * 1e-6, sink);
    }
    return 0;
  }
  std::vector<voxdag::Rgb8> out(dec.size());
  for (int r = 0; r < runs; ++r) {
    const double t0 = cpu_seconds();
    const std::uint64_t sink = decode_all(dec, out);
    const double t = cpu_seconds() - t0;
    fmt::print("{} colors, {:.3f} s CPU, {:.1f} M colors/s, sink {}, hash {:016x}\n", out.size(), t,
               static_cast<double>(out.size()) / t * 1e-6, sink, hash_colors(out));
  }
  return 0;
}
