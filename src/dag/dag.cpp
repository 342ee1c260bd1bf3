// Dag queries (color index by path, node slots, traversal) and structural validation.
#include "voxdag/dag.hpp"
#include "voxdag/dag_view.hpp"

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
  namespace nl = node_layout;
  const std::uint32_t hdr = p_.words[node];
  if (p_.index == IndexVariant::kCounts) {
    return nl::count_escaped(hdr) ? p_.big_counts[p_.words[node + nl::kEscapeWord]]
                                  : nl::count_field(hdr);
  }
  // Prefix variant: the last child's prefix plus that child's slots.
  const std::uint32_t* e = &p_.words[node + nl::prefix_entry(hdr, nl::child_count(hdr) - 1)];
  const std::uint32_t child = *e;
  const std::uint64_t last =
      level + 3 == p_.levels ? brick_slots(p_.bricks[child]) : node_slots(child, level + 1);
  return nl::prefix_value(hdr, e) + last + (p_.mips ? 1 : 0);
}

std::optional<std::uint64_t> Dag::node_index(std::uint32_t level, std::uint32_t x, std::uint32_t y,
                                             std::uint32_t z) const {
  return visit_view(*this, [&](const auto& v) { return voxdag::node_index(v, level, x, y, z); });
}

std::optional<std::uint64_t> Dag::voxel_index(std::uint32_t x, std::uint32_t y,
                                              std::uint32_t z) const {
  return node_index(p_.levels, x, y, z);
}

void Dag::for_each_voxel(
    const std::function<void(std::uint64_t code, std::uint64_t slot)>& fn) const {
  visit_view(*this, [&](const auto& v) { voxdag::for_each_voxel(v, fn); });
}

void Dag::voxel_codes(std::uint64_t first, std::span<std::uint64_t> out) const {
  if (out.empty()) return;
  std::size_t n = 0;
  visit_view(*this, [&](const auto& v) {
    voxdag::for_each_voxel_from(v, first, [&](std::uint64_t code, std::uint64_t) {
      out[n++] = code;
      return n < out.size();
    });
  });
}

Result<Dag> Dag::from_parts(DagParts parts) {
  Dag dag(std::move(parts));
  VOXDAG_RETURN_IF_ERROR(dag.validate());
  return dag;
}

Result<void> Dag::validate() const {
  namespace nl = node_layout;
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
      if (nl::mask(hdr) == 0)
        return corrupt(fmt::format("dag: node at word {} has no children", w));
      const std::uint32_t k = nl::child_count(hdr);
      const bool escaped = !prefix && nl::count_escaped(hdr);
      const bool wide = prefix && nl::prefix_wide(hdr);
      if (prefix && nl::prefix_unknown_flags(hdr)) {
        return corrupt(fmt::format("dag: node at word {} has unknown flag bits", w));
      }
      // Node size and entry offsets, from the header alone (the escape or width is checked
      // against the children's sum below).
      const std::uint64_t size = prefix ? 1 + std::uint64_t{k} * nl::prefix_stride(hdr)
                                        : std::uint64_t{nl::counts_first_child(hdr)} + k;
      if (w + size > end) {
        return corrupt(fmt::format("dag: node at word {} runs past the end of level {}", w, d));
      }
      std::uint64_t sum_v = mip, sum_n = 0;
      for (std::uint32_t j = 0; j < k; ++j) {
        const std::uint64_t e =
            w + (prefix ? nl::prefix_entry(hdr, j) : nl::counts_first_child(hdr) + j);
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
          const std::uint64_t pre = nl::prefix_value(hdr, &p_.words[e]);
          if (pre != sum_v - mip) {
            return corrupt(fmt::format("dag: node at word {}: prefix {} of child {} should be {}",
                                       w, pre, j, sum_v - mip));
          }
        }
        sum_v += below_v[child];
        sum_n += below_n[child];
      }
      if (prefix) {
        if (wide != nl::prefix_needs_wide(sum_v)) {
          return corrupt(fmt::format("dag: node at word {} has the wrong prefix width", w));
        }
      } else {
        std::uint64_t stored = nl::count_field(hdr);
        if (escaped) {
          const std::uint32_t bi = p_.words[w + nl::kEscapeWord];
          if (bi >= p_.big_counts.size()) {
            return corrupt(fmt::format("dag: node at word {} has a bad big-count index {}", w, bi));
          }
          escapes.emplace_back(w, bi);
          stored = p_.big_counts[bi];
          if (!nl::count_needs_escape(stored)) {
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
