#include "voxdag/srgb.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>

namespace voxdag {
namespace {

std::array<float, 256> make_srgb_table() {
  std::array<float, 256> t{};
  for (int i = 0; i < 256; ++i) {
    const double c = i / 255.0;
    t[i] = static_cast<float>(c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
  }
  return t;
}

const std::array<float, 256> kSrgbToLinear = make_srgb_table();

// The exact encoding (IEC 61966-2-1), rounded to the nearest byte; NaN and v <= 0 give 0.
std::uint8_t linear_to_srgb_exact(float v) {
  if (!(v > 0)) return 0;
  const double c = std::min(static_cast<double>(v), 1.0);
  const double s = c <= 0.0031308 ? c * 12.92 : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
  return static_cast<std::uint8_t>(std::lround(std::clamp(s, 0.0, 1.0) * 255.0));
}

// t[k - 1] is the smallest positive float whose exact encoding is k or more, found by
// bisection over the bit patterns of the floats in (0, 1] (ordered like the integers). Since
// the encoding is monotonic, counting the thresholds <= v gives exactly linear_to_srgb_exact(v).
std::array<float, 255> make_thresholds() {
  std::array<float, 255> t{};
  const std::uint32_t one = std::bit_cast<std::uint32_t>(1.0f);
  for (int k = 1; k <= 255; ++k) {
    std::uint32_t lo = 1, hi = one;  // encode(float(hi)) >= k always holds for k <= 255
    while (lo < hi) {
      const std::uint32_t mid = lo + (hi - lo) / 2;
      if (linear_to_srgb_exact(std::bit_cast<float>(mid)) >= k) {
        hi = mid;
      } else {
        lo = mid + 1;
      }
    }
    t[k - 1] = std::bit_cast<float>(lo);
  }
  return t;
}

}  // namespace

// Per bucket [i, i + 1) / kBuckets of (0, 1), the code of its lower end: the answer is that code
// plus the thresholds inside the bucket, at most `steps` of them.
SrgbEncodeTable::SrgbEncodeTable() {
  const std::array<float, 255> t = make_thresholds();
  std::copy(t.begin(), t.end(), threshold.begin());
  std::fill(threshold.begin() + 255, threshold.end(), 2.0f);  // above every input that gets here
  for (int i = 0; i <= kBuckets; ++i) {
    const float lo = static_cast<float>(i) / kBuckets, hi = static_cast<float>(i + 1) / kBuckets;
    bucket[i] = static_cast<std::uint8_t>(std::upper_bound(t.begin(), t.end(), lo) - t.begin());
    const auto inside = std::lower_bound(t.begin(), t.end(), hi) - t.begin() - bucket[i];
    steps = std::max(steps, static_cast<int>(inside));
  }
  if (steps > kMaxSteps) std::abort();  // cannot happen: sRGB needs under 3300 codes per unit
}

// Built on first use: other files' static initializers may already encode colors.
const SrgbEncodeTable& srgb_encode_table() {
  static const SrgbEncodeTable t;
  return t;
}

float srgb_to_linear(std::uint8_t v) {
  return kSrgbToLinear[v];
}

std::uint8_t linear_to_srgb(float v) {
  return linear_to_srgb(srgb_encode_table(), v);
}

Rgb8 LinearAccumulator::mean() const {
  if (count == 0) return {};
  const double n = static_cast<double>(count);
  return {linear_to_srgb(static_cast<float>(r / n)), linear_to_srgb(static_cast<float>(g / n)),
          linear_to_srgb(static_cast<float>(b / n))};
}

}  // namespace voxdag
