// voxel_box and diff_scenes (include/voxdag/inspect.hpp).
#include "voxdag/inspect.hpp"

#include "voxdag/dag_view.hpp"

#include <algorithm>
#include <bit>
#include <limits>
#include <unordered_map>
#include <vector>

namespace voxdag {

namespace {

// The smallest (or, with kMax, largest) coordinate along one axis of a voxel inside a node,
// relative to the node's cell. The voxels in the lower half of a node along the axis all come
// before those in the upper half, so only the children of the preferred half are searched when
// it has any; each distinct node is solved once (memo), so a search costs O(nodes), often far
// fewer (only nodes on the scene's boundary along that axis).
template <DagView V>
class AxisExtreme {
 public:
  AxisExtreme(const V& v, std::uint32_t axis, bool max) : v_(v), axis_(axis), max_(max) {}

  // The extreme over the whole grid (the root's cell is the grid); v must not be empty.
  std::uint32_t of_root() {
    if (v_.levels() == 2) return in_brick(v_.brick(v_.root()));
    return in_node(v_.root(), 0);
  }

 private:
  // Over the 64 voxels of a 4^3 brick mask (Morton order inside: bit i is morton_decode3(i)).
  std::uint32_t in_brick(std::uint64_t mask) const {
    std::uint32_t best = max_ ? 0 : 3;
    for (std::uint64_t m = mask; m; m &= m - 1) {
      const Coord3 c = morton_decode3(static_cast<std::uint64_t>(std::countr_zero(m)));
      const std::uint32_t x = axis_ == 0 ? c.x : (axis_ == 1 ? c.y : c.z);
      best = max_ ? std::max(best, x) : std::min(best, x);
    }
    return best;
  }

  // Over an inner node at `depth` (0 = root; its children are bricks when depth + 3 == L).
  std::uint32_t in_node(typename V::Node node, std::uint32_t depth) {
    const std::uint64_t key = std::uint64_t{depth} << 32 | node.index;
    if (const auto it = memo_.find(key); it != memo_.end()) return it->second;
    const std::uint32_t mask = v_.child_mask(node);
    const std::uint32_t half = 1u << (v_.levels() - 1 - depth);
    // Children whose bit along the axis is the preferred one (1 for the maximum), else the rest.
    std::uint32_t side = 0;
    for (std::uint32_t c = 0; c < 8; ++c)
      if (((c >> axis_) & 1) == (max_ ? 1u : 0u)) side |= 1u << c;
    const bool preferred = (mask & side) != 0;
    const std::uint32_t pick = preferred ? mask & side : mask & ~side;
    std::uint32_t best = max_ ? 0 : ~0u;
    for (std::uint32_t m = pick; m; m &= m - 1) {
      const auto c = static_cast<std::uint32_t>(std::countr_zero(m));
      const typename V::Node child = v_.child_at(node, mask, c);
      const std::uint32_t x =
          depth + 3 == v_.levels() ? in_brick(v_.brick(child)) : in_node(child, depth + 1);
      best = max_ ? std::max(best, x) : std::min(best, x);
    }
    const std::uint32_t upper = preferred == max_ ? half : 0;  // the picked half's offset
    const std::uint32_t result = upper + best;
    memo_.emplace(key, result);
    return result;
  }

  const V& v_;
  std::uint32_t axis_;
  bool max_;
  std::unordered_map<std::uint64_t, std::uint32_t> memo_;
};

}  // namespace

std::optional<VoxelBox> voxel_box(const Dag& dag) {
  if (dag.empty()) return std::nullopt;
  return visit_view(dag, [](const auto& v) {
    std::uint32_t lo[3], hi[3];
    for (std::uint32_t a = 0; a < 3; ++a) {
      lo[a] = AxisExtreme(v, a, false).of_root();
      hi[a] = AxisExtreme(v, a, true).of_root();
    }
    return std::optional<VoxelBox>(VoxelBox{{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}});
  });
}

// voxel_box's oracle: every voxel's coordinates. O(voxels).
std::optional<VoxelBox> voxel_box_reference(const Dag& dag) {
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
