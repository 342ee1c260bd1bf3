#include "dag/naive_dag.hpp"

#include <algorithm>
#include <array>
#include <map>
#include <set>
#include <string>

#include "voxdag/morton.hpp"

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

std::vector<std::uint64_t> naive_mirror_nodes_per_level(const VoxelSet& voxels) {
  const std::uint32_t L = voxels.levels;
  std::vector<std::uint64_t> out(L - 1, 0);
  using Pts = std::vector<std::array<std::uint32_t, 3>>;
  for (std::uint32_t level = 0; level + 1 < L; ++level) {
    const std::uint32_t size = 1u << (L - level);
    std::map<std::array<std::uint32_t, 3>, Pts> cells;  // cell coordinates -> local voxels
    for (const std::uint64_t code : voxels.codes) {
      const Coord3 c = morton_decode3(code);
      const std::array<std::uint32_t, 3> p{c.x, c.y, c.z};
      std::array<std::uint32_t, 3> cell{}, local{};
      for (int a = 0; a < 3; ++a) cell[a] = p[a] / size, local[a] = p[a] % size;
      cells[cell].push_back(local);
    }
    std::set<Pts> classes;
    for (auto& [cell, pts] : cells) {
      Pts best;
      for (std::uint32_t m = 0; m < 8; ++m) {
        Pts img = pts;
        for (auto& q : img) {
          for (int a = 0; a < 3; ++a) {
            if ((m >> a) & 1) q[a] = size - 1 - q[a];
          }
        }
        std::sort(img.begin(), img.end());
        if (m == 0 || img < best) best = std::move(img);
      }
      classes.insert(std::move(best));
    }
    out[level] = classes.size();
  }
  return out;
}

}  // namespace voxdag::test
