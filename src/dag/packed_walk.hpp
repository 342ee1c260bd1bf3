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
  std::uint64_t count = 0;
  std::uint32_t children = 0;
  std::uint64_t ptr[8]{};  // level-relative child pointers, stored order
  std::uint32_t m[8]{};    // their mirror bits
};

// Calls fn(const WalkNode&) for the nodes of inner level d, in stream order, reading only inside
// [level_start[d], end); returns the bit offset where the walk stopped, or ~0 when a node runs
// past `end` (the caller reports it). The parts' widths must have been checked (<= 64).
template <class F>
std::uint64_t walk_level(const PackedDagParts& p, std::uint32_t d, std::uint64_t end, F&& fn) {
  const std::uint32_t cw = p.count_bits[d], pw = p.pointer_bits[d], mb = p.mirrors ? 3 : 0;
  std::uint64_t pos = p.level_start[d];
  while (pos < end) {
    WalkNode n;
    n.pos = pos;
    if (end - pos < 8u + cw) return ~std::uint64_t{0};
    n.mask = static_cast<std::uint32_t>(read_bits(p.bits.data(), pos, 8));
    n.count = read_bits(p.bits.data(), pos + 8, cw);
    n.children = static_cast<std::uint32_t>(std::popcount(n.mask));
    const std::uint64_t size = 8u + cw + std::uint64_t{n.children} * (pw + mb);
    if (end - pos < size) return ~std::uint64_t{0};
    std::uint64_t b = pos + 8 + cw;
    for (std::uint32_t j = 0; j < n.children; ++j, b += pw + mb) {
      n.ptr[j] = read_bits(p.bits.data(), b, pw);
      n.m[j] = static_cast<std::uint32_t>(read_bits(p.bits.data(), b + pw, mb));
    }
    if (!fn(static_cast<const WalkNode&>(n))) return pos;
    pos += size;
  }
  return pos;
}

// End bit of inner level d: the next level's start, or bit_count for the last inner level.
inline std::uint64_t level_end(const PackedDagParts& p, std::uint32_t d) {
  return d + 1 < p.level_start.size() ? p.level_start[d + 1] : p.bit_count;
}

}  // namespace voxdag::packed_detail
