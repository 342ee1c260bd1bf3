// Dag queries (color index by path, node slots, traversal) and structural validation.
#include "voxdag/dag.hpp"

#include <algorithm>
#include <bit>

#include <fmt/format.h>

namespace voxdag {

std::string_view index_variant_name(IndexVariant v) {
  return v == IndexVariant::kPrefix ? "prefix" : "counts";
}

Result<IndexVariant> parse_index_variant(std::string_view name) {
  if (name == "counts") return IndexVariant::kCounts;
  if (name == "prefix") return IndexVariant::kPrefix;
  return fail(ErrorCode::kInvalidArgument,
              fmt::format("unknown index variant '{}' (expected counts or prefix)", name));
}

std::uint64_t Dag::node_count() const {
  std::uint64_t n = 0;
  for (auto c : p_.level_nodes) n += c;
  return n;
}

std::uint64_t Dag::byte_size() const {
  return 4 * p_.words.size() + 8 * p_.bricks.size() + 8 * p_.big_counts.size();
}

std::vector<std::uint64_t> Dag::bytes_per_level() const {
  std::vector<std::uint64_t> out(p_.level_nodes.size(), 0);
  if (out.empty()) return out;
  for (std::size_t d = 0; d < p_.level_starts.size(); ++d) {
    const std::uint64_t end =
        d + 1 < p_.level_starts.size() ? p_.level_starts[d + 1] : p_.words.size();
    out[d] = 4 * (end - p_.level_starts[d]);
  }
  out.back() = 8 * p_.bricks.size();
  return out;
}

std::uint64_t Dag::node_slots(std::uint32_t node, std::uint32_t level) const {
  const std::uint32_t hdr = p_.words[node];
  const std::uint32_t mask = hdr & 0xff;
  if (p_.index == IndexVariant::kCounts) {
    const std::uint32_t count = hdr >> 8;
    return count == kCountEscape ? p_.big_counts[p_.words[node + 1]] : count;
  }
  // Prefix variant: the last child's prefix plus that child's slots.
  const bool wide = (hdr >> 8) & 1;
  const std::uint32_t stride = wide ? 3 : 2;
  const auto k = static_cast<std::uint32_t>(std::popcount(mask));
  const std::uint32_t e = node + 1 + (k - 1) * stride;
  std::uint64_t prefix = p_.words[e + 1];
  if (wide) prefix |= static_cast<std::uint64_t>(p_.words[e + 2]) << 32;
  const std::uint32_t child = p_.words[e];
  const std::uint64_t last =
      level + 3 == p_.levels ? brick_slots(p_.bricks[child]) : node_slots(child, level + 1);
  return prefix + last + (p_.mips ? 1 : 0);
}

namespace {

// Child index at depth d (0 = root's children) for a voxel coordinate in a 2^L grid.
inline std::uint32_t child_at(std::uint32_t x, std::uint32_t y, std::uint32_t z,
                              std::uint32_t shift) {
  return ((x >> shift) & 1) | ((y >> shift) & 1) << 1 | ((z >> shift) & 1) << 2;
}

}  // namespace

std::optional<std::uint64_t> Dag::node_index(std::uint32_t level, std::uint32_t x, std::uint32_t y,
                                             std::uint32_t z) const {
  const std::uint32_t L = p_.levels;
  if (empty() || level > L) return std::nullopt;
  if (level < L && !p_.mips) return std::nullopt;
  const std::uint32_t cells = 1u << level;
  if (x >= cells || y >= cells || z >= cells) return std::nullopt;
  // Work in voxel coordinates: the target cell's first voxel.
  const std::uint32_t up = L - level;
  x <<= up;
  y <<= up;
  z <<= up;
  const std::uint64_t mip = p_.mips ? 1 : 0;
  std::uint64_t idx = 0;
  std::uint32_t node = 0;  // word offset, or brick index at the brick level
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    if (d == level) return idx;
    const std::uint32_t hdr = p_.words[node];
    const std::uint32_t mask = hdr & 0xff;
    const std::uint32_t c = child_at(x, y, z, L - 1 - d);
    if (!((mask >> c) & 1)) return std::nullopt;
    idx += mip;
    const auto rank = static_cast<std::uint32_t>(std::popcount(mask & ((1u << c) - 1)));
    const bool to_bricks = d + 3 == L;
    if (p_.index == IndexVariant::kCounts) {
      const std::uint32_t base = node + 1 + ((hdr >> 8) == kCountEscape ? 1 : 0);
      for (std::uint32_t j = 0; j < rank; ++j) {
        const std::uint32_t sib = p_.words[base + j];
        idx += to_bricks ? brick_slots(p_.bricks[sib]) : node_slots(sib, d + 1);
      }
      node = p_.words[base + rank];
    } else {
      const bool wide = (hdr >> 8) & 1;
      const std::uint32_t e = node + 1 + rank * (wide ? 3 : 2);
      idx += p_.words[e + 1];
      if (wide) idx += static_cast<std::uint64_t>(p_.words[e + 2]) << 32;
      node = p_.words[e];
    }
  }
  // Brick level L-2.
  if (level == L - 2) return idx;
  const std::uint64_t mask = p_.bricks[node];
  const auto local = static_cast<std::uint32_t>(morton_encode3(x & 3, y & 3, z & 3));
  const std::uint32_t sub = local >> 3;
  const std::uint32_t sub_mask = (mask >> (8 * sub)) & 0xff;
  if (sub_mask == 0) return std::nullopt;
  if (!p_.mips) {
    if (!((mask >> local) & 1)) return std::nullopt;
    return idx + static_cast<std::uint64_t>(std::popcount(mask & ((1ull << local) - 1)));
  }
  idx += 1;  // the brick's own slot
  for (std::uint32_t s = 0; s < sub; ++s) {
    const std::uint32_t b = (mask >> (8 * s)) & 0xff;
    if (b) idx += 1 + static_cast<std::uint64_t>(std::popcount(b));
  }
  if (level == L - 1) return idx;
  if (!((mask >> local) & 1)) return std::nullopt;
  return idx + 1 + static_cast<std::uint64_t>(std::popcount(sub_mask & ((1u << (local & 7)) - 1)));
}

