// The vbr payload's validation (vbr_format.hpp) and its statistics (vbr_payload_stats).
#include "vbr_format.hpp"

namespace voxdag {
namespace detail::vbr {

Result<Layout> validate(std::span<const std::uint8_t> p, std::uint64_t count) {
  if (p.size() < kVbrHeaderBytes)
    return fail(ErrorCode::kTruncated, "vbr payload shorter than its 40-byte header", {},
                static_cast<std::int64_t>(p.size()));
  if (load_le<std::uint32_t>(p.data()) != kVbrMagic)
    return fail(ErrorCode::kBadMagic, "not a vbr payload (magic)", {}, 0);
  if (load_le<std::uint32_t>(p.data() + 4) != kVbrVersion)
    return fail(ErrorCode::kUnsupported, "unsupported vbr payload version", {}, 4);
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

Result<VbrStats> vbr_payload_stats(std::span<const std::uint8_t> payload, std::uint64_t count) {
  auto l = detail::vbr::validate(payload, count);
  VOXDAG_RETURN_IF_ERROR(l);
  VbrStats s;
  s.colors = count;
  s.blocks = l->blocks;
  s.weight_bits = l->weight_bits;
  const std::uint8_t* base = payload.data();
  for (std::uint64_t m = 0; m < l->macros; ++m) {
    const std::uint64_t first = load_le<std::uint64_t>(base + l->macro_off + m * 16);
    const std::uint64_t last =
        m + 1 < l->macros ? load_le<std::uint64_t>(base + l->macro_off + m * 16 + 16) : l->blocks;
    for (std::uint64_t b = first; b < last; ++b) {
      const std::uint32_t h = load_le<std::uint32_t>(base + l->header_off + b * 4);
      const std::uint32_t end =
          b + 1 < last ? (load_le<std::uint32_t>(base + l->header_off + b * 4 + 4) & 0x3FFF)
                       : static_cast<std::uint32_t>(detail::vbr::macro_size(count, m));
      if ((h >> 16) == kVbrConstantOffset) {
        ++s.constant_blocks;
        ++s.blocks_by_bpw[0];
        s.constant_colors += end - (h & 0x3FFF);
      } else {
        ++s.blocks_by_bpw[((h >> 14) & 3) + 1];
      }
    }
  }
  return s;
}

}  // namespace voxdag
