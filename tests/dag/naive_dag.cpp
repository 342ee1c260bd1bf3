#include "dag/naive_dag.hpp"

#include <set>
#include <string>

namespace voxdag::test {
namespace {

// Serializes the subtree of the codes in [lo, hi) at `level` (cell size 2^(L-level)).
std::string serialize(const std::vector<std::uint64_t>& codes, std::size_t lo, std::size_t hi,
                      std::uint32_t level, std::uint32_t L,
                      std::vector<std::set<std::string>>& seen) {
  std::string s;
  if (level == L - 2) {
    std::uint64_t mask = 0;
    for (std::size_t i = lo; i < hi; ++i) mask |= 1ull << (codes[i] & 63);
    s = "b" + std::to_string(mask);
  } else {
    const std::uint32_t shift = 3 * (L - level - 1);
    s = "(";
    std::size_t i = lo;
    while (i < hi) {
      const std::uint64_t child = (codes[i] >> shift) & 7;
      std::size_t j = i;
      while (j < hi && ((codes[j] >> shift) & 7) == child) ++j;
      s += std::to_string(child) + ":" + serialize(codes, i, j, level + 1, L, seen) + ",";
      i = j;
    }
    s += ")";
  }
  seen[level].insert(s);
  return s;
}

void enumerate(const VoxelSet& v, std::size_t lo, std::size_t hi, std::uint32_t level, bool mips,
               NaiveSlots& out) {
  const std::uint32_t L = v.levels;
  const std::uint64_t cell = v.codes[lo] >> (3 * (L - level));
  if (level == L) {
    out.slot[{level, cell}] = out.colors.size();
    out.colors.push_back(v.colors[lo]);
    return;
  }
  if (mips) {
    LinearAccumulator acc;
    for (std::size_t i = lo; i < hi; ++i) acc.add(v.colors[i]);
    out.slot[{level, cell}] = out.colors.size();
    out.colors.push_back(acc.mean());
  }
  const std::uint32_t shift = 3 * (L - level - 1);
  std::size_t i = lo;
  while (i < hi) {
    const std::uint64_t child = (v.codes[i] >> shift) & 7;
    std::size_t j = i;
    while (j < hi && ((v.codes[j] >> shift) & 7) == child) ++j;
    enumerate(v, i, j, level + 1, mips, out);
    i = j;
  }
}

}  // namespace

std::vector<std::uint64_t> naive_nodes_per_level(const VoxelSet& voxels) {
  const std::uint32_t L = voxels.levels;
  std::vector<std::set<std::string>> seen(L - 1);
  if (!voxels.empty()) serialize(voxels.codes, 0, voxels.codes.size(), 0, L, seen);
  std::vector<std::uint64_t> out;
  for (const auto& s : seen) out.push_back(s.size());
  return out;
}

NaiveSlots naive_slots(const VoxelSet& voxels, bool mips) {
  NaiveSlots out;
  if (!voxels.empty()) enumerate(voxels, 0, voxels.codes.size(), 0, mips, out);
  return out;
}

}  // namespace voxdag::test
