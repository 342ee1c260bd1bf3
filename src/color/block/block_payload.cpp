// The block codec's payload layout: header, table and index (see block_payload.hpp and
// docs/codecs.md).
#include "block_payload.hpp"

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

std::vector<std::uint8_t> payload_head(const BlockOptions& options, BlockKeys mode,
                                       std::uint64_t count, const Quantizer& quant,
                                       std::span<const std::uint8_t> tbytes,
                                       std::span<const std::uint32_t> sizes,
                                       std::span<const std::uint32_t> sums) {
  const std::uint64_t index_at = kBlockHeaderBytes + tbytes.size();
  std::vector<std::uint8_t> out(index_at + sizes.size() * kIndexEntryBytes);
  std::uint8_t* h = out.data();
  store_le<std::uint32_t>(h, kBlockMagic);
  store_le<std::uint32_t>(h + 4, options.lossless ? kBlockVersion : 1);
  store_le<std::uint64_t>(h + 8, count);
  store_le<std::uint32_t>(h + 16, options.block);
  h[20] = static_cast<std::uint8_t>(mode);
  h[21] = options.lossless ? 2 : (options.predict ? 1 : 0);
  store_le<std::uint16_t>(h + 22, 0);
  for (int c = 0; c < 3; ++c) store_le<float>(h + 24 + 4 * c, quant.step[c]);
  store_le<std::uint32_t>(h + 36, static_cast<std::uint32_t>(tbytes.size()));
  store_le<std::uint32_t>(h + 40, 0);
  std::memcpy(h + kBlockHeaderBytes, tbytes.data(), tbytes.size());
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    store_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes, sizes[b]);
    store_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes + 4, sums[b]);
  }
  store_le<std::uint32_t>(h + 44, header_checksum(out));
  return out;
}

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
  if (version != 1 && version != kBlockVersion)
    return fail(ErrorCode::kUnsupported,
                fmt::format("block colors: version {} (this build reads 1 and 2)", version), {}, 4);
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
  // Version 1: bit 0 (prediction); version 2 exactly bit 1 (lossless, never with prediction).
  if ((version == 1 && (flags & ~1u) != 0) || (version == 2 && flags != 2u) ||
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
  if (load_le<std::uint32_t>(h + 40) != 0)
    return fail(ErrorCode::kCorrupt, "block colors: reserved header word is not 0", {}, 40);
  const std::size_t entries = table_entries(v.lossless);
  if (load_le<std::uint32_t>(h + 36) != entries)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: table of {} entries, expected {}",
                            load_le<std::uint32_t>(h + 36), entries),
                {}, 36);
  v.blocks = count / v.block + (count % v.block != 0);
  const std::uint64_t index_at = kBlockHeaderBytes + entries;
  const std::uint64_t data_at = index_at + v.blocks * kIndexEntryBytes;
  if (p.size() < data_at)
    return fail(ErrorCode::kTruncated,
                fmt::format("block colors: payload of {} bytes ends inside its table or index of "
                            "{} blocks",
                            p.size(), v.blocks),
                {}, static_cast<std::int64_t>(p.size()));
  if (header_checksum(p.first(data_at)) != load_le<std::uint32_t>(h + 44))
    return fail(ErrorCode::kChecksum,
                "block colors: header checksum mismatch (header, table or index damaged)", {}, 44);
  if (v.lossless) {
    v.ltable = table_from_bytes<block::LosslessTable>(h + kBlockHeaderBytes);
  } else {
    v.table = table_from_bytes<ContextTable>(h + kBlockHeaderBytes);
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
using block::header_checksum;
using block::kIndexEntryBytes;
using block::table_entries;
using bytes::load_le;
using bytes::store_le;

bool block_payload_fix_checksums(std::span<std::uint8_t> p) {
  if (p.size() < kBlockHeaderBytes) return false;
  std::uint8_t* h = p.data();
  const std::uint64_t count = load_le<std::uint64_t>(h + 8);
  const std::uint32_t block = load_le<std::uint32_t>(h + 16);
  if (block < kBlockMinColors || (block & (block - 1)) != 0 || block > kBlockMaxColors)
    return false;
  const std::uint64_t blocks = count / block + (count % block != 0);
  const std::uint64_t index_at =
      kBlockHeaderBytes + table_entries(load_le<std::uint32_t>(h + 4) == 2);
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
