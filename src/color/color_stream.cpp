// build_color_stream — the depth-first color order, with optional mip colors.
#include <array>

#include "voxdag/codec.hpp"

namespace voxdag {

std::vector<Rgb8> build_color_stream(const VoxelSet& voxels, bool mips) {
  if (!mips) return voxels.colors;
  // One pass in Morton order with one open node per level 0..L-1 (L-1: the 2x2x2 sub-cube).
  // Opening a node reserves its slot; closing it writes the mean and folds its sum into the parent.
  const std::uint32_t L = voxels.levels;
  std::vector<Rgb8> out;
  struct Open {
    std::uint64_t slot = 0;
    LinearAccumulator acc;
  };
  std::array<Open, kMaxLevels + 1> open{};
  std::uint32_t depth = 0;  // levels 0..depth-1 are open
  auto close_to = [&](std::uint32_t d) {
    while (depth > d) {
      --depth;
      out[open[depth].slot] = open[depth].acc.mean();
      if (depth > 0) open[depth - 1].acc.add(open[depth].acc);
    }
  };
  std::uint64_t prev = 0;
  for (std::size_t i = 0; i < voxels.codes.size(); ++i) {
    const std::uint64_t code = voxels.codes[i];
    std::uint32_t keep = 0;  // levels shared with the previous voxel
    if (i > 0) {
      while (keep < L && (code >> 3 * (L - keep)) == (prev >> 3 * (L - keep))) ++keep;
    }
    close_to(keep);
    while (depth < L) {
      open[depth].slot = out.size();
      open[depth].acc = {};
      out.push_back({});
      ++depth;
    }
    out.push_back(voxels.colors[i]);
    open[L - 1].acc.add(voxels.colors[i]);
    prev = code;
  }
  close_to(0);
  return out;
}

}  // namespace voxdag
