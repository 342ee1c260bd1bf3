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

}  // namespace voxdag
