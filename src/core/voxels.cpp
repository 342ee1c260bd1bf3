#include "voxdag/voxels.hpp"

#include <algorithm>
#include <numeric>

#include <fmt/format.h>
#include <tbb/parallel_sort.h>

namespace voxdag {

Result<void> VoxelSet::normalize(DuplicateRule rule) {
  if (codes.size() != colors.size()) {
    return fail(ErrorCode::kCorrupt,
                fmt::format("voxel set has {} codes but {} colors", codes.size(), colors.size()));
  }
  if (levels < kMinLevels || levels > kMaxLevels) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("grid levels {} outside [{}, {}]", levels, kMinLevels, kMaxLevels));
  }
  const std::uint64_t limit = 1ull << (3 * levels);
  for (std::size_t i = 0; i < codes.size(); ++i) {
    if (codes[i] >= limit) {
      const Coord3 c = morton_decode3(codes[i]);
      return fail(ErrorCode::kCorrupt, fmt::format("voxel ({}, {}, {}) outside the {}^3 grid", c.x,
                                                   c.y, c.z, resolution()));
    }
  }
  if (is_normalized()) return {};

  // Sort (code, input position) pairs so that ties keep input order.
  std::vector<std::pair<std::uint64_t, std::uint64_t>> order(codes.size());
  for (std::size_t i = 0; i < codes.size(); ++i) order[i] = {codes[i], i};
  tbb::parallel_sort(order.begin(), order.end());

  std::vector<std::uint64_t> out_codes;
  std::vector<Rgb8> out_colors;
  out_codes.reserve(order.size());
  out_colors.reserve(order.size());
  for (std::size_t i = 0; i < order.size();) {
    std::size_t j = i + 1;
    while (j < order.size() && order[j].first == order[i].first) ++j;
    out_codes.push_back(order[i].first);
    if (rule == DuplicateRule::kLast || j == i + 1) {
      out_colors.push_back(colors[order[j - 1].second]);
    } else {
      LinearAccumulator acc;
      for (std::size_t k = i; k < j; ++k) acc.add(colors[order[k].second]);
      out_colors.push_back(acc.mean());
    }
    i = j;
  }
  codes = std::move(out_codes);
  colors = std::move(out_colors);
  return {};
}

bool VoxelSet::is_normalized() const {
  if (codes.size() != colors.size()) return false;
  const std::uint64_t limit = 1ull << (3 * levels);
  for (std::size_t i = 0; i < codes.size(); ++i) {
    if (codes[i] >= limit) return false;
    if (i > 0 && codes[i] <= codes[i - 1]) return false;
  }
  return true;
}

Result<std::uint32_t> levels_for_extent(std::uint64_t extent) {
  std::uint32_t levels = kMinLevels;
  while (levels <= kMaxLevels && (1ull << levels) < extent) ++levels;
  if (levels > kMaxLevels) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("extent {} exceeds the largest grid 2^{}", extent, kMaxLevels));
  }
  return levels;
}

}  // namespace voxdag
