// voxdag_vbr_lookup_ir — N random lookups of a stored color payload, for callgrind and wall time.
//
//   valgrind --tool=callgrind --toggle-collect='*lookup_loop*' \
//     voxdag_vbr_lookup_ir CODEC PAYLOAD.bin COUNT [N] [--many]
//   voxdag_vbr_lookup_ir CODEC PAYLOAD.bin COUNT [N] --time RUNS
//
// Opens PAYLOAD.bin (written by `voxdag_vbr_bits --dump`) of COUNT colors with CODEC (raw, vbr,
// bc1) and looks up N (default 1 Mi) uniformly random slots (a fixed sequence) in an out-of-line
// loop: the collected instructions over N are the instructions per random lookup, exact whatever
// the load. --many looks them up through ColorDecoder::at_many, 4096 slots per call (the
// collected function is then many_lookup_loop). --time RUNS times both loops RUNS times each,
// alternating, and prints the median rates in M lookups/s on one thread, per wall second and per
// CPU second of the thread (the loops only: not the file read, open or slot generation). Links the
// core component only.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <random>
#include <vector>

#include <fmt/format.h>

#include "voxdag/color_stream.hpp"
#include "voxdag/io.hpp"

#include "bench_util.hpp"

namespace {

// CPU seconds of this thread (a loaded machine deschedules it: its lookups per CPU second are
// nearer the idle per-core rate than the wall clock's, caches shared with other processes aside).
double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// The slots of `order` through at_many, 4096 per call, folded into a checksum as lookup_loop.
[[gnu::noinline]] std::uint64_t many_lookup_loop(const voxdag::ColorDecoder& dec,
                                                 const std::vector<std::uint64_t>& order) {
  constexpr std::size_t kBatch = 4096;
  std::vector<voxdag::Rgb8> out(kBatch);
  std::uint64_t sink = 0;
  for (std::size_t first = 0; first < order.size(); first += kBatch) {
    const std::size_t n = std::min(kBatch, order.size() - first);
    dec.at_many(std::span(order).subspan(first, n), std::span(out).first(n));
    for (std::size_t k = 0; k < n; ++k) sink += out[k].r ^ out[k].g ^ out[k].b;
  }
  return sink;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fputs("usage: voxdag_vbr_lookup_ir CODEC PAYLOAD.bin COUNT [N] [--many] [--time RUNS]\n",
               stderr);
    return 2;
  }
  const std::uint64_t count = std::strtoull(argv[3], nullptr, 10);
  std::size_t n = std::size_t(1) << 20;
  bool many = false;
  int runs = 0;
  for (int a = 4; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--many"))
      many = true;
    else if (!std::strcmp(argv[a], "--time") && a + 1 < argc)
      runs = std::max(1, std::atoi(argv[++a]));
    else
      n = std::strtoull(argv[a], nullptr, 10);
  }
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
  if (runs == 0) {
    const std::uint64_t sink =
        many ? many_lookup_loop(**dec, order) : voxdag::bench::lookup_loop(**dec, order);
    fmt::print("{} lookups, sink {}\n", n, sink);
    return 0;
  }
  std::vector<double> one, batch, one_cpu, batch_cpu;
  std::uint64_t s1 = 0, s2 = 0;
  for (int r = 0; r < runs; ++r) {
    double c0 = thread_cpu_s();
    one.push_back(voxdag::bench::time_s([&] { s1 = voxdag::bench::lookup_loop(**dec, order); }));
    double c1 = thread_cpu_s();
    one_cpu.push_back(c1 - c0);
    batch.push_back(voxdag::bench::time_s([&] { s2 = many_lookup_loop(**dec, order); }));
    batch_cpu.push_back(thread_cpu_s() - c1);
  }
  if (s1 != s2) {
    fmt::print(stderr, "at() and at_many() disagree (checksums {} and {})\n", s1, s2);
    return 1;
  }
  const double m = double(n) * 1e-6;
  fmt::print(
      "{} {}: {} lookups x {} runs, medians in M/s, wall (per CPU second): at() {:.1f} ({:.1f}), "
      "at_many() {:.1f} ({:.1f})\n",
      argv[1], argv[2], n, runs, m / voxdag::bench::median(one), m / voxdag::bench::median(one_cpu),
      m / voxdag::bench::median(batch), m / voxdag::bench::median(batch_cpu));
  return 0;
}
