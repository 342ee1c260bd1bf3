// voxdag/node_layout.hpp — the one home of the inner-node word layout and the brick slot rule.
//
// Every reader (the DagViews, Dag's queries, the validator) and every writer (the builder) of
// the node words goes through these functions; docs/format.md describes the same layout byte by
// byte. All words are little-endian uint32 in files; in memory they are plain uint32.
//
//   counts variant:  [mask | count<<8] [escape index]? [child pointer] x popcount(mask)
//       count is v (color slots of the subgraph) when below kCountEscape; the value kCountEscape
//       means "escaped": the next word indexes Dag::big_counts(), which holds the 64-bit v.
//   prefix variant:  [mask | wide<<8]  ([child pointer] [prefix lo] [prefix hi]?) x popcount(mask)
//       prefix = sum of v over the preceding existing siblings; 2 words when wide == 1 (the
//       node's v does not fit in 32 bits), else 1 word. Header bits 9..31 are zero.
//
// Offsets below are in words from the node's first (header) word. All functions are constexpr,
// O(1), allocation-free and thread-safe; none checks its input (the validator does that with
// these same functions), so callers pass headers of well-formed nodes or check first.
#pragma once

#include <bit>
#include <cstdint>

namespace voxdag {

inline constexpr std::uint32_t kCountEscape = 0xFFFFFF;

namespace node_layout {

inline constexpr std::uint32_t kMaskBits = 8;  // header bits 0..7: the child mask
inline constexpr std::uint32_t kMaskField = (1u << kMaskBits) - 1;
inline constexpr std::uint32_t kWideFlag = 1u << kMaskBits;  // prefix variant: 64-bit prefixes
// The smallest node is 2 words (counts variant, one child, no escape; a prefix node is 3).
inline constexpr std::uint32_t kMinNodeWords = 2;
static_assert(kCountEscape == (0xFFFFFFFFu >> kMaskBits), "the count field is the header's rest");

// ---- both variants -------------------------------------------------------------------------

// The 8-bit child mask of a header word (bit c set when child c exists).
constexpr std::uint32_t mask(std::uint32_t header) {
  return header & kMaskField;
}
// Number of existing children.
constexpr std::uint32_t child_count(std::uint32_t header) {
  return static_cast<std::uint32_t>(std::popcount(mask(header)));
}
// Rank of child c among the existing children: the number of existing children before it.
constexpr std::uint32_t child_rank(std::uint32_t mask, std::uint32_t c) {
  return static_cast<std::uint32_t>(std::popcount(mask & ((1u << c) - 1)));
}

// ---- counts variant ------------------------------------------------------------------------

// True when v needs the escape word (a count of kCountEscape or more).
constexpr bool count_needs_escape(std::uint64_t v) {
  return v >= kCountEscape;
}
// The header word of a counts node; the escape index word follows when count_needs_escape(v).
constexpr std::uint32_t counts_header(std::uint32_t mask, std::uint64_t v) {
  return mask | (count_needs_escape(v) ? kCountEscape : static_cast<std::uint32_t>(v)) << kMaskBits;
}
// The count field (v, or kCountEscape for an escaped node).
constexpr std::uint32_t count_field(std::uint32_t header) {
  return header >> kMaskBits;
}
constexpr bool count_escaped(std::uint32_t header) {
  return count_field(header) == kCountEscape;
}
// Offset of the escape index word (valid when count_escaped(header)).
inline constexpr std::uint32_t kEscapeWord = 1;
// Offset of the first child pointer; child pointer j is at counts_first_child(header) + j.
constexpr std::uint32_t counts_first_child(std::uint32_t header) {
  return 1 + (count_escaped(header) ? 1 : 0);
}
// Words of a counts node with `children` children and slot count v.
constexpr std::uint64_t counts_node_words(std::uint32_t children, std::uint64_t v) {
  return 1 + (count_needs_escape(v) ? 1 : 0) + std::uint64_t{children};
}

// ---- prefix variant ------------------------------------------------------------------------

// True when v needs 64-bit prefixes.
constexpr bool prefix_needs_wide(std::uint64_t v) {
  return v > 0xFFFFFFFFull;
}
// The header word of a prefix node.
constexpr std::uint32_t prefix_header(std::uint32_t mask, std::uint64_t v) {
  return mask | (prefix_needs_wide(v) ? kWideFlag : 0u);
}
constexpr bool prefix_wide(std::uint32_t header) {
  return (header & kWideFlag) != 0;
}
// True when a prefix header sets bits above the wide flag (a corrupt node).
constexpr bool prefix_unknown_flags(std::uint32_t header) {
  return (header >> (kMaskBits + 1)) != 0;
}
// Words per child entry: pointer, prefix low word, and the high word when wide.
constexpr std::uint32_t prefix_stride(std::uint32_t header) {
  return prefix_wide(header) ? 3 : 2;
}
// Offset of child entry `rank` (its pointer word; the prefix words follow).
constexpr std::uint32_t prefix_entry(std::uint32_t header, std::uint32_t rank) {
  return 1 + rank * prefix_stride(header);
}
// Offsets inside an entry.
inline constexpr std::uint32_t kEntryPrefixLo = 1, kEntryPrefixHi = 2;
// Words of a prefix node with `children` children and slot count v.
constexpr std::uint64_t prefix_node_words(std::uint32_t children, std::uint64_t v) {
  return 1 + std::uint64_t{children} * (prefix_needs_wide(v) ? 3 : 2);
}
// The prefix of the entry whose pointer word is at `entry` (a pointer to it).
constexpr std::uint64_t prefix_value(std::uint32_t header, const std::uint32_t* entry) {
  std::uint64_t p = entry[kEntryPrefixLo];
  if (prefix_wide(header)) p |= std::uint64_t{entry[kEntryPrefixHi]} << 32;
  return p;
}

static_assert(counts_node_words(1, 0) == kMinNodeWords && prefix_node_words(1, 0) == 3);
static_assert(prefix_entry(kWideFlag | 0xff, 7) + 3 == prefix_node_words(8, 1ull << 32));
static_assert(counts_first_child(counts_header(0xff, kCountEscape)) + 8 ==
              counts_node_words(8, kCountEscape));
static_assert(count_field(counts_header(1, kCountEscape - 1)) == kCountEscape - 1);

}  // namespace node_layout

// Color slots in the subgraph of a brick with this mask: its voxels, plus with mips the brick
// itself and each non-empty 2x2x2 sub-cube. O(1), used on every query and ray.
constexpr std::uint64_t brick_slot_count(std::uint64_t mask, bool mips) {
  auto v = static_cast<std::uint64_t>(std::popcount(mask));
  if (mips) {
    v += 1;
    for (int s = 0; s < 8; ++s) v += ((mask >> (8 * s)) & 0xff) != 0;
  }
  return v;
}

}  // namespace voxdag
