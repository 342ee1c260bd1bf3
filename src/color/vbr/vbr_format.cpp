// The vbr payload's validation (vbr_format.hpp) and its statistics (vbr_payload_stats).
#include "vbr_format.hpp"

namespace voxdag {
namespace detail::vbr {

namespace {

// Version 2 (docs/codecs.md "vbr — payload, version 2"): each chunk's width table, shapes,
// padding and record offsets (validate_chunked checks the rest).
Result<Layout> validate_v2(std::span<const std::uint8_t> p, std::uint64_t count) {
  const std::uint8_t* base = p.data();
  const std::size_t n = p.size();
  return validate_chunked(
      p, count, kVbrVersion2,
      [&](std::uint64_t m, std::size_t off, std::uint32_t nb, std::uint64_t msize,
          std::size_t limit) -> Result<ChunkRecords> {
        const std::uint32_t table = load_le<std::uint16_t>(base + off + 2);
        const int w1 = v2_width(table, 1), w2 = v2_width(table, 2), w3 = v2_width(table, 3);
        if ((table >> 12) != 0 || w1 < 1 || w1 >= w2 || w2 >= w3 || w3 > 4)
          return at_offset(ErrorCode::kCorrupt,
                           "vbr chunk width table is not three increasing widths in 1..4", off + 2);
        if (off + v2_records_at(nb) > limit)
          return at_offset(
              ErrorCode::kTruncated,
              "vbr payload ends inside chunk " + std::to_string(m) + "'s shapes or record offsets",
              n);
        for (std::size_t z = off + 4 + 2 * nb; z < off + v2_groups_at(nb); ++z)
          if (base[z] != 0)
            return at_offset(ErrorCode::kCorrupt, "vbr chunk padding is not zero", z);
        std::uint64_t bits = 0;
        for (std::uint32_t b = 0; b < nb; ++b) {
          const std::size_t so = off + 4 + 2 * b;
          const std::uint32_t shape = load_le<std::uint16_t>(base + so);
          const std::uint32_t start = shape & 0x3FFF;
          const std::uint32_t end = b + 1 < nb ? (load_le<std::uint16_t>(base + so + 2) & 0x3FFF)
                                               : static_cast<std::uint32_t>(msize);
          if (b == 0 && start != 0)
            return at_offset(ErrorCode::kCorrupt, "vbr first block of a chunk does not start at 0",
                             so);
          if (end <= start || end > msize)
            return at_offset(ErrorCode::kCorrupt, "vbr block starts out of order", so);
          if (b % kVbr2GroupBlocks == 0) {
            const std::size_t go = off + v2_groups_at(nb) + 4 * (b / kVbr2GroupBlocks);
            if (load_le<std::uint32_t>(base + go) != bits)
              return at_offset(ErrorCode::kCorrupt,
                               "vbr record offset disagrees with the blocks before it", go);
          }
          bits += v2_record_bits(v2_width(table, shape >> 14), end - start);
        }
        return ChunkRecords{off + v2_records_at(nb), bits};
      });
}

}  // namespace

Result<Layout> validate_chunked(std::span<const std::uint8_t> p, std::uint64_t count,
                                std::uint32_t version, const ChunkCheck& check) {
  const std::size_t n = p.size();
  const std::uint8_t* base = p.data();
  if (n < kVbr2HeaderBytes)
    return at_offset(ErrorCode::kTruncated, "vbr payload shorter than its 32-byte header", n);
  Layout l;
  l.version = version;
  l.count = load_le<std::uint64_t>(base + 8);
  if (l.count != count)
    return at_offset(ErrorCode::kCorrupt,
                     "vbr payload holds " + std::to_string(l.count) + " colors, expected " +
                         std::to_string(count),
                     8);
  if (load_le<std::uint32_t>(base + 20) != 0)
    return at_offset(ErrorCode::kCorrupt, "vbr reserved header field is not zero", 20);
  l.macros = count / kVbrMacroSize + (count % kVbrMacroSize != 0);
  l.dir_off = kVbr2HeaderBytes;
  if (l.macros > (n - kVbr2HeaderBytes) / 8)
    return at_offset(ErrorCode::kTruncated, "vbr payload ends inside the chunk directory", n);
  std::size_t expected = kVbr2HeaderBytes + 8 * l.macros;
  // Every chunk must leave the final 8 bytes of padding after it.
  const std::size_t limit = n >= kVbrWeightPadding ? n - kVbrWeightPadding : 0;
  for (std::uint64_t m = 0; m < l.macros; ++m) {
    const std::size_t dir = kVbr2HeaderBytes + 8 * m;
    const std::uint64_t off = load_le<std::uint64_t>(base + dir);
    if (off != expected)
      return at_offset(ErrorCode::kCorrupt,
                       "vbr chunk " + std::to_string(m) + " does not follow the previous one", dir);
    if (off + 4 > limit)
      return at_offset(ErrorCode::kTruncated,
                       "vbr payload ends inside chunk " + std::to_string(m) + "'s header", n);
    const std::uint64_t msize = macro_size(count, m);
    const std::uint32_t nb = load_le<std::uint16_t>(base + off);
    if (nb == 0 || nb > msize)
      return at_offset(ErrorCode::kCorrupt, "vbr chunk block count out of range", off);
    VOXDAG_ASSIGN_OR_RETURN(const ChunkRecords rec, check(m, off, nb, msize, limit));
    const std::size_t end = (rec.at + (rec.bits + 7) / 8 + 7) / 8 * 8;
    if (end > limit)
      return at_offset(ErrorCode::kTruncated,
                       "vbr payload ends inside chunk " + std::to_string(m) + "'s records", n);
    if (rec.bits % 8 != 0 && (base[rec.at + rec.bits / 8] >> (rec.bits % 8)) != 0)
      return at_offset(ErrorCode::kCorrupt, "vbr chunk padding is not zero", rec.at + rec.bits / 8);
    for (std::size_t z = rec.at + (rec.bits + 7) / 8; z < end; ++z)
      if (base[z] != 0) return at_offset(ErrorCode::kCorrupt, "vbr chunk padding is not zero", z);
    l.blocks += nb;
    expected = end;
  }
  if (expected + kVbrWeightPadding != n)
    return at_offset(expected + kVbrWeightPadding > n ? ErrorCode::kTruncated : ErrorCode::kCorrupt,
                     expected + kVbrWeightPadding > n ? "vbr payload ends inside its final padding"
                                                      : "vbr payload has trailing bytes",
                     std::min(n, expected + kVbrWeightPadding));
  for (std::size_t z = expected; z < n; ++z)
    if (base[z] != 0) return at_offset(ErrorCode::kCorrupt, "vbr final padding is not zero", z);
  if (load_le<std::uint64_t>(base + 24) != l.blocks)
    return at_offset(ErrorCode::kCorrupt, "vbr block count disagrees with the chunks", 24);
  l.total = n;
  return l;
}

Result<Layout> validate(std::span<const std::uint8_t> p, std::uint64_t count) {
  if (p.size() < 8)
    return fail(ErrorCode::kTruncated, "vbr payload shorter than its magic and version", {},
                static_cast<std::int64_t>(p.size()));
  if (load_le<std::uint32_t>(p.data()) != kVbrMagic)
    return fail(ErrorCode::kBadMagic, "not a vbr payload (magic)", {}, 0);
  const std::uint32_t version = load_le<std::uint32_t>(p.data() + 4);
  if (version == kVbrVersion2) return validate_v2(p, count);
  if (version == kVbrVersion3) return validate_v3(p, count);
  if (version != kVbrVersion)
    return fail(ErrorCode::kUnsupported, "unsupported vbr payload version", {}, 4);
  if (p.size() < kVbrHeaderBytes)
    return fail(ErrorCode::kTruncated, "vbr payload shorter than its 40-byte header", {},
                static_cast<std::int64_t>(p.size()));
  Layout l;
  l.count = load_le<std::uint64_t>(p.data() + 8);
  l.blocks = load_le<std::uint64_t>(p.data() + 16);
  l.weight_bits = load_le<std::uint64_t>(p.data() + 24);
  if (l.count != count)
    return fail(ErrorCode::kCorrupt,
                "vbr payload holds " + std::to_string(l.count) + " colors, expected " +
                    std::to_string(count),
                {}, 8);
  if (load_le<std::uint32_t>(p.data() + 36) != 0)
    return fail(ErrorCode::kCorrupt, "vbr reserved header field is not zero", {}, 36);
  l.macros = count / kVbrMacroSize + (count % kVbrMacroSize != 0);
  if (l.blocks > count || l.blocks < l.macros)
    return fail(ErrorCode::kCorrupt, "vbr block count out of range", {}, 16);
  if (l.weight_bits / 4 > count || (l.macros == 0 && l.weight_bits != 0))
    return fail(ErrorCode::kCorrupt, "vbr weight bit count exceeds 4 bits per color", {}, 24);
  // Every size below is now bounded: check each section fits before adding the next.
  const std::size_t n = p.size();
  const std::size_t avail = n - kVbrHeaderBytes;
  if (l.macros > avail / 16)
    return fail(ErrorCode::kTruncated, "vbr payload ends inside the macro headers", {},
                static_cast<std::int64_t>(n));
  l.macro_off = kVbrHeaderBytes;
  l.header_off = l.macro_off + l.macros * 16;
  if (l.blocks > (n - l.header_off) / 8)
    return fail(ErrorCode::kTruncated, "vbr payload ends inside the block table", {},
                static_cast<std::int64_t>(n));
  l.color_off = l.header_off + l.blocks * 4;
  l.weight_off = l.color_off + l.blocks * 4;
  const std::uint64_t weight_bytes =
      l.weight_bits / 8 + (l.weight_bits % 8 != 0) + kVbrWeightPadding;
  if (weight_bytes > n - l.weight_off)
    return fail(ErrorCode::kTruncated, "vbr payload ends inside the weights", {},
                static_cast<std::int64_t>(n));
  l.total = l.weight_off + weight_bytes;
  if (l.total != n)
    return fail(ErrorCode::kCorrupt, "vbr payload has trailing bytes", {},
                static_cast<std::int64_t>(l.total));

  const std::uint8_t* base = p.data();
  for (std::uint64_t m = 0; m < l.macros; ++m) {
    const std::size_t mo = l.macro_off + m * 16;
    const std::uint64_t first = load_le<std::uint64_t>(base + mo);
    const std::uint64_t bit0 = load_le<std::uint64_t>(base + mo + 8);
    std::uint64_t last = l.blocks, bit_end = l.weight_bits;
    if (m + 1 < l.macros) {
      last = load_le<std::uint64_t>(base + mo + 16);
      bit_end = load_le<std::uint64_t>(base + mo + 24);
    }
    if ((m == 0 && (first != 0 || bit0 != 0)))
      return fail(ErrorCode::kCorrupt, "vbr first macro block does not start at zero", {},
                  static_cast<std::int64_t>(mo));
    if (first >= last || last > l.blocks)
      return fail(ErrorCode::kCorrupt, "vbr macro block index out of range", {},
                  static_cast<std::int64_t>(mo));
    if (bit0 > bit_end || bit_end > l.weight_bits)
      return fail(ErrorCode::kCorrupt, "vbr macro weight offset out of range", {},
                  static_cast<std::int64_t>(mo + 8));
    const std::uint64_t msize = macro_size(count, m);
    const std::uint64_t mbits = bit_end - bit0;
    if (last - first > msize)
      return fail(ErrorCode::kCorrupt, "vbr macro block has more blocks than colors", {},
                  static_cast<std::int64_t>(mo));
    std::uint64_t next_bit = 0;
    for (std::uint64_t b = first; b < last; ++b) {
      const std::size_t ho = l.header_off + b * 4;
      const std::uint32_t h = load_le<std::uint32_t>(base + ho);
      const std::uint32_t start = h & 0x3FFF;
      const std::uint32_t end =
          b + 1 < last ? (load_le<std::uint32_t>(base + ho + 4) & 0x3FFF) : std::uint32_t(msize);
      if (b == first && start != 0)
        return fail(ErrorCode::kCorrupt, "vbr first block of a macro block does not start at 0", {},
                    static_cast<std::int64_t>(ho));
      if (end <= start || end > msize)
        return fail(ErrorCode::kCorrupt, "vbr block starts out of order", {},
                    static_cast<std::int64_t>(ho));
      const std::uint32_t off = h >> 16;
      const std::uint32_t bpw = ((h >> 14) & 3) + 1;
      if (off == kVbrConstantOffset) {
        if (((h >> 14) & 3) != 0)
          return fail(ErrorCode::kCorrupt, "vbr constant block with a weight width", {},
                      static_cast<std::int64_t>(ho));
      } else {
        if (std::uint64_t(off) + std::uint64_t(bpw) * (end - start) > mbits)
          return fail(ErrorCode::kCorrupt, "vbr block weights past the end of its macro block", {},
                      static_cast<std::int64_t>(ho));
        // Weights are laid out contiguously in block order.
        if (off != next_bit)
          return fail(ErrorCode::kCorrupt,
                      "vbr block weight offset does not follow the previous block", {},
                      static_cast<std::int64_t>(ho));
        next_bit += std::uint64_t(bpw) * (end - start);
      }
    }
    if (next_bit != mbits)
      return fail(ErrorCode::kCorrupt, "vbr macro block weight size disagrees with its blocks", {},
                  static_cast<std::int64_t>(mo + 8));
  }
  return l;
}

}  // namespace detail::vbr

using bytes::load_le;

namespace {

// Counts one block of width `bpw` and `len` colors.
void count_block(VbrStats& s, int bpw, std::uint64_t len) {
  ++s.blocks_by_bpw[bpw];
  if (bpw == 0) {
    ++s.constant_blocks;
    s.constant_colors += len;
  }
  s.weight_bits += std::uint64_t(bpw) * len;
}

void stats_v1(std::span<const std::uint8_t> payload, const detail::vbr::Layout& l, VbrStats& s) {
  const std::uint8_t* base = payload.data();
  for (std::uint64_t m = 0; m < l.macros; ++m) {
    const std::uint64_t first = load_le<std::uint64_t>(base + l.macro_off + m * 16);
    const std::uint64_t last =
        m + 1 < l.macros ? load_le<std::uint64_t>(base + l.macro_off + m * 16 + 16) : l.blocks;
    for (std::uint64_t b = first; b < last; ++b) {
      const std::uint32_t h = load_le<std::uint32_t>(base + l.header_off + b * 4);
      const std::uint32_t end =
          b + 1 < last ? (load_le<std::uint32_t>(base + l.header_off + b * 4 + 4) & 0x3FFF)
                       : static_cast<std::uint32_t>(detail::vbr::macro_size(l.count, m));
      const bool constant = (h >> 16) == kVbrConstantOffset;
      count_block(s, constant ? 0 : int((h >> 14) & 3) + 1, end - (h & 0x3FFF));
    }
  }
  s.header_bits = 8 * (kVbrHeaderBytes + 16 * l.macros);
  s.shape_bits = 32 * l.blocks;
  s.color_bits = 32 * l.blocks;
  s.pad_bits = 8 * payload.size() - s.header_bits - s.shape_bits - s.color_bits - s.weight_bits;
}

void stats_v2(std::span<const std::uint8_t> payload, const detail::vbr::Layout& l, VbrStats& s) {
  const std::uint8_t* base = payload.data();
  for (std::uint64_t m = 0; m < l.macros; ++m) {
    const std::uint8_t* c = base + load_le<std::uint64_t>(base + l.dir_off + 8 * m);
    const std::uint32_t nb = load_le<std::uint16_t>(c), table = load_le<std::uint16_t>(c + 2);
    for (std::uint32_t b = 0; b < nb; ++b) {
      const std::uint32_t shape = load_le<std::uint16_t>(c + 4 + 2 * b);
      const std::uint32_t end =
          b + 1 < nb ? (load_le<std::uint16_t>(c + 6 + 2 * b) & 0x3FFF)
                     : static_cast<std::uint32_t>(detail::vbr::macro_size(l.count, m));
      const int bpw = detail::vbr::v2_width(table, shape >> 14);
      count_block(s, bpw, end - (shape & 0x3FFF));
      s.color_bits += bpw == 0 ? 24 : 32;
    }
    s.shape_bits += 32 + 16 * nb;
    s.index_bits += 32 * ((nb + kVbr2GroupBlocks - 1) / kVbr2GroupBlocks);
  }
  s.header_bits = 8 * (kVbr2HeaderBytes + 8 * l.macros);
  s.pad_bits = 8 * payload.size() - s.header_bits - s.shape_bits - s.index_bits - s.color_bits -
               s.weight_bits;
}

}  // namespace

Result<VbrStats> vbr_payload_stats(std::span<const std::uint8_t> payload, std::uint64_t count) {
  auto l = detail::vbr::validate(payload, count);
  VOXDAG_RETURN_IF_ERROR(l);
  VbrStats s;
  s.version = l->version;
  s.colors = count;
  s.blocks = l->blocks;
  if (l->version == 1)
    stats_v1(payload, *l, s);
  else if (l->version == 2)
    stats_v2(payload, *l, s);
  else
    detail::vbr::stats_v3(payload, *l, s);
  return s;
}

}  // namespace voxdag
