// PackedDag::validate and from_parts: every structural invariant of the packed layout, checked
// bottom-up with the same walk the size breakdown uses (packed_walk.hpp).
#include <algorithm>

#include <fmt/format.h>

#include "dag/packed_walk.hpp"
#include "voxdag/packed_dag.hpp"

namespace voxdag {

Result<PackedDag> PackedDag::from_parts(PackedDagParts parts) {
  PackedDag dag(std::move(parts));
  VOXDAG_RETURN_IF_ERROR(dag.validate());
  return dag;
}

namespace {

auto corrupt(std::string msg) {
  return fail(ErrorCode::kCorrupt, "packed dag: " + std::move(msg));
}

// The sizes and widths, before any node is read.
Result<void> check_shape(const PackedDagParts& p) {
  const std::uint32_t L = p.levels;
  if (L < kMinLevels || L > kMaxLevels) {
    return corrupt(fmt::format("levels {} outside [{}, {}]", L, kMinLevels, kMaxLevels));
  }
  if (p.level_nodes.size() != L - 1 || p.level_start.size() != L - 2 ||
      p.count_bits.size() != L - 2 || p.count_short.size() != L - 2 ||
      p.count_base.size() != L - 2 || p.tag_bits.size() != L - 2 ||
      p.count_derived.size() != L - 2 || p.ref_formats.size() != L - 2 ||
      p.node_align.size() != L - 2) {
    return corrupt(fmt::format(
        "{} level node counts, {} level starts, {} count widths, {} short count widths, {} count "
        "bases, {} tag widths, {} reference format sets and {} node alignments for {} levels",
        p.level_nodes.size(), p.level_start.size(), p.count_bits.size(), p.count_short.size(),
        p.count_base.size(), p.tag_bits.size(), p.ref_formats.size(), p.node_align.size(), L));
  }
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    if (p.count_bits[d] > 64) {
      return corrupt(fmt::format("level {}: count width {} (at most 64)", d, p.count_bits[d]));
    }
    if (p.count_short[d] > p.count_bits[d]) {
      return corrupt(fmt::format("level {}: short count width {} above the count width {}", d,
                                 p.count_short[d], p.count_bits[d]));
    }
    if (p.count_base[d] > p.slot_count) {
      return corrupt(fmt::format("level {}: count base {} above the {} slots", d, p.count_base[d],
                                 p.slot_count));
    }
    if (p.count_derived[d] > 1 ||
        (p.count_derived[d] && (d + 3 != L || p.count_bits[d] != 0 || p.count_base[d] != 0))) {
      return corrupt(fmt::format(
          "level {}: derived-count flag {} (only 0, or 1 on the last inner level with no count "
          "field and base 0)",
          d, p.count_derived[d]));
    }
    if (p.node_align[d] > kMaxNodeAlign || (d == 0 && p.node_align[0] != 0)) {
      return corrupt(
          fmt::format("level {}: node alignment 2^{} bits (at most 2^{}; 2^0 for the root)", d,
                      p.node_align[d], kMaxNodeAlign));
    }
    if (p.tag_bits[d] > kMaxTagBits) {
      return corrupt(
          fmt::format("level {}: {} tag bits (at most {})", d, p.tag_bits[d], kMaxTagBits));
    }
    for (std::uint32_t f = 0; f < 4; ++f) {
      const std::uint8_t fb = p.ref_formats[d][f];
      if (f >= (1u << p.tag_bits[d])) {
        if (fb != 0)
          return corrupt(fmt::format("level {}: unused reference format {} not 0", d, f));
        continue;
      }
      if ((fb & ~kRefMirror) > kMaxPointerBits || ((fb & kRefMirror) && !p.mirrors)) {
        return corrupt(fmt::format(
            "level {}: reference format {} (offset width {}, mirror bits {}) invalid: widths are "
            "at most {}, mirror bits only in an ssvdag",
            d, f, fb & ~kRefMirror, (fb & kRefMirror) ? 3 : 0, kMaxPointerBits));
      }
    }
  }
  if (p.bits.size() != (p.bit_count + 63) / 64 + 1) {
    return corrupt(fmt::format("{} bits in use need {} stream words, {} stored", p.bit_count,
                               (p.bit_count + 63) / 64 + 1, p.bits.size()));
  }
  if (p.bricks.size() != p.level_nodes[L - 2]) {
    return corrupt(
        fmt::format("{} bricks stored, {} declared", p.bricks.size(), p.level_nodes[L - 2]));
  }
  if (p.root_mirror > 7 || (!p.mirrors && p.root_mirror != 0)) {
    return corrupt(fmt::format("root mirror bits {} invalid", p.root_mirror));
  }
  std::uint64_t prev = 0;
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    if (p.level_start[d] < prev || p.level_start[d] > p.bit_count || (d == 0 && p.level_start[0])) {
      return corrupt(fmt::format("level {} starts at bit {} (previous {}, {} bits in use)", d,
                                 p.level_start[d], prev, p.bit_count));
    }
    prev = p.level_start[d];
  }
  return {};
}

}  // namespace

