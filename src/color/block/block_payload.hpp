// block_payload.hpp (private) — the block codec's payload layout: header, table and index
// writing, their validation, checksums and the stored probability tables. docs/codecs.md
// ("block") is the byte-level spec; block_codec.hpp the codec's entry points.
//
// Pure functions over caller bytes; thread-safe; errors name the byte offset.
#pragma once

#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

#include "block_codec.hpp"
#include "block_transform.hpp"
#include "coef_coder.hpp"
#include "lossless_coder.hpp"
#include "voxdag/error.hpp"

namespace voxdag::block {

inline constexpr std::size_t kIndexEntryBytes = 8;  // per block: u32 byte size, u32 checksum
// Version 3: blocks per group checksum.
inline constexpr std::size_t kGroupBlocks = 16;

// The checksum of a group of version-3 blocks from their checksums (block_checksum; at most
// kGroupBlocks): low 32 bits of XXH3_64 of those u32s, little-endian, back to back.
std::uint32_t group_checksum(std::span<const std::uint32_t> sums);

// Entries of the table of a payload version: the lossless mode's contexts (2), the lossy
// coder's (1 and 3), those and the merge flags' (4).
constexpr std::size_t table_entries(std::uint32_t version) {
  return version == 2 ? kLosslessContexts : version == 4 ? kAllContexts : kContexts;
}
// Whether a payload version has the compact index and framing (3 and 4).
constexpr bool compact_version(std::uint32_t version) {
  return version == 3 || version == 4;
}
// The coefficient coding of a lossy payload version (1, 3 or 4).
inline CoefFormat coef_format(std::uint32_t version) {
  return version == 4   ? kMergeFlagFormat
         : version == 3 ? CoefFormat(Framing::kCompact)
                        : CoefFormat(Framing::kLzma);
}

// Low 32 bits of XXH3_64 of a block's coded bytes (its index entry's checksum).
std::uint32_t block_checksum(std::span<const std::uint8_t> bytes);

// The header checksum of `head` = header ‖ table ‖ index: low 32 bits of XXH3_64 of table and
// index, seeded by XXH3_64 of the header's first 44 bytes. head.size() >= kBlockHeaderBytes.
std::uint32_t header_checksum(std::span<const std::uint8_t> head);

// Table entries as stored (u8 v: initial probability 16·v + 8 in 1/4096) from the first
// `entries` (<= t.p.size()) of the coder's probabilities (ContextTable or LosslessTable), and
// back (entries past the stored ones: probability 1/2; a payload version never uses them).
template <class Table>
std::vector<std::uint8_t> table_bytes(const Table& t, std::size_t entries) {
  std::vector<std::uint8_t> v(std::min(entries, t.p.size()));
  for (std::size_t i = 0; i < v.size(); ++i)
    v[i] = static_cast<std::uint8_t>(std::clamp((t.p[i] - 8 + 8) / 16, 0, 255));
  return v;
}
template <class Table>
Table table_from_bytes(std::span<const std::uint8_t> bytes) {
  Table t = Table::uniform();
  for (std::size_t i = 0; i < std::min(bytes.size(), t.p.size()); ++i)
    t.p[i] = static_cast<Prob>(16 * bytes[i] + 8);
  return t;
}
// The table of the payload's mode from its stored bytes (the other mode's table stays default:
// the bytes hold one table, sized for the mode).
template <class Table>
Table table_for_mode(std::span<const std::uint8_t> bytes, bool mode) {
  return mode ? table_from_bytes<Table>(bytes) : Table{};
}

// The bytes before the blocks: header, table `tbytes` and index (block `sizes` and checksums
// `sums`), with the header checksum. Version 2 for lossless options, else options.version (1,
// 3 or 4). Allocates the result.
std::vector<std::uint8_t> payload_head(const BlockOptions& options, BlockKeys mode,
                                       std::uint64_t count, const Quantizer& quant,
                                       std::span<const std::uint8_t> tbytes,
                                       std::span<const std::uint32_t> sizes,
                                       std::span<const std::uint32_t> sums);

// What a decoder needs of an accepted payload's header, table and index.
struct PayloadView {
  std::uint64_t count = 0, blocks = 0;
  std::uint32_t block = 0;
  BlockKeys keys = BlockKeys::kPositions;
  Quantizer quant;
  std::uint32_t version = 1;
  bool lossless = false;  // version 2: `ltable` instead of quant and table
  CoefFormat format;      // versions 3 and 4: compact framing; 4: merge flags
  ContextTable table;
  LosslessTable ltable;
  std::vector<std::uint64_t> offsets;  // blocks + 1 byte offsets into the payload
};

// Checks a payload of `count` colors: every header field, the header checksum, each block's
// size and checksum (version 3: each group's), no trailing bytes (O(payload bytes), no
// decoding). `have_keys`: whether the
// caller can give the slots' Morton codes (a Morton-keyed payload needs them). Allocates the
// offsets (8 bytes per block). Errors: kBadMagic, kUnsupported (version, keys), kTruncated,
// kCorrupt, kChecksum, each naming the byte offset.
Result<PayloadView> parse_payload(std::span<const std::uint8_t> p, std::uint64_t count,
                                  bool have_keys);

}  // namespace voxdag::block
