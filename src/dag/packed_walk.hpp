// Bit-stream writing and a checked node-by-node walk of one level of a PackedDag, shared by the
// builder (packed_dag.cpp), the validator and the size breakdowns (packed_validate.cpp).
#pragma once

#include <cstdint>
#include <vector>

#include "voxdag/packed_dag.hpp"

namespace voxdag::packed_detail {

// Writes the low `width` bits (0..64) of `value` at bit `pos` of `s` (zero-initialized, with a
// spare word past the last bit written). O(1).
inline void write_bits(std::vector<std::uint64_t>& s, std::uint64_t pos, std::uint32_t width,
                       std::uint64_t value) {
  if (width == 0) return;
  if (width < 64) value &= (std::uint64_t{1} << width) - 1;
  const std::uint64_t i = pos >> 6;
  const std::uint32_t off = pos & 63;
  s[i] |= value << off;
  if (off != 0 && off + width > 64) s[i + 1] |= value >> (64 - off);
}

// Bits of the widest value in [0, max]: 0 for max == 0.
inline std::uint32_t bits_for(std::uint64_t max) {
  return static_cast<std::uint32_t>(std::bit_width(max));
}

// One stored node of an inner level, as read by walk_level.
struct WalkNode {
  std::uint64_t pos = 0;  // bit offset of the node in the stream
  std::uint32_t mask = 0;
  std::uint64_t count = 0;        // v (count_base added); 0 in a count_derived level
  std::uint32_t count_field = 0;  // bits of the count field (the width flag included)
  std::uint32_t children = 0;
  std::uint64_t ptr[8]{};     // level-relative child offsets (brick indices), stored order
  std::uint32_t m[8]{};       // their mirror bits
  std::uint32_t format[8]{};  // their reference formats
};

// Size in bits of a reference of format byte f (offset width, plus 3 mirror bits).
inline std::uint32_t ref_size(std::uint8_t f) {
  return (f & ~kRefMirror) + ((f & kRefMirror) ? 3u : 0u);
}

inline constexpr std::uint64_t kWalkPastEnd = ~std::uint64_t{0};
inline constexpr std::uint64_t kWalkBadPadding = ~std::uint64_t{1};

// Calls fn(const WalkNode&) for the nodes of inner level d, in stream order (each at the next
// multiple of 2^node_align[d] bits from the level's start), reading only inside
// [level_start[d], end); returns the bit offset where the walk stopped, kWalkPastEnd when a node
// (or the padding after it) runs past `end`, kWalkBadPadding when padding bits are not 0 (the
// caller reports them). The parts' widths, formats and alignments must have been checked.
template <class F>
std::uint64_t walk_level(const PackedDagParts& p, std::uint32_t d, std::uint64_t end, F&& fn) {
  const std::uint32_t cw = p.count_bits[d], ws = p.count_short[d], tb = p.tag_bits[d];
  const std::uint32_t flag = ws < cw ? 1 : 0;
  const auto& fmt = p.ref_formats[d];
  const std::uint64_t start = p.level_start[d];
  const std::uint64_t unit = std::uint64_t{1} << p.node_align[d];
  std::uint64_t pos = start;
  while (pos < end) {
    WalkNode n;
    n.pos = pos;
    if (end - pos < 8) return kWalkPastEnd;
    n.mask = static_cast<std::uint32_t>(read_bits(p.bits.data(), pos, 8));
    n.children = static_cast<std::uint32_t>(std::popcount(n.mask));
    const std::uint32_t k = n.children;
    if (end - pos < 8u + tb * k + flag) return kWalkPastEnd;
    const auto tags = static_cast<std::uint32_t>(read_bits(p.bits.data(), pos + 8, tb * k));
    const std::uint64_t at = pos + 8 + tb * k;
    const std::uint32_t width = flag && read_bits(p.bits.data(), at, 1) == 0 ? ws : cw;
    if (end - at - flag < width) return kWalkPastEnd;
    n.count = p.count_base[d] + read_bits(p.bits.data(), at + flag, width);
    n.count_field = flag + width;
    std::uint64_t b = at + flag + width;
    for (std::uint32_t j = 0; j < k; ++j) {
      const std::uint32_t f = ((tags >> j) & 1) | ((tags >> (k + j)) & 1) << 1;
      const std::uint32_t size = ref_size(fmt[f]), width = fmt[f] & ~kRefMirror;
      if (end - b < size) return kWalkPastEnd;
      const std::uint64_t r = read_bits(p.bits.data(), b, size);
      n.ptr[j] = width == 0 ? 0 : r & (~std::uint64_t{0} >> (64 - width));
      n.m[j] = static_cast<std::uint32_t>(r >> width);
      n.format[j] = f;
      b += size;
    }
    if (!fn(static_cast<const WalkNode&>(n))) return pos;
    pos = b;
    if (pos < end && unit > 1) {
      const std::uint64_t next = start + (pos - start + unit - 1) / unit * unit;
      if (next > end) return kWalkPastEnd;
      if (next > pos && read_bits(p.bits.data(), pos, static_cast<std::uint32_t>(next - pos)) != 0)
        return kWalkBadPadding;
      pos = next;
    }
  }
  return pos;
}

// End bit of inner level d: the next level's start, or bit_count for the last inner level.
inline std::uint64_t level_end(const PackedDagParts& p, std::uint32_t d) {
  return d + 1 < p.level_start.size() ? p.level_start[d + 1] : p.bit_count;
}

}  // namespace voxdag::packed_detail
