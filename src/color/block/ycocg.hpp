// ycocg.hpp (private) — the block codec's color space: RGB8 <-> YCoCg in floats (lossy mode).
//
// Y = (R+2G+B)/4, Co = (R−B)/2, Cg = (2G−R−B)/4 and its exact inverse, rounded to the nearest
// integer and clamped to [0, 255] on the way back. Pure inline functions; thread-safe.
#pragma once

#include <cmath>
#include <cstdint>

#include "block_transform.hpp"  // Vec3f
#include "voxdag/srgb.hpp"      // Rgb8

namespace voxdag::block {

// The color's Y, Co, Cg.
inline Vec3f to_ycocg(Rgb8 c) {
  const float r = c.r, g = c.g, b = c.b;
  return {(r + 2 * g + b) * 0.25f, (r - b) * 0.5f, (2 * g - r - b) * 0.25f};
}

// v rounded to the nearest integer (ties to even) and clamped to [0, 255].
inline std::uint8_t to_u8(float v) {
  const float x = std::nearbyint(v);
  return static_cast<std::uint8_t>(x < 0 ? 0 : (x > 255 ? 255 : x));
}

// The RGB8 color of a (reconstructed) Y, Co, Cg value.
inline Rgb8 to_rgb(const Vec3f& v) {
  return {to_u8(v[0] + v[1] - v[2]), to_u8(v[0] + v[2]), to_u8(v[0] - v[1] - v[2])};
}

}  // namespace voxdag::block
