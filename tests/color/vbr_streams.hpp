// Streams, a bit reader and an error measure shared by the vbr tests (vbr_test.cpp,
// vbr_v2_test.cpp, vbr_v3_test.cpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "voxdag/color_stream.hpp"

namespace voxdag::test {

// ---- streams ------------------------------------------------------------------------------------

inline Rgb8 clamp_rgb(double r, double g, double b) {
  auto c = [](double v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0l, 255l)); };
  return {c(r), c(g), c(b)};
}

// Runs of constants, linear ramps, noisy ramps and noise, like surfaces in Morton order.
inline std::vector<Rgb8> structured_stream(std::uint32_t seed, std::size_t n) {
  std::mt19937 rng(seed);
  std::vector<Rgb8> out;
  out.reserve(n);
  auto u = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  while (out.size() < n) {
    const int kind = u(0, 4);
    const std::size_t len = std::min<std::size_t>(n - out.size(), u(1, kind == 0 ? 3000 : 400));
    const double a[3] = {double(u(0, 255)), double(u(0, 255)), double(u(0, 255))};
    const double b[3] = {double(u(0, 255)), double(u(0, 255)), double(u(0, 255))};
    const int noise = kind == 2 ? u(1, 12) : kind == 4 ? 0 : 0;
    for (std::size_t i = 0; i < len; ++i) {
      const double t = len > 1 ? double(i) / double(len - 1) : 0.0;
      if (kind == 0) {
        out.push_back(clamp_rgb(a[0], a[1], a[2]));
      } else if (kind == 3) {
        out.push_back(
            Rgb8{std::uint8_t(u(0, 255)), std::uint8_t(u(0, 255)), std::uint8_t(u(0, 255))});
      } else if (kind == 4) {
        // Small jitter around one color: near-constant surfaces.
        out.push_back(clamp_rgb(a[0] + u(-3, 3), a[1] + u(-3, 3), a[2] + u(-3, 3)));
      } else {
        out.push_back(clamp_rgb(a[0] + t * (b[0] - a[0]) + (noise ? u(-noise, noise) : 0),
                                a[1] + t * (b[1] - a[1]) + (noise ? u(-noise, noise) : 0),
                                a[2] + t * (b[2] - a[2]) + (noise ? u(-noise, noise) : 0)));
      }
    }
  }
  return out;
}

// Slow gradients with a little noise: the smooth surfaces where blotches show.
inline std::vector<Rgb8> smooth_stream(std::uint32_t seed, std::size_t n) {
  std::mt19937 rng(seed);
  std::vector<Rgb8> out;
  double c[3] = {128, 128, 128}, v[3] = {0, 0, 0};
  std::uniform_real_distribution<double> u(-0.05, 0.05);
  std::uniform_int_distribution<int> noise(-1, 1);
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      v[k] = std::clamp(v[k] + u(rng), -0.6, 0.6);
      c[k] = std::clamp(c[k] + v[k], 0.0, 255.0);
    }
    out.push_back(clamp_rgb(c[0] + noise(rng), c[1] + noise(rng), c[2] + noise(rng)));
  }
  return out;
}

inline std::vector<Rgb8> random_stream(std::uint32_t seed, std::size_t n) {
  std::mt19937 rng(seed);
  std::vector<Rgb8> out(n);
  for (Rgb8& c : out) {
    const std::uint32_t v = rng();
    c = {std::uint8_t(v), std::uint8_t(v >> 8), std::uint8_t(v >> 16)};
  }
  return out;
}

// The n (<= 64) bits of `p` at bit `pos`, LSB first, one bit at a time (the reference decoders'
// bit reader; throws std::out_of_range past the end).
inline std::uint64_t read_bits_lsb(const std::vector<std::uint8_t>& p, std::uint64_t pos, int n) {
  std::uint64_t v = 0;
  for (int k = 0; k < n; ++k) {
    const std::uint64_t bit = pos + k;
    v |= std::uint64_t((p.at(bit / 8) >> (bit % 8)) & 1) << k;
  }
  return v;
}

// Euclidean RGB distance, channels on a 0-1 scale.
inline double euclid01(Rgb8 a, Rgb8 b) {
  const double dr = a.r - b.r, dg = a.g - b.g, db = a.b - b.b;
  return std::sqrt(dr * dr + dg * dg + db * db) / 255.0;
}

}  // namespace voxdag::test