std::optional<std::uint64_t> Dag::voxel_index(std::uint32_t x, std::uint32_t y,
                                              std::uint32_t z) const {
  return node_index(p_.levels, x, y, z);
}

namespace {

// The depth-first walk behind for_each_voxel and voxel_codes: calls fn(code, slot) for the voxels
// in Morton order whose slot is >= first, skipping whole subgraphs that end before `first`, until
// fn returns false.
template <class Fn>
void walk_voxels(const Dag& dag, std::uint64_t first, Fn&& fn) {
  if (dag.empty()) return;
  const DagParts& p = dag.parts();
  const std::uint32_t L = p.levels;
  std::uint64_t slot = 0;
  const std::uint64_t mip = p.mips ? 1 : 0;
  bool go = true;
  auto visit_brick = [&](std::uint64_t mask, std::uint64_t prefix) {
    if (slot + dag.brick_slots(mask) <= first) {
      slot += dag.brick_slots(mask);
      return;
    }
    slot += mip;
    for (std::uint32_t s = 0; s < 8 && go; ++s) {
      std::uint32_t b = (mask >> (8 * s)) & 0xff;
      if (!b) continue;
      slot += mip;
      while (b && go) {
        const auto bit = static_cast<std::uint32_t>(std::countr_zero(b));
        b &= b - 1;
        if (slot >= first) go = fn(prefix << 6 | s << 3 | bit, slot);
        ++slot;
      }
    }
  };
  // Explicit stack: (word offset, depth, code prefix, next child to visit).
  struct Frame {
    std::uint32_t node, depth;
    std::uint64_t prefix;
    std::uint32_t remaining;  // mask bits not yet visited
  };
  if (L == 2) {
    visit_brick(p.bricks[0], 0);
    return;
  }
  std::vector<Frame> stack;
  stack.reserve(L);
  stack.push_back({0, 0, 0, p.words[0] & 0xff});
  slot += mip;
  while (!stack.empty() && go) {
    Frame& f = stack.back();
    if (f.remaining == 0) {
      stack.pop_back();
      continue;
    }
    const auto c = static_cast<std::uint32_t>(std::countr_zero(f.remaining));
    f.remaining &= f.remaining - 1;
    const std::uint32_t hdr = p.words[f.node];
    const std::uint32_t mask = hdr & 0xff;
    const auto rank = static_cast<std::uint32_t>(std::popcount(mask & ((1u << c) - 1)));
    std::uint32_t child;
    if (p.index == IndexVariant::kCounts) {
      child = p.words[f.node + 1 + ((hdr >> 8) == kCountEscape ? 1 : 0) + rank];
    } else {
      child = p.words[f.node + 1 + rank * (((hdr >> 8) & 1) ? 3 : 2)];
    }
    const std::uint64_t prefix = f.prefix << 3 | c;
    if (f.depth + 3 == L) {
      visit_brick(p.bricks[child], prefix);
    } else {
      const std::uint32_t depth = f.depth + 1;
      const std::uint64_t below = dag.node_slots(child, depth);
      if (slot + below <= first) {
        slot += below;  // the whole subgraph lies before `first`
        continue;
      }
      stack.push_back({child, depth, prefix, p.words[child] & 0xff});
      slot += mip;
    }
  }
}

}  // namespace

