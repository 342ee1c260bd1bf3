// voxdag_block_decode_ir — decodes a .vdag's whole color stream (decode(0, all)) and then does a
// coherent walk of lookups, in out-of-line loops, for callgrind:
//
//   valgrind --tool=callgrind --toggle-collect='*decode_all*' voxdag_block_decode_ir FILE.vdag
//   [RUNS]
//
// With a block-coded file the collected instructions over the color count are the instructions
// per decoded color (exact whatever the load). Also prints the CPU time per run (loaded machine:
// read ratios) and a hash of the decoded colors.
#include <cstdio>
#include <cstdlib>
#include <ctime>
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

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs("usage: voxdag_block_decode_ir FILE.vdag [RUNS]\n", stderr);
    return 2;
  }
  const int runs = argc > 2 ? std::atoi(argv[2]) : 1;
  auto scene = voxdag::Scene::open(argv[1]);
  if (!scene) {
    fmt::print(stderr, "{}\n", scene.error().to_string());
    return 1;
  }
  const voxdag::ColorDecoder& dec = scene->colors();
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
