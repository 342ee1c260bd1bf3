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

// Entries of the payload's table: the lossy coder's contexts, or the lossless mode's.
constexpr std::size_t table_entries(bool lossless) {
  return lossless ? kLosslessContexts : kContexts;
}

// Low 32 bits of XXH3_64 of a block's coded bytes (its index entry's checksum).
std::uint32_t block_checksum(std::span<const std::uint8_t> bytes);

// The header checksum of `head` = header ‖ table ‖ index: low 32 bits of XXH3_64 of table and
// index, seeded by XXH3_64 of the header's first 44 bytes. head.size() >= kBlockHeaderBytes.
std::uint32_t header_checksum(std::span<const std::uint8_t> head);

// Table entries as stored (u8 v: initial probability 16·v + 8 in 1/4096) from the coder's
// probabilities (ContextTable or LosslessTable), and back.
template <class Table>
std::vector<std::uint8_t> table_bytes(const Table& t) {
  std::vector<std::uint8_t> v(t.p.size());
  for (std::size_t i = 0; i < t.p.size(); ++i)
    v[i] = static_cast<std::uint8_t>(std::clamp((t.p[i] - 8 + 8) / 16, 0, 255));
  return v;
}
template <class Table>
Table table_from_bytes(const std::uint8_t* p) {
  Table t;
  for (std::size_t i = 0; i < t.p.size(); ++i) t.p[i] = static_cast<Prob>(16 * p[i] + 8);
  return t;
}
// The table of the payload's mode from its stored bytes (the other mode's table stays default:
// the bytes hold one table, sized for the mode).
template <class Table>
Table table_for_mode(std::span<const std::uint8_t> bytes, bool mode) {
  return mode && bytes.size() >= Table{}.p.size() ? table_from_bytes<Table>(bytes.data()) : Table{};
}

// The bytes before the blocks: header, table `tbytes` and index (block `sizes` and checksums
// `sums`), with the header checksum. Version 1 for lossy options, 2 for lossless. Allocates the
// result.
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
  bool lossless = false;             // version 2: `ltable` instead of quant and table
  Framing framing = Framing::kLzma;  // version 3: kCompact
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
