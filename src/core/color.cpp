#include "voxdag/color.hpp"

#include <algorithm>
#include <array>
#include <cmath>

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

}  // namespace

float srgb_to_linear(std::uint8_t v) {
  return kSrgbToLinear[v];
}

std::uint8_t linear_to_srgb(float v) {
  const double c = std::clamp(static_cast<double>(v), 0.0, 1.0);
  const double s = c <= 0.0031308 ? c * 12.92 : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
  return static_cast<std::uint8_t>(std::lround(std::clamp(s, 0.0, 1.0) * 255.0));
}

Rgb8 LinearAccumulator::mean() const {
  if (count == 0) return {};
  const double n = static_cast<double>(count);
  return {linear_to_srgb(static_cast<float>(r / n)), linear_to_srgb(static_cast<float>(g / n)),
          linear_to_srgb(static_cast<float>(b / n))};
}

}  // namespace voxdag
