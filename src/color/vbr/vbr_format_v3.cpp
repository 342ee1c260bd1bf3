// The validation of vbr payload version 3 (vbr_format.hpp, docs/codecs.md "vbr — payload,
// version 3") and its statistics.
#include "vbr_format.hpp"

namespace voxdag::detail::vbr {
// Each chunk's reserved field, group starts, padding and group headers (validate_chunked checks
// the rest).
Result<Layout> validate_v3(std::span<const std::uint8_t> p, std::uint64_t count) {
  const std::uint8_t* base = p.data();
  const std::size_t n = p.size();
  return validate_chunked(
      p, count, kVbrVersion3,
      [&](std::uint64_t m, std::size_t off, std::uint32_t nb, std::uint64_t msize,
          std::size_t limit) -> Result<ChunkRecords> {
        const std::string chunk = "vbr chunk " + std::to_string(m);
        if (load_le<std::uint16_t>(base + off + 2) != 0)
          return at_offset(ErrorCode::kCorrupt, chunk + ": reserved field is not zero", off + 2);
        if (off + v3_records_at(nb) > limit)
          return at_offset(ErrorCode::kTruncated,
                           "vbr payload ends inside " + chunk + "'s group starts or headers", n);
        const std::size_t groups = v3_groups(nb);
        for (std::size_t z = off + 4 + 2 * groups; z < off + v3_headers_at(nb); ++z)
          if (base[z] != 0)
            return at_offset(ErrorCode::kCorrupt, chunk + ": padding is not zero", z);
        std::uint64_t bits = 0, s = 0;
        for (std::size_t g = 0; g < groups; ++g) {
          const std::size_t so = off + 4 + 2 * g, ho = off + v3_headers_at(nb) + 16 * g;
          if (load_le<std::uint16_t>(base + so) != s)
            return at_offset(ErrorCode::kCorrupt,
                             chunk + ": group start disagrees with the blocks before it", so);
          const u128 h = load_v3_header(base + ho);
          if ((static_cast<std::uint64_t>(h) & 0xFFFFF) != bits)
            return at_offset(ErrorCode::kCorrupt,
                             chunk + ": record offset disagrees with the blocks before it", ho);
          if ((h >> 124) != 0)
            return at_offset(ErrorCode::kCorrupt,
                             chunk + ": group header bits 124-127 are not zero", ho + 15);
          for (std::uint32_t k = 0; k < kVbr3GroupBlocks; ++k) {
            const std::uint32_t f = v3_slot(h, static_cast<int>(k));
            const std::size_t fo = ho + (20 + 13 * k) / 8;
            if (g * kVbr3GroupBlocks + k >= nb) {
              if (f != 0)
                return at_offset(ErrorCode::kCorrupt, chunk + ": unused slot is not zero", fo);
              continue;
            }
            const std::uint32_t len = (f >> 3) + 1;
            if (s + len > msize)
              return at_offset(ErrorCode::kCorrupt, chunk + ": blocks run past the macro block",
                               fo);
            bits += v3_record_bits(static_cast<int>(f & 7), len);
            s += len;
          }
        }
        if (s != msize)
          return at_offset(ErrorCode::kCorrupt, chunk + ": blocks end before the macro block does",
                           off + v3_headers_at(nb) + 16 * (groups - 1));
        return ChunkRecords{off + v3_records_at(nb), bits};
      });
}

void stats_v3(std::span<const std::uint8_t> payload, const Layout& l, VbrStats& s) {
  const std::uint8_t* base = payload.data();
  for (std::uint64_t m = 0; m < l.macros; ++m) {
    const std::uint8_t* c = base + load_le<std::uint64_t>(base + l.dir_off + 8 * m);
    const std::uint32_t nb = load_le<std::uint16_t>(c);
    for (std::uint32_t b = 0; b < nb; ++b) {
      const u128 h = load_v3_header(c + v3_headers_at(nb) + 16 * (b / kVbr3GroupBlocks));
      const std::uint32_t f = v3_slot(h, static_cast<int>(b % kVbr3GroupBlocks));
      const int mode = static_cast<int>(f & 7);
      const std::uint32_t len = (f >> 3) + 1;
      const int bpw = kVbr3Width[mode];
      if (kVbr3Shift[mode] != 0)
        ++s.pair_blocks_by_bpw[bpw];
      else
        ++s.blocks_by_bpw[bpw];
      if (mode == 0) {
        ++s.constant_blocks;
        s.constant_colors += len;
      }
      s.weight_bits += bpw * v3_weights(mode, len);
      s.color_bits += mode == 0 ? 24 : 2 * kVbr3EndBits;
    }
    // Chunk header and group starts as shapes, group headers as the record index.
    s.shape_bits += 32 + 16 * v3_groups(nb);
    s.index_bits += 128 * v3_groups(nb);
  }
  s.header_bits = 8 * (kVbr2HeaderBytes + 8 * l.macros);
  s.pad_bits = 8 * payload.size() - s.header_bits - s.shape_bits - s.index_bits - s.color_bits -
               s.weight_bits;
}

}  // namespace voxdag::detail::vbr
