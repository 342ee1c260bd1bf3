// Deterministic sample patterns of the renderer: antialiasing offsets inside a pixel and
// cosine-weighted ambient-occlusion directions. Every value is a pure function of the pixel, the
// sample number and the pattern's purpose, so images are reproducible and independent of the
// thread schedule. Internal to src/render/. Thread safety: pure functions.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>

#include "voxdag/camera.hpp"

namespace voxdag::render_sampling {

// A 64-bit mix (splitmix64 finalizer) of a pixel, a sample and a purpose tag. O(1).
inline std::uint64_t hash(std::uint32_t px, std::uint32_t py, std::uint32_t sample,
                          std::uint32_t tag) {
  std::uint64_t z = (static_cast<std::uint64_t>(px) << 32 | py) ^
                    (static_cast<std::uint64_t>(sample) << 8 | tag) * 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// Two numbers in [0, 1) from a hash (its high and its low 32 bits). O(1).
inline void unit_pair(std::uint64_t h, double& a, double& b) {
  a = static_cast<double>(h >> 32) * 0x1p-32;
  b = static_cast<double>(h & 0xffffffffu) * 0x1p-32;
}

// Sample k of n of a stratified 2D pattern in [0, 1)^2 shifted by (s0, s1) in [0, 1)^2 (a
// Cranley-Patterson rotation): the first coordinate is exactly stratified ((k + s0) / n: one
// sample per 1/n strip), the second follows the golden-ratio rank-1 lattice frac(k / phi + s1).
inline void stratified(std::uint32_t k, std::uint32_t n, double s0, double s1, double& u,
                       double& v) {
  constexpr double kInvPhi = 0.6180339887498949;
  u = (k + s0) / n;
  v = k * kInvPhi + s1;
  v -= std::floor(v);
}

// Cosine-weighted direction on the hemisphere around the axis normal (sign `normal` along
// `axis`) from (u, v) in [0, 1)^2 (Malley's method: a uniform disc point lifted up). Unit length.
inline Vec3 cosine_direction(std::uint32_t axis, int normal, double u, double v) {
  const double r = std::sqrt(u);
  const double phi = 2.0 * std::numbers::pi * v;
  Vec3 d{};
  d[(axis + 1) % 3] = r * std::cos(phi);
  d[(axis + 2) % 3] = r * std::sin(phi);
  d[axis] = normal * std::sqrt(std::max(0.0, 1.0 - u));
  return d;
}

}  // namespace voxdag::render_sampling
