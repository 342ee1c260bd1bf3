// Helpers shared by the benchmark programs (bench_*.cpp).
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "voxdag/camera.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/io.hpp"
#include "voxdag/render.hpp"

namespace voxdag::bench {

// The median of the samples (the upper middle one of an even count); 0 when there are none.
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

// Wall seconds of one call of f().
template <class F>
double time_s(F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// j as indented JSON text written to `path` (atomically: temp file + rename); false after
// printing the error on stderr.
inline bool write_json(const std::string& path, const nlohmann::json& j) {
  const std::string text = j.dump(2) + "\n";
  auto w = write_file_atomic(
      path, std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
  if (!w) fmt::print(stderr, "{}\n", w.error().to_string());
  return static_cast<bool>(w);
}

// dec.at(i) for every i of `order`, folded into a checksum so the calls cannot be dropped (out
// of line so that callgrind can count it alone).
[[gnu::noinline]] inline std::uint64_t lookup_loop(const ColorDecoder& dec,
                                                   const std::vector<std::uint64_t>& order) {
  std::uint64_t sink = 0;
  for (std::uint64_t i : order) {
    const Rgb8 c = dec.at(i);
    sink += c.r ^ c.g ^ c.b;
  }
  return sink;
}

// Whether two traces gave the same hit, field for field (t compared exactly).
inline bool same_hit(const RayHit& a, const RayHit& b) {
  return a.hit == b.hit && a.axis == b.axis && a.normal == b.normal && a.level == b.level &&
         a.x == b.x && a.y == b.y && a.z == b.z && a.t == b.t && a.slot == b.slot;
}

// The benchmarks' "close" view: the iso camera moved to 30 % of its distance from the target.
inline Camera close_camera(Camera iso) {
  for (int a = 0; a < 3; ++a) iso.eye[a] = iso.target[a] + 0.3 * (iso.eye[a] - iso.target[a]);
  return iso;
}

}  // namespace voxdag::bench
