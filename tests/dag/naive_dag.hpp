// Slow, obviously-correct references for the DAG tests: a subtree-serializing node counter and a
// recursive pre-order slot enumerator, both working directly on the sorted voxel codes.
#pragma once

#include <cstdint>
#include <map>
#include <utility>
#include <vector>

#include "voxdag/srgb.hpp"
#include "voxdag/voxels.hpp"

namespace voxdag::test {

// Distinct subtrees per level, root first (levels-1 entries, the last the 4^3 brick level), found
// by serializing every subtree to a string and counting distinct strings.
std::vector<std::uint64_t> naive_nodes_per_level(const VoxelSet& voxels);

// Distinct subtrees per level up to mirroring along any of the 3 axes, root first (levels-1
// entries): each non-empty cell's voxels as local (x, y, z) coordinates, mirrored 8 ways by
// x -> size-1-x per axis, each image sorted; the least image is the cell's class. Independent of
// the builder's keys and of Morton codes below the cell. O(voxels * levels * 8 log).
std::vector<std::uint64_t> naive_mirror_nodes_per_level(const VoxelSet& voxels);

// Pre-order slots of every node of the tree: key (level, cell code at that level) -> slot, where
// level runs 0..levels (levels = voxels) and only voxels get slots when mips is false. Also the
// color of each slot (the voxel's color, or the linear-light mean of the voxels below).
struct NaiveSlots {
  std::map<std::pair<std::uint32_t, std::uint64_t>, std::uint64_t> slot;
  std::vector<Rgb8> colors;
};
NaiveSlots naive_slots(const VoxelSet& voxels, bool mips);

}  // namespace voxdag::test
