// voxdag/srgb.hpp — 8-bit sRGB colors (Rgb8) and linear-light averaging. (Named color.hpp before.)
//
// Colors are stored as 8-bit sRGB RGB. Averages (mip colors, duplicate voxels, texture filtering)
// are taken in linear light and converted back to sRGB with rounding. All functions are
// allocation-free and thread-safe.
#pragma once

#include <array>
#include <cstdint>

namespace voxdag {

struct Rgb8 {
  std::uint8_t r = 0, g = 0, b = 0;
  friend constexpr bool operator==(const Rgb8&, const Rgb8&) = default;
};
static_assert(sizeof(Rgb8) == 3);

// Linear-light value in [0, 1] of an 8-bit sRGB component (table lookup, exact IEC 61966-2-1).
float srgb_to_linear(std::uint8_t v);

// Nearest 8-bit sRGB component of a linear-light value; inputs are clamped to [0, 1] (NaN gives
// 0). Exactly the rounded IEC 61966-2-1 encoding, computed without pow: a bucket table gives
// the code near v, then the thresholds where the result changes (found once, on first use)
// settle it.
std::uint8_t linear_to_srgb(float v);

// The tables behind linear_to_srgb, for loops that encode many values: take the table once,
// then linear_to_srgb(table, v) is inline. threshold[k - 1] is the smallest float whose
// encoding is k or more (padded with 2.0 past 255); bucket[i] the encoding of i / kBuckets;
// steps the most thresholds inside one bucket (1 at 8192 buckets, checked when built).
struct SrgbEncodeTable {
  static constexpr int kBuckets = 8192;
  static constexpr int kMaxSteps = 4;
  std::array<float, 255 + kMaxSteps> threshold{};
  std::array<std::uint8_t, kBuckets + 1> bucket{};
  int steps = 0;
  SrgbEncodeTable();
};
// Built on first use (thread-safe).
const SrgbEncodeTable& srgb_encode_table();
// linear_to_srgb(v), with the table at hand: the bucket's code, then a branch-free step over
// each threshold the bucket may hold.
inline std::uint8_t linear_to_srgb(const SrgbEncodeTable& t, float v) {
  if (!(v > 0)) return 0;  // also NaN
  if (v >= 1) return 255;
  unsigned k = t.bucket[static_cast<int>(v * SrgbEncodeTable::kBuckets)];
  for (int s = 0; s < t.steps; ++s) k += v >= t.threshold[k] ? 1u : 0u;
  return static_cast<std::uint8_t>(k);
}

// Accumulates colors in linear light; mean() converts back to sRGB. Sums are in double, so
// billions of additions stay exact enough for 8-bit output.
struct LinearAccumulator {
  double r = 0, g = 0, b = 0;
  std::uint64_t count = 0;

  void add(Rgb8 c) {
    r += srgb_to_linear(c.r);
    g += srgb_to_linear(c.g);
    b += srgb_to_linear(c.b);
    ++count;
  }
  void add(const LinearAccumulator& o) {
    r += o.r;
    g += o.g;
    b += o.b;
    count += o.count;
  }
  // Mean color in sRGB; black when nothing was added.
  Rgb8 mean() const;
};

}  // namespace voxdag