void Dag::for_each_voxel(
    const std::function<void(std::uint64_t code, std::uint64_t slot)>& fn) const {
  walk_voxels(*this, 0, [&](std::uint64_t code, std::uint64_t slot) {
    fn(code, slot);
    return true;
  });
}

void Dag::voxel_codes(std::uint64_t first, std::span<std::uint64_t> out) const {
  std::size_t n = 0;
  if (out.empty()) return;
  walk_voxels(*this, first, [&](std::uint64_t code, std::uint64_t) {
    out[n++] = code;
    return n < out.size();
  });
}

Result<Dag> Dag::from_parts(DagParts parts) {
  Dag dag(std::move(parts));
  if (auto ok = dag.validate(); !ok) return tl::unexpected(ok.error());
  return dag;
}

Result<void> Dag::validate() const {
  const std::uint32_t L = p_.levels;
  auto corrupt = [](std::string msg) { return fail(ErrorCode::kCorrupt, std::move(msg)); };
  if (L < kMinLevels || L > kMaxLevels) {
    return corrupt(fmt::format("dag: levels {} outside [{}, {}]", L, kMinLevels, kMaxLevels));
  }
  if (p_.index != IndexVariant::kCounts && p_.index != IndexVariant::kPrefix) {
    return corrupt("dag: unknown index variant");
  }
  if (p_.level_nodes.size() != L - 1 || p_.level_starts.size() != L - 2) {
    return corrupt(fmt::format("dag: {} level node counts and {} level starts for {} levels",
                               p_.level_nodes.size(), p_.level_starts.size(), L));
  }
  if (p_.bricks.size() != p_.level_nodes[L - 2]) {
    return corrupt(
        fmt::format("dag: {} bricks stored, {} declared", p_.bricks.size(), p_.level_nodes[L - 2]));
  }
  if (p_.words.size() > 0xFFFFFFFFull) return corrupt("dag: more than 2^32 words");
  if (p_.voxel_count == 0) {
    for (auto n : p_.level_nodes) {
      if (n != 0) return corrupt("dag: no voxels but nodes declared");
    }
    if (!p_.words.empty() || !p_.bricks.empty() || !p_.big_counts.empty() || p_.slot_count != 0) {
      return corrupt("dag: no voxels but node data present");
    }
    for (auto s : p_.level_starts) {
      if (s != 0) return corrupt("dag: no voxels but level starts set");
    }
    return {};
  }
  if (p_.level_nodes[0] != 1) return corrupt("dag: the root level must hold exactly one node");

  // Per node, bottom-up: its slots (v) and voxels. Bricks first.
  std::vector<std::uint64_t> below_v(p_.bricks.size()), below_n(p_.bricks.size());
  for (std::size_t i = 0; i < p_.bricks.size(); ++i) {
    if (p_.bricks[i] == 0) return corrupt(fmt::format("dag: brick {} is empty", i));
    below_v[i] = brick_slots(p_.bricks[i]);
    below_n[i] = static_cast<std::uint64_t>(std::popcount(p_.bricks[i]));
  }
  std::vector<std::uint32_t> below_starts;  // node starts of the level below (inner levels)
  const bool prefix = p_.index == IndexVariant::kPrefix;
  const std::uint64_t mip = p_.mips ? 1 : 0;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> escapes;  // (word offset, big-count index)
  for (int d = static_cast<int>(L) - 3; d >= 0; --d) {
    const std::uint64_t begin = p_.level_starts[d];
    const std::uint64_t end =
        d + 3 == static_cast<int>(L) ? p_.words.size() : p_.level_starts[d + 1];
    if (begin > end || end > p_.words.size()) {
      return corrupt(
          fmt::format("dag: level {} spans words [{}, {}) of {}", d, begin, end, p_.words.size()));
    }
    if (d == 0 && begin != 0) return corrupt("dag: the root level must start at word 0");
    std::vector<std::uint32_t> starts;
    std::vector<std::uint64_t> v, n;
    const bool to_bricks = d + 3 == static_cast<int>(L);
    std::uint64_t w = begin;
    while (w < end) {
      if (starts.size() >= p_.level_nodes[d]) {
        return corrupt(fmt::format("dag: level {} holds more than its {} declared nodes at word {}",
                                   d, p_.level_nodes[d], w));
      }
      const std::uint32_t hdr = p_.words[w];
      const std::uint32_t mask = hdr & 0xff;
      if (mask == 0) return corrupt(fmt::format("dag: node at word {} has no children", w));
      const auto k = static_cast<std::uint32_t>(std::popcount(mask));
      const bool escaped = !prefix && (hdr >> 8) == kCountEscape;
      const bool wide = prefix && ((hdr >> 8) & 1);
      if (prefix && (hdr >> 9) != 0) {
        return corrupt(fmt::format("dag: node at word {} has unknown flag bits", w));
      }
      const std::uint64_t size = prefix ? 1 + k * (wide ? 3 : 2) : 1 + (escaped ? 1 : 0) + k;
      if (w + size > end) {
        return corrupt(fmt::format("dag: node at word {} runs past the end of level {}", w, d));
      }
      std::uint64_t sum_v = mip, sum_n = 0;
      for (std::uint32_t j = 0; j < k; ++j) {
        const std::uint64_t e = prefix ? w + 1 + j * (wide ? 3 : 2) : w + 1 + (escaped ? 1 : 0) + j;
        const std::uint32_t ptr = p_.words[e];
        std::size_t child;
        if (to_bricks) {
          if (ptr >= p_.bricks.size()) {
            return corrupt(fmt::format("dag: node at word {} points to brick {} of {}", w, ptr,
                                       p_.bricks.size()));
          }
          child = ptr;
        } else {
          const auto it = std::lower_bound(below_starts.begin(), below_starts.end(), ptr);
          if (it == below_starts.end() || *it != ptr) {
            return corrupt(fmt::format(
                "dag: node at word {} points to word {}, not a node of level {}", w, ptr, d + 1));
          }
          child = static_cast<std::size_t>(it - below_starts.begin());
        }
        if (prefix) {
          std::uint64_t pre = p_.words[e + 1];
          if (wide) pre |= static_cast<std::uint64_t>(p_.words[e + 2]) << 32;
          if (pre != sum_v - mip) {
            return corrupt(fmt::format("dag: node at word {}: prefix {} of child {} should be {}",
                                       w, pre, j, sum_v - mip));
          }
        }
        sum_v += below_v[child];
        sum_n += below_n[child];
      }
      if (prefix) {
        if (wide != (sum_v > 0xFFFFFFFFull)) {
          return corrupt(fmt::format("dag: node at word {} has the wrong prefix width", w));
        }
      } else {
        std::uint64_t stored = hdr >> 8;
        if (escaped) {
          const std::uint32_t bi = p_.words[w + 1];
          if (bi >= p_.big_counts.size()) {
            return corrupt(fmt::format("dag: node at word {} has a bad big-count index {}", w, bi));
          }
          escapes.emplace_back(w, bi);
          stored = p_.big_counts[bi];
          if (stored < kCountEscape) {
            return corrupt(fmt::format("dag: node at word {} escapes a small count", w));
          }
        }
        if (stored != sum_v) {
          return corrupt(fmt::format("dag: node at word {} counts {} slots, its children add to {}",
                                     w, stored, sum_v));
        }
      }
      starts.push_back(static_cast<std::uint32_t>(w));
      v.push_back(sum_v);
      n.push_back(sum_n);
      w += size;
    }
    if (starts.size() != p_.level_nodes[d]) {
      return corrupt(fmt::format("dag: level {} holds {} nodes, {} declared", d, starts.size(),
                                 p_.level_nodes[d]));
    }
    below_starts = std::move(starts);
    below_v = std::move(v);
    below_n = std::move(n);
  }
  // Canonical: the escaped nodes use the side table in the order they appear in the words.
  std::sort(escapes.begin(), escapes.end());
  for (std::size_t k = 0; k < escapes.size(); ++k) {
    if (escapes[k].second != k) {
      return corrupt(fmt::format("dag: node at word {} uses big count {}, expected {} (word order)",
                                 escapes[k].first, escapes[k].second, k));
    }
  }
  if (escapes.size() != p_.big_counts.size()) {
    return corrupt(
        fmt::format("dag: {} big counts stored, {} used", p_.big_counts.size(), escapes.size()));
  }
  if (prefix && !p_.big_counts.empty()) return corrupt("dag: prefix variant with big counts");
  if (below_v.size() != 1) return corrupt("dag: the root level must hold exactly one node");
  if (below_v[0] != p_.slot_count) {
    return corrupt(
        fmt::format("dag: root holds {} slots, header says {}", below_v[0], p_.slot_count));
  }
  if (below_n[0] != p_.voxel_count) {
    return corrupt(
        fmt::format("dag: root holds {} voxels, header says {}", below_n[0], p_.voxel_count));
  }
  return {};
}

}  // namespace voxdag
