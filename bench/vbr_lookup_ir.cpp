// voxdag_vbr_lookup_ir — N random lookups of a stored color payload, for callgrind.
//
//   valgrind --tool=callgrind --toggle-collect='*lookup_loop*' \
//     voxdag_vbr_lookup_ir CODEC PAYLOAD.bin COUNT [N]
//
// Opens PAYLOAD.bin (written by `voxdag_vbr_bits --dump`) of COUNT colors with CODEC (raw, vbr,
// bc1) and looks up N (default 1 Mi) uniformly random slots (a fixed sequence) in an out-of-line
// loop: the collected instructions over N are the instructions per random lookup, exact whatever
// the load. Links the core component only.
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include <fmt/format.h>

#include "voxdag/color_stream.hpp"
#include "voxdag/io.hpp"

#include "bench_util.hpp"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fputs("usage: voxdag_vbr_lookup_ir CODEC PAYLOAD.bin COUNT [N]\n", stderr);
    return 2;
  }
  const std::uint64_t count = std::strtoull(argv[3], nullptr, 10);
  const std::size_t n = argc > 4 ? std::strtoull(argv[4], nullptr, 10) : std::size_t(1) << 20;
  auto codec = voxdag::find_codec(argv[1]);
  auto bytes = voxdag::read_file_bytes(argv[2]);
  if (!codec || !bytes || count == 0) {
    std::fputs("cannot read the codec or the payload (or COUNT is 0)\n", stderr);
    return 1;
  }
  auto dec = (*codec)->open(*bytes, count);
  if (!dec) {
    fmt::print(stderr, "{}\n", dec.error().to_string());
    return 1;
  }
  std::mt19937_64 rng(12345);
  std::vector<std::uint64_t> order(n);
  for (auto& i : order) i = rng() % count;
  fmt::print("{} lookups, sink {}\n", n, voxdag::bench::lookup_loop(**dec, order));
  return 0;
}
