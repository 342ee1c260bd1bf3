// The block codec's payload layout: header, table and index (see block_payload.hpp and
// docs/codecs.md).
#include "block_payload.hpp"

#include <algorithm>
#include <cstring>

#include <fmt/format.h>
#include <xxhash.h>

#include "core/bytes.hpp"  // bytes::load_le / store_le

namespace voxdag::block {

using bytes::load_le;
using bytes::store_le;

std::uint32_t block_checksum(std::span<const std::uint8_t> bytes) {
  return static_cast<std::uint32_t>(XXH3_64bits(bytes.data(), bytes.size()));
}

std::uint32_t header_checksum(std::span<const std::uint8_t> head) {
  const std::uint64_t seed = XXH3_64bits(head.data(), 44);
  return static_cast<std::uint32_t>(
      XXH3_64bits_withSeed(head.data() + kBlockHeaderBytes, head.size() - kBlockHeaderBytes, seed));
}

std::uint32_t group_checksum(std::span<const std::uint32_t> sums) {
  std::uint8_t b[4 * kGroupBlocks];
  for (std::size_t i = 0; i < sums.size(); ++i) store_le<std::uint32_t>(b + 4 * i, sums[i]);
  return static_cast<std::uint32_t>(XXH3_64bits(b, 4 * sums.size()));
}

namespace {

// Appends v as LEB128 (7 bits per byte, low first, bit 7 = more).
void put_varint(std::vector<std::uint8_t>& out, std::uint32_t v) {
  while (v >= 0x80) {
    out.push_back(static_cast<std::uint8_t>(v | 0x80));
    v >>= 7;
  }
  out.push_back(static_cast<std::uint8_t>(v));
}

// The version-3 index: the blocks' sizes as LEB128, then a u32 checksum per group of blocks.
std::vector<std::uint8_t> compact_index(std::span<const std::uint32_t> sizes,
                                        std::span<const std::uint32_t> sums) {
  std::vector<std::uint8_t> out;
  for (const std::uint32_t size : sizes) put_varint(out, size);
  for (std::size_t g = 0; g < sums.size(); g += kGroupBlocks) {
    const std::uint32_t sum =
        group_checksum(sums.subspan(g, std::min(kGroupBlocks, sums.size() - g)));
    const std::size_t at = out.size();
    out.resize(at + 4);
    store_le<std::uint32_t>(out.data() + at, sum);
  }
  return out;
}

}  // namespace

std::vector<std::uint8_t> payload_head(const BlockOptions& options, BlockKeys mode,
                                       std::uint64_t count, const Quantizer& quant,
                                       std::span<const std::uint8_t> tbytes,
                                       std::span<const std::uint32_t> sizes,
                                       std::span<const std::uint32_t> sums) {
  const std::uint32_t version = options.lossless ? kBlockVersion : options.version;
  const bool compact = compact_version(version);
  const std::uint64_t index_at = kBlockHeaderBytes + tbytes.size();
  const std::vector<std::uint8_t> cindex =
      compact ? compact_index(sizes, sums) : std::vector<std::uint8_t>{};
  std::vector<std::uint8_t> out(index_at +
                                (compact ? cindex.size() : sizes.size() * kIndexEntryBytes));
  std::uint8_t* h = out.data();
  store_le<std::uint32_t>(h, kBlockMagic);
  store_le<std::uint32_t>(h + 4, version);
  store_le<std::uint64_t>(h + 8, count);
  store_le<std::uint32_t>(h + 16, options.block);
  h[20] = static_cast<std::uint8_t>(mode);
  h[21] = options.lossless ? 2 : (options.predict ? 1 : 0);
  store_le<std::uint16_t>(h + 22, 0);
  for (int c = 0; c < 3; ++c) store_le<float>(h + 24 + 4 * c, quant.step[c]);
  store_le<std::uint32_t>(h + 36, static_cast<std::uint32_t>(tbytes.size()));
  store_le<std::uint32_t>(h + 40, compact ? static_cast<std::uint32_t>(cindex.size()) : 0);
  bytes::copy_bytes(h + kBlockHeaderBytes, tbytes);
  bytes::copy_bytes(h + index_at, std::span<const std::uint8_t>(cindex));
  for (std::size_t b = 0; !compact && b < sizes.size(); ++b) {
    store_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes, sizes[b]);
    store_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes + 4, sums[b]);
  }
  store_le<std::uint32_t>(h + 44, header_checksum(out));
  return out;
}

