// voxdag/morton.hpp — 3D and 2D Morton (Z-order) codes.
//
// 3D: bit 3i of the code is bit i of x, 3i+1 of y, 3i+2 of z, for coordinates below 2^21. The child
// index inside a node is therefore c = x | y<<1 | z<<2 of the coordinates' bits at that level, and
// increasing codes are a depth-first traversal with children in increasing c.
// 2D: bit 2i is bit i of x, 2i+1 bit i of y, for coordinates below 2^32.
// All functions are constexpr, branch-free, allocation-free and thread-safe.
#pragma once

#include <cstdint>

namespace voxdag {

// Spreads the low 21 bits of v so that bit i lands on bit 3i.
constexpr std::uint64_t morton_spread3(std::uint64_t v) {
  v &= 0x1fffffULL;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

// Inverse of morton_spread3: gathers bits 0, 3, 6, ... into the low 21 bits.
constexpr std::uint32_t morton_compact3(std::uint64_t v) {
  v &= 0x1249249249249249ULL;
  v = (v ^ (v >> 2)) & 0x10c30c30c30c30c3ULL;
  v = (v ^ (v >> 4)) & 0x100f00f00f00f00fULL;
  v = (v ^ (v >> 8)) & 0x1f0000ff0000ffULL;
  v = (v ^ (v >> 16)) & 0x1f00000000ffffULL;
  v = (v ^ (v >> 32)) & 0x1fffffULL;
  return static_cast<std::uint32_t>(v);
}

// 3D Morton code of (x, y, z), each below 2^21.
constexpr std::uint64_t morton_encode3(std::uint32_t x, std::uint32_t y, std::uint32_t z) {
  return morton_spread3(x) | morton_spread3(y) << 1 | morton_spread3(z) << 2;
}

struct Coord3 {
  std::uint32_t x = 0, y = 0, z = 0;
  friend constexpr bool operator==(const Coord3&, const Coord3&) = default;
};

// Coordinates of a 3D Morton code.
constexpr Coord3 morton_decode3(std::uint64_t code) {
  return {morton_compact3(code), morton_compact3(code >> 1), morton_compact3(code >> 2)};
}

// Spreads the low 32 bits of v so that bit i lands on bit 2i.
constexpr std::uint64_t morton_spread2(std::uint64_t v) {
  v &= 0xffffffffULL;
  v = (v | v << 16) & 0x0000ffff0000ffffULL;
  v = (v | v << 8) & 0x00ff00ff00ff00ffULL;
  v = (v | v << 4) & 0x0f0f0f0f0f0f0f0fULL;
  v = (v | v << 2) & 0x3333333333333333ULL;
  v = (v | v << 1) & 0x5555555555555555ULL;
  return v;
}

// Inverse of morton_spread2.
constexpr std::uint32_t morton_compact2(std::uint64_t v) {
  v &= 0x5555555555555555ULL;
  v = (v | v >> 1) & 0x3333333333333333ULL;
  v = (v | v >> 2) & 0x0f0f0f0f0f0f0f0fULL;
  v = (v | v >> 4) & 0x00ff00ff00ff00ffULL;
  v = (v | v >> 8) & 0x0000ffff0000ffffULL;
  v = (v | v >> 16) & 0x00000000ffffffffULL;
  return static_cast<std::uint32_t>(v);
}

// 2D Morton code of (x, y).
constexpr std::uint64_t morton_encode2(std::uint32_t x, std::uint32_t y) {
  return morton_spread2(x) | morton_spread2(y) << 1;
}

// x (first) and y (second) of a 2D Morton code.
struct Coord2 {
  std::uint32_t x = 0, y = 0;
  friend constexpr bool operator==(const Coord2&, const Coord2&) = default;
};
constexpr Coord2 morton_decode2(std::uint64_t code) {
  return {morton_compact2(code), morton_compact2(code >> 1)};
}

}  // namespace voxdag
