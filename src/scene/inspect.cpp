// voxel_box and diff_scenes (include/voxdag/inspect.hpp).
#include "voxdag/inspect.hpp"

#include <algorithm>
#include <limits>
#include <vector>

namespace voxdag {

std::optional<VoxelBox> voxel_box(const Dag& dag) {
  if (dag.empty()) return std::nullopt;
  constexpr std::uint32_t kMax = std::numeric_limits<std::uint32_t>::max();
  VoxelBox b{{kMax, kMax, kMax}, {0, 0, 0}};
  dag.for_each_voxel([&](std::uint64_t code, std::uint64_t) {
    const Coord3 c = morton_decode3(code);
    b.min = {std::min(b.min.x, c.x), std::min(b.min.y, c.y), std::min(b.min.z, c.z)};
    b.max = {std::max(b.max.x, c.x), std::max(b.max.y, c.y), std::max(b.max.z, c.z)};
  });
  return b;
}

Result<SceneDiff> diff_scenes(const Scene& a, const Scene& b) {
  SceneDiff d;
  d.resolution_a = a.dag().resolution();
  d.resolution_b = b.dag().resolution();
  const VoxelSet va = a.voxels(), vb = b.voxels();
  if (d.resolution_a != d.resolution_b) {
    d.only_a = va.size();
    d.only_b = vb.size();
    return d;
  }
  // Both are sorted by Morton code: one merge.
  std::vector<Rgb8> ca, cb;
  std::size_t i = 0, j = 0;
  while (i < va.size() && j < vb.size()) {
    if (va.codes[i] < vb.codes[j]) {
      ++d.only_a, ++i;
    } else if (vb.codes[j] < va.codes[i]) {
      ++d.only_b, ++j;
    } else {
      ca.push_back(va.colors[i++]);
      cb.push_back(vb.colors[j++]);
    }
  }
  d.only_a += va.size() - i;
  d.only_b += vb.size() - j;
  d.common = ca.size();
  if (!ca.empty()) {
    auto e = compare_colors(ca, cb);
    VOXDAG_RETURN_IF_ERROR(e);
    d.colors = *e;
  }
  return d;
}

}  // namespace voxdag