namespace {

// The version-3 index of `index_bytes` at `index_at` (its header fields checked, v.blocks set):
// the sizes (canonical LEB128 of at most 4 bytes, filling exactly the bytes before the group
// checksums), every group's checksum and no trailing bytes; fills v.offsets.
Result<void> parse_compact_index(std::span<const std::uint8_t> p, std::uint64_t index_at,
                                 std::uint64_t index_bytes, std::uint64_t data_at, PayloadView& v) {
  const std::uint64_t groups = (v.blocks + kGroupBlocks - 1) / kGroupBlocks;
  const std::uint64_t sums_at = index_at + index_bytes - 4 * groups;
  v.offsets.resize(v.blocks + 1);
  std::uint64_t r = index_at, at = data_at;
  for (std::uint64_t b = 0; b < v.blocks; ++b) {
    const std::uint64_t entry = r;
    std::uint64_t size = 0;
    int shift = 0;
    for (;;) {
      if (r >= sums_at || shift > 21)
        return fail(ErrorCode::kCorrupt,
                    fmt::format("block colors: size of block {} at byte {} is not a LEB128 value "
                                "of at most 4 bytes before the group checksums",
                                b, entry),
                    {}, static_cast<std::int64_t>(entry));
      const std::uint8_t byte = p[r++];
      size |= static_cast<std::uint64_t>(byte & 0x7F) << shift;
      shift += 7;
      if ((byte & 0x80) == 0) {
        if (byte == 0 && r - entry > 1)
          return fail(ErrorCode::kCorrupt,
                      fmt::format("block colors: size of block {} at byte {} is not canonical "
                                  "LEB128",
                                  b, entry),
                      {}, static_cast<std::int64_t>(entry));
        break;
      }
    }
    if (size > p.size() - at)
      return fail(ErrorCode::kCorrupt,
                  fmt::format("block colors: block {} of {} bytes at byte {} runs past the "
                              "payload's {} bytes",
                              b, size, at, p.size()),
                  {}, static_cast<std::int64_t>(entry));
    v.offsets[b] = at;
    at += size;
  }
  v.offsets[v.blocks] = at;
  if (r != sums_at)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: {} bytes between the block sizes and the group "
                            "checksums",
                            sums_at - r),
                {}, static_cast<std::int64_t>(r));
  std::uint32_t sums[kGroupBlocks];
  for (std::uint64_t g = 0; g < groups; ++g) {
    const std::uint64_t first = g * kGroupBlocks;
    const std::size_t n =
        static_cast<std::size_t>(std::min<std::uint64_t>(kGroupBlocks, v.blocks - first));
    for (std::size_t i = 0; i < n; ++i)
      sums[i] = block_checksum(
          p.subspan(v.offsets[first + i], v.offsets[first + i + 1] - v.offsets[first + i]));
    if (group_checksum(std::span<const std::uint32_t>(sums, n)) !=
        load_le<std::uint32_t>(p.data() + sums_at + 4 * g))
      return fail(ErrorCode::kChecksum,
                  fmt::format("block colors: checksum mismatch in blocks {}..{} (bytes {}..{})",
                              first, first + n - 1, v.offsets[first], v.offsets[first + n]),
                  {}, static_cast<std::int64_t>(v.offsets[first]));
  }
  if (at != p.size())
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: {} trailing bytes after the last block", p.size() - at),
                {}, static_cast<std::int64_t>(at));
  return {};
}

}  // namespace

