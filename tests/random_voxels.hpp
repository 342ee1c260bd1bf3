// A random normalized voxel set for property tests: uniform, clustered or repeated-pattern.
#pragma once

#include <random>

#include <gtest/gtest.h>

#include "voxdag/voxels.hpp"

namespace voxdag::test {

// A random voxel set: uniform, clustered (coherent) or repeated-pattern (many merges).
inline VoxelSet random_set(std::uint32_t levels, std::size_t count, int kind, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  VoxelSet v;
  v.levels = levels;
  const std::uint32_t n = 1u << levels;
  std::uniform_int_distribution<std::uint32_t> coord(0, n - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  for (std::size_t i = 0; i < count; ++i) {
    std::uint32_t x = coord(rng), y = coord(rng), z = coord(rng);
    if (kind == 1) {  // clustered around the centre
      x = (x / 4 + n / 3) % n;
      y = (y / 4 + n / 3) % n;
      z = (z / 4 + n / 3) % n;
    } else if (kind == 2) {  // a pattern repeated in every 8^3 block
      x = (x & ~7u) | (x & 1);
      y = (y & ~7u) | 3;
      z = (z & ~7u) | ((x >> 3) & 1);
    }
    v.add(x, y, z,
          Rgb8{static_cast<std::uint8_t>(byte(rng)), static_cast<std::uint8_t>(byte(rng)),
               static_cast<std::uint8_t>(byte(rng))});
  }
  EXPECT_TRUE(v.normalize(DuplicateRule::kLast).has_value());
  return v;
}

}  // namespace voxdag::test
