// voxdag/voxels.hpp — the voxel stream: Morton-sorted (code, color) pairs on a 2^L grid.
//
// Importers produce a VoxelSet; the DAG builder and the color stream consume it. Invariant of a
// finished set (after normalize()): codes strictly increasing, every code below 8^levels, one color
// per code. Duplicates are resolved by a DuplicateRule (documented in docs/algorithms.md).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "voxdag/srgb.hpp"
#include "voxdag/error.hpp"
#include "voxdag/morton.hpp"

namespace voxdag {

inline constexpr std::uint32_t kMinLevels = 2;   // smallest grid: 4^3, one brick
inline constexpr std::uint32_t kMaxLevels = 20;  // largest grid: 2^20 per axis

// What to do when several input voxels land in one cell.
enum class DuplicateRule : std::uint8_t {
  kLast,     // the voxel that came last in input order wins (MagicaVoxel: later models paint over)
  kAverage,  // the mean in linear light (point clouds, resampled grids)
};

struct VoxelSet {
  std::uint32_t levels = kMinLevels;  // grid is 2^levels per axis
  std::vector<std::uint64_t> codes;   // 3D Morton codes
  std::vector<Rgb8> colors;           // colors[i] belongs to codes[i]

  std::uint32_t resolution() const { return 1u << levels; }
  std::size_t size() const { return codes.size(); }
  bool empty() const { return codes.empty(); }

  // Appends one voxel; coordinates must be below resolution() (checked by normalize()).
  void add(std::uint32_t x, std::uint32_t y, std::uint32_t z, Rgb8 c) {
    codes.push_back(morton_encode3(x, y, z));
    colors.push_back(c);
  }

  // Sorts by code (stable, parallel), resolves duplicates by `rule`. Fails with kCorrupt when a
  // code lies outside the grid or codes and colors differ in length. Cost O(n log n), allocates a
  // permutation of n 32-bit or 64-bit entries. Not thread-safe on the same set.
  Result<void> normalize(DuplicateRule rule);

  // True when codes are strictly increasing and inside the grid (the normalize() invariant).
  bool is_normalized() const;
};

// Smallest level count L >= kMinLevels such that an extent of `extent` cells fits in 2^L.
// Fails with kTooLarge above 2^kMaxLevels.
Result<std::uint32_t> levels_for_extent(std::uint64_t extent);

}  // namespace voxdag