Result<PayloadView> parse_payload(std::span<const std::uint8_t> p, std::uint64_t count,
                                  bool have_keys) {
  PayloadView v;
  if (p.size() < kBlockHeaderBytes) {
    return fail(ErrorCode::kTruncated,
                fmt::format("block colors: payload of {} bytes is shorter than its {}-byte header",
                            p.size(), kBlockHeaderBytes),
                {}, static_cast<std::int64_t>(p.size()));
  }
  const std::uint8_t* h = p.data();
  if (load_le<std::uint32_t>(h) != kBlockMagic)
    return fail(ErrorCode::kBadMagic, "block colors: bad magic (expected \"BLK1\")", {}, 0);
  const std::uint32_t version = load_le<std::uint32_t>(h + 4);
  if (version < 1 || version > 4)
    return fail(ErrorCode::kUnsupported,
                fmt::format("block colors: version {} (this build reads 1 to 4)", version), {}, 4);
  v.version = version;
  v.format = coef_format(version);
  v.count = load_le<std::uint64_t>(h + 8);
  if (v.count != count)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: payload holds {} colors, the scene {}", v.count, count),
                {}, 8);
  v.block = load_le<std::uint32_t>(h + 16);
  if (v.block < kBlockMinColors || v.block > kBlockMaxColors || (v.block & (v.block - 1)) != 0)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: block size {} is not a power of two in [{}, {}]",
                            v.block, kBlockMinColors, kBlockMaxColors),
                {}, 16);
  const std::uint8_t keys = h[20], flags = h[21];
  if (keys > 1)
    return fail(ErrorCode::kCorrupt, fmt::format("block colors: keys {} unknown", keys), {}, 20);
  v.keys = static_cast<BlockKeys>(keys);
  if (v.keys == BlockKeys::kMorton && !have_keys)
    return fail(ErrorCode::kUnsupported,
                "block colors: Morton-keyed payload needs the scene's geometry to decode", {}, 20);
  // Versions 1, 3 and 4: bit 0 (prediction); version 2 exactly bit 1 (lossless, never with
  // prediction).
  if ((version != 2 && (flags & ~1u) != 0) || (version == 2 && flags != 2u) ||
      load_le<std::uint16_t>(h + 22) != 0)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: flags {:#x} invalid in version {} (reserved bits set)",
                            flags, version),
                {}, 21);
  v.quant.predict = (flags & 1u) != 0;
  v.lossless = (flags & 2u) != 0;
  for (int c = 0; c < 3; ++c) {
    const float s = load_le<float>(h + 24 + 4 * c);
    if (!(s >= 1e-3f && s <= 1e6f) || (v.lossless && s != 1.0f))
      return fail(ErrorCode::kCorrupt,
                  fmt::format("block colors: quantization step {} out of [0.001, 1e6] (1 when "
                              "lossless)",
                              s),
                  {}, 24 + 4 * c);
    v.quant.step[c] = s;
  }
  const std::uint32_t index_word = load_le<std::uint32_t>(h + 40);
  if (!compact_version(version) && index_word != 0)
    return fail(ErrorCode::kCorrupt, "block colors: reserved header word is not 0", {}, 40);
  const std::size_t entries = table_entries(version);
  if (load_le<std::uint32_t>(h + 36) != entries)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: table of {} entries, expected {}",
                            load_le<std::uint32_t>(h + 36), entries),
                {}, 36);
  v.blocks = count / v.block + (count % v.block != 0);
  const std::uint64_t index_at = kBlockHeaderBytes + entries;
  const std::uint64_t groups = (v.blocks + kGroupBlocks - 1) / kGroupBlocks;
  if (compact_version(version) &&
      (index_word < v.blocks + 4 * groups || index_word > 4 * v.blocks + 4 * groups))
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: index of {} bytes cannot hold {} blocks' sizes and {} "
                            "group checksums",
                            index_word, v.blocks, groups),
                {}, 40);
  const std::uint64_t data_at =
      index_at + (compact_version(version) ? index_word : v.blocks * kIndexEntryBytes);
  if (p.size() < data_at)
    return fail(ErrorCode::kTruncated,
                fmt::format("block colors: payload of {} bytes ends inside its table or index of "
                            "{} blocks",
                            p.size(), v.blocks),
                {}, static_cast<std::int64_t>(p.size()));
  if (header_checksum(p.first(data_at)) != load_le<std::uint32_t>(h + 44))
    return fail(ErrorCode::kChecksum,
                "block colors: header checksum mismatch (header, table or index damaged)", {}, 44);
  const auto tbytes = p.subspan(kBlockHeaderBytes, entries);
  if (v.lossless) {
    v.ltable = table_from_bytes<block::LosslessTable>(tbytes);
  } else {
    v.table = table_from_bytes<ContextTable>(tbytes);
  }
  if (compact_version(version)) {
    VOXDAG_RETURN_IF_ERROR(parse_compact_index(p, index_at, index_word, data_at, v));
    return v;
  }
  v.offsets.resize(v.blocks + 1);
  std::uint64_t at = data_at;
  for (std::uint64_t b = 0; b < v.blocks; ++b) {
    v.offsets[b] = at;
    const std::uint64_t size = load_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes);
    if (size < 5 || size > p.size() - at)
      return fail(ErrorCode::kCorrupt,
                  fmt::format("block colors: block {} of {} bytes at byte {} runs past the "
                              "payload's {} bytes or is shorter than 5",
                              b, size, at, p.size()),
                  {}, static_cast<std::int64_t>(index_at + b * kIndexEntryBytes));
    const std::uint32_t sum = load_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes + 4);
    if (block_checksum(p.subspan(at, size)) != sum)
      return fail(ErrorCode::kChecksum,
                  fmt::format("block colors: checksum mismatch in block {} (bytes {}..{})", b, at,
                              at + size),
                  {}, static_cast<std::int64_t>(at));
    at += size;
  }
  v.offsets[v.blocks] = at;
  if (at != p.size())
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: {} trailing bytes after the last block", p.size() - at),
                {}, static_cast<std::int64_t>(at));
  return v;
}