Result<void> PackedDag::validate() const {
  const PackedDagParts& p = p_;
  if (auto ok = check_shape(p); !ok) return ok;
  const std::uint32_t L = p.levels;
  if (p.voxel_count == 0) {
    for (auto n : p.level_nodes) {
      if (n != 0) return corrupt("no voxels but nodes declared");
    }
    if (p.bit_count != 0 || p.slot_count != 0) return corrupt("no voxels but node data present");
    return {};
  }
  if (p.level_nodes[0] != 1) return corrupt("the root level must hold exactly one node");
  const std::uint64_t mip = p.mips ? 1 : 0;
  // Per node of the level below: its start (inner levels), slots and voxels.
  std::vector<std::uint64_t> below_start, below_v(p.bricks.size()), below_n(p.bricks.size());
  for (std::size_t i = 0; i < p.bricks.size(); ++i) {
    if (p.bricks[i] == 0) return corrupt(fmt::format("brick {} is empty", i));
    below_v[i] = brick_slot_count(p.bricks[i], p.mips);
    below_n[i] = static_cast<std::uint64_t>(std::popcount(p.bricks[i]));
  }
  for (int di = static_cast<int>(L) - 3; di >= 0; --di) {
    const auto d = static_cast<std::uint32_t>(di);
    const bool to_bricks = d + 3 == L;
    const std::uint64_t begin = p.level_start[d], end = packed_detail::level_end(p, d);
    std::vector<std::uint64_t> starts, v, n;
    std::string err;
    const std::uint64_t stop =
        packed_detail::walk_level(p, d, end, [&](const packed_detail::WalkNode& w) {
          if (starts.size() >= p.level_nodes[d]) {
            err = fmt::format("level {} holds more than its {} declared nodes at bit {}", d,
                              p.level_nodes[d], w.pos);
            return false;
          }
          if (w.mask == 0) {
            err = fmt::format("node at bit {} (level {}) has no children", w.pos, d);
            return false;
          }
          std::uint64_t sum_v = mip, sum_n = 0;
          for (std::uint32_t j = 0; j < w.children; ++j) {
            std::size_t child;
            if (to_bricks) {
              if (w.ptr[j] >= p.bricks.size()) {
                err = fmt::format("node at bit {} points to brick {} of {}", w.pos, w.ptr[j],
                                  p.bricks.size());
                return false;
              }
              child = w.ptr[j];
            } else {
              const std::uint64_t target = p.level_start[d + 1] + (w.ptr[j] << p.node_align[d + 1]);
              const auto it = std::lower_bound(below_start.begin(), below_start.end(), target);
              if (it == below_start.end() || *it != target) {
                err = fmt::format("node at bit {} points to bit {}, not a node of level {}", w.pos,
                                  target, d + 1);
                return false;
              }
              child = static_cast<std::size_t>(it - below_start.begin());
            }
            sum_v += below_v[child];
            sum_n += below_n[child];
          }
          if (!p.count_derived[d] && w.count != sum_v) {
            err = fmt::format("node at bit {} counts {} slots, its children add to {}", w.pos,
                              w.count, sum_v);
            return false;
          }
          starts.push_back(w.pos);
          v.push_back(sum_v);
          n.push_back(sum_n);
          return true;
        });
    if (!err.empty()) return corrupt(err);
    if (stop == packed_detail::kWalkBadPadding) {
      return corrupt(fmt::format("level {}: padding bits between nodes not 0", d));
    }
    if (stop != end) {
      return corrupt(fmt::format("a node of level {} runs past the level's end at bit {}", d, end));
    }
    if (starts.size() != p.level_nodes[d]) {
      return corrupt(fmt::format("level {} holds {} nodes, {} declared (bits [{}, {}))", d,
                                 starts.size(), p.level_nodes[d], begin, end));
    }
    below_start = std::move(starts);
    below_v = std::move(v);
    below_n = std::move(n);
  }
  if (below_v.size() != 1) return corrupt("the root level must hold exactly one node");
  if (below_v[0] != p.slot_count) {
    return corrupt(fmt::format("root holds {} slots, header says {}", below_v[0], p.slot_count));
  }
  if (below_n[0] != p.voxel_count) {
    return corrupt(fmt::format("root holds {} voxels, header says {}", below_n[0], p.voxel_count));
  }
  return {};
}

}  // namespace voxdag