// Decodes block b of a parsed payload into out (the block's colors). False when the coded bytes
// are inconsistent (then out holds black).

}  // namespace voxdag::block

namespace voxdag {

using block::block_checksum;
using block::compact_version;
using block::header_checksum;
using block::kIndexEntryBytes;
using block::table_entries;
using bytes::load_le;
using bytes::store_le;

namespace {

// block_payload_fix_checksums for versions 3 and 4 (the index's sizes read as they stand, up to
// where they stop making sense).
bool fix_compact_checksums(std::span<std::uint8_t> p, std::uint64_t blocks,
                           std::uint64_t index_at) {
  const std::uint64_t groups = (blocks + block::kGroupBlocks - 1) / block::kGroupBlocks;
  const std::uint64_t index_bytes = load_le<std::uint32_t>(p.data() + 40);
  if (blocks > p.size() || index_bytes < 4 * groups || index_at + index_bytes > p.size())
    return false;
  const std::uint64_t sums_at = index_at + index_bytes - 4 * groups;
  const std::uint64_t data_at = index_at + index_bytes;
  std::vector<std::uint32_t> sums(blocks, 0);
  std::uint64_t r = index_at, at = data_at;
  for (std::uint64_t b = 0; b < blocks && r < sums_at; ++b) {
    std::uint64_t size = 0;
    for (int shift = 0; r < sums_at && shift < 28; shift += 7) {
      const std::uint8_t byte = p[r++];
      size |= static_cast<std::uint64_t>(byte & 0x7F) << shift;
      if ((byte & 0x80) == 0) break;
    }
    if (size > p.size() - at) break;
    sums[b] = block_checksum(p.subspan(at, size));
    at += size;
  }
  for (std::uint64_t g = 0; g < groups; ++g) {
    const std::size_t n = static_cast<std::size_t>(
        std::min<std::uint64_t>(block::kGroupBlocks, blocks - g * block::kGroupBlocks));
    store_le<std::uint32_t>(
        p.data() + sums_at + 4 * g,
        block::group_checksum(std::span(sums).subspan(g * block::kGroupBlocks, n)));
  }
  store_le<std::uint32_t>(p.data() + 44, header_checksum(p.first(data_at)));
  return true;
}

}  // namespace

bool block_payload_fix_checksums(std::span<std::uint8_t> p) {
  if (p.size() < kBlockHeaderBytes) return false;
  std::uint8_t* h = p.data();
  const std::uint64_t count = load_le<std::uint64_t>(h + 8);
  const std::uint32_t block = load_le<std::uint32_t>(h + 16);
  if (block < kBlockMinColors || (block & (block - 1)) != 0 || block > kBlockMaxColors)
    return false;
  const std::uint64_t blocks = count / block + (count % block != 0);
  const std::uint32_t version = load_le<std::uint32_t>(h + 4);
  const std::uint64_t index_at = kBlockHeaderBytes + table_entries(version);
  if (compact_version(version)) return fix_compact_checksums(p, blocks, index_at);
  if (blocks > p.size() / kIndexEntryBytes) return false;
  const std::uint64_t data_at = index_at + blocks * kIndexEntryBytes;
  if (p.size() < data_at) return false;
  std::uint64_t at = data_at;
  for (std::uint64_t b = 0; b < blocks; ++b) {
    const std::uint64_t size = load_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes);
    if (size > p.size() - at) break;
    store_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes + 4,
                            block_checksum(p.subspan(at, size)));
    at += size;
  }
  store_le<std::uint32_t>(h + 44, header_checksum(p.first(data_at)));
  return true;
}

}  // namespace voxdag
