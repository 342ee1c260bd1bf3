// The vbr decoder of payload version 3 (docs/codecs.md): a chunk per macro block, found through
// the directory; a color's block through an index built at open, one u64 per 256 colors naming
// the block that holds most of them (its record bit, weight width, pair shift, start, length,
// group and slot): when that block holds the color (about 3 lookups in 4 on the jungle 1024³) the
// lookup reads no header; otherwise it walks the chunk's blocks from there through their group
// headers. at_many() looks up many slots with their records prefetched in rounds of 16.
#include <algorithm>
#include <vector>

#include "vbr_format.hpp"

namespace voxdag::detail::vbr {
namespace {

class VbrDecoderV3 final : public ColorDecoder {
 public:
  VbrDecoderV3(std::span<const std::uint8_t> payload, const Layout& l) : payload_(payload), l_(l) {
    const std::uint8_t* base = payload_.data();
    chunks_.resize(l_.macros);
    entries_.assign(l_.macros * kBuckets, 0);
    std::vector<std::uint32_t> best(kBuckets);  // the colors of each bucket its entry's block holds
    for (std::uint64_t m = 0; m < l_.macros; ++m) {
      Chunk& c = chunks_[m];
      const std::uint8_t* p = base + load_le<std::uint64_t>(base + l_.dir_off + 8 * m);
      c.blocks = load_le<std::uint16_t>(p);
      c.groups = static_cast<std::uint32_t>(v3_groups(c.blocks));
      c.starts = p + 4;
      c.headers = p + v3_headers_at(c.blocks);
      c.records = p + v3_records_at(c.blocks);
      std::uint64_t* entry = entries_.data() + m * kBuckets;
      std::fill(best.begin(), best.end(), 0);
      // Every block in order; each bucket keeps the block holding most of its colors (the first
      // of equals).
      std::uint32_t s = 0;
      std::uint64_t bit = 0;
      for (std::uint32_t b = 0; b < c.blocks; ++b) {
        const std::uint32_t g = b / kVbr3GroupBlocks, k = b % kVbr3GroupBlocks;
        const u128 h = load_v3_header(c.headers + 16 * g);
        if (k == 0) bit = static_cast<std::uint64_t>(h) & 0xFFFFF;
        const std::uint32_t f = v3_slot(h, static_cast<int>(k)), mode = f & 7, len = (f >> 3) + 1;
        for (std::uint32_t q = s / kBucketSize; q * kBucketSize < s + len; ++q) {
          const std::uint32_t held =
              std::min(s + len, (q + 1) * kBucketSize) - std::max(s, q * kBucketSize);
          if (held > best[q]) {
            best[q] = held;
            entry[q] = make_entry(bit, mode, s, len, g, k);
          }
        }
        bit += v3_record_bits(static_cast<int>(mode), len);
        s += len;
      }
    }
  }

  std::uint64_t size() const override { return l_.count; }
  std::size_t memory_bytes() const override {
    return payload_.size() + chunks_.size() * sizeof(Chunk) +
           entries_.size() * sizeof(std::uint64_t);
  }

  Rgb8 at(std::uint64_t i) const override { return at_inline(i); }

  // at() for every slot, kBatch slots at a time: first their entries, each block's record line
  // prefetched (independent loads, in flight together), then the colors.
  void at_many(std::span<const std::uint64_t> slots, std::span<Rgb8> out) const override {
    const std::size_t n = std::min(slots.size(), out.size());
    std::uint64_t e[kBatch];
    for (std::size_t first = 0; first < n; first += kBatch) {
      const std::size_t m = std::min<std::size_t>(kBatch, n - first);
      for (std::size_t t = 0; t < m; ++t) {
        const std::uint64_t i = slots[first + t];
        e[t] = entries_[i / kBucketSize];
        __builtin_prefetch(chunks_[i / kVbrMacroSize].records + (e[t] & kBitMask) / 8);
      }
      for (std::size_t t = 0; t < m; ++t) out[first + t] = at_entry(slots[first + t], e[t]);
    }
  }

  void decode(std::uint64_t first, std::span<Rgb8> out) const override {
    std::size_t k = 0;
    std::uint64_t i = first;
    while (k < out.size()) {
      // One group at a time: its blocks from the one holding color i.
      const std::uint64_t m = i / kVbrMacroSize;
      const Chunk& c = chunks_[m];
      std::uint32_t local = static_cast<std::uint32_t>(i % kVbrMacroSize);
      for (std::uint32_t g = group_of(c, entries_[i / kBucketSize], local);
           g < c.groups && k < out.size(); ++g) {
        const u128 h = load_v3_header(c.headers + 16 * g);
        std::uint64_t bit = static_cast<std::uint64_t>(h) & 0xFFFFF;
        std::uint32_t s = start(c, g);
        const std::uint32_t slots =
            std::min<std::uint32_t>(kVbr3GroupBlocks, c.blocks - g * kVbr3GroupBlocks);
        for (std::uint32_t j = 0; j < slots && k < out.size(); ++j) {
          const std::uint32_t f = v3_slot(h, static_cast<int>(j)), mode = f & 7, len = (f >> 3) + 1;
          if (local < s + len) {
            const std::size_t run = std::min<std::size_t>(s + len - local, out.size() - k);
            decode_run(c.records, bit, mode, local - s, out.subspan(k, run));
            k += run;
            local += static_cast<std::uint32_t>(run);
            i += run;
          }
          bit += v3_record_bits(static_cast<int>(mode), len);
          s += len;
        }
      }
    }
  }

 private:
  static constexpr std::uint32_t kBucketSize = 256;
  static constexpr std::uint32_t kBuckets = kVbrMacroSize / kBucketSize;
  static constexpr std::size_t kBatch = 16;  // at_many's slots per prefetch round

  // A bucket's entry (one u64 per 256 colors, built at open, not in the payload): the block
  // holding most of the bucket's colors. Bits 0-19 its record's bit offset within the chunk's
  // records (< 40·16384 < 2^20: a record holds at most 36 + 4·len bits), 20-22 its weight width
  // (0 constant), 23 its pair shift, 24-37 its start within the macro block, 38-47 its length − 1,
  // 48-58 its group (< 2048), 59-61 its slot.
  static constexpr std::uint64_t kBitMask = 0xFFFFF;
  static std::uint64_t make_entry(std::uint64_t bit, std::uint32_t mode, std::uint32_t s,
                                  std::uint32_t len, std::uint32_t g, std::uint32_t k) {
    return bit | std::uint64_t(kVbr3Width[mode]) << 20 | std::uint64_t(kVbr3Shift[mode]) << 23 |
           std::uint64_t(s) << 24 | std::uint64_t(len - 1) << 38 | std::uint64_t(g) << 48 |
           std::uint64_t(k) << 59;
  }
  static std::uint32_t entry_start(std::uint64_t e) { return (e >> 24) & 0x3FFF; }
  static std::uint32_t entry_len(std::uint64_t e) {
    return static_cast<std::uint32_t>((e >> 38) & 0x3FF) + 1;
  }
  static std::uint32_t entry_group(std::uint64_t e) { return (e >> 48) & 0x7FF; }

  struct Chunk {
    const std::uint8_t* records = nullptr;
    const std::uint8_t* starts = nullptr;   // u16 per group
    const std::uint8_t* headers = nullptr;  // 16 bytes per group
    std::uint32_t blocks = 0, groups = 0;
  };

  // at(i): the bucket's entry block when it holds i (about 3 lookups in 4 on the jungle), else
  // the block found from the entry's group (at_slow).
  [[gnu::always_inline]] Rgb8 at_inline(std::uint64_t i) const {
    return at_entry(i, entries_[i / kBucketSize]);
  }
  // at(i) given its bucket's entry e.
  [[gnu::always_inline]] Rgb8 at_entry(std::uint64_t i, std::uint64_t e) const {
    const std::uint32_t j = static_cast<std::uint32_t>(i % kVbrMacroSize) - entry_start(e);
    const Chunk& c = chunks_[i / kVbrMacroSize];
    if (j < entry_len(e)) [[likely]]
      return color(c.records, e, j);
    return at_slow(c, e, static_cast<std::uint32_t>(i % kVbrMacroSize));
  }

  // The color `local` of chunk c when the entry's block does not hold it: a walk over the
  // chunk's blocks from the entry's, forwards or backwards (adding or subtracting record sizes;
  // the group headers give each block's mode and length), to the block holding it. The bucket's
  // blocks are at most 256, 2.5 steps on average on the jungle.
  [[gnu::noinline]] static Rgb8 at_slow(const Chunk& c, std::uint64_t e, std::uint32_t local) {
    std::uint32_t b = entry_group(e) * kVbr3GroupBlocks + static_cast<std::uint32_t>(e >> 59);
    std::uint32_t s = entry_start(e), f = 0;
    std::uint64_t bit = e & kBitMask;
    if (local < s) {
      do {
        f = slot(c, --b);
        s -= (f >> 3) + 1;
        bit -= v3_record_bits(static_cast<int>(f & 7), (f >> 3) + 1);
      } while (local < s);
    } else {
      std::uint32_t len = entry_len(e);
      const auto width = static_cast<std::uint32_t>((e >> 20) & 7);
      const auto shift = static_cast<std::uint32_t>((e >> 23) & 1);
      bit += (width == 0 ? 24 : 2 * kVbr3EndBits) + width * ((len + shift) >> shift);
      s += len;
      for (;;) {
        f = slot(c, ++b);
        len = (f >> 3) + 1;
        if (local < s + len) break;
        bit += v3_record_bits(static_cast<int>(f & 7), len);
        s += len;
      }
    }
    return color(c.records, make_entry(bit, f & 7, 0, 1, 0, 0), local - s);
  }

  // Block b's 13-bit slot field (mode in bits 0-2, length − 1 above) of chunk c: a 4-byte load
  // within its group's header (for slot 7 it reads one byte past the header, which the records
  // or the payload's final padding hold).
  static std::uint32_t slot(const Chunk& c, std::uint32_t b) {
    const std::uint32_t pos = 20 + 13 * (b % kVbr3GroupBlocks);
    return (load_le<std::uint32_t>(c.headers + 16 * (b / kVbr3GroupBlocks) + pos / 8) >>
            (pos % 8)) &
           0x1FFF;
  }

  static std::uint32_t start(const Chunk& c, std::uint32_t g) {
    return load_le<std::uint16_t>(c.starts + 2 * g);
  }

  // The group holding color `local` of the chunk, from the group of the entry of local's bucket
  // (a block of that bucket, so at most 32 groups away).
  static std::uint32_t group_of(const Chunk& c, std::uint64_t e, std::uint32_t local) {
    std::uint32_t g = entry_group(e);
    while (g > 0 && start(c, g) > local) --g;
    while (g + 1 < c.groups && start(c, g + 1) <= local) ++g;
    return g;
  }

  [[gnu::always_inline]] static Ends ends(const std::uint8_t* records, std::uint64_t bit) {
    const std::uint64_t w = read_bits64(records, bit, 2 * kVbr3EndBits);
    Ends e;
    e.a[0] = kExpand6[(w >> 12) & 63];
    e.a[1] = kExpand6[(w >> 6) & 63];
    e.a[2] = kExpand6[w & 63];
    e.b[0] = kExpand6[(w >> 30) & 63];
    e.b[1] = kExpand6[(w >> 24) & 63];
    e.b[2] = kExpand6[(w >> 18) & 63];
    return e;
  }

  // Color j of the block whose record bit, weight width and pair shift entry e holds.
  [[gnu::always_inline]] static Rgb8 color(const std::uint8_t* records, std::uint64_t e,
                                           std::uint32_t j) {
    const std::uint64_t bit = e & kBitMask;
    const int bpw = static_cast<int>((e >> 20) & 7);
    if (bpw == 0) return unpack_rgb24(read_bits(records, bit, 24));
    const std::uint64_t wb = bit + 2 * kVbr3EndBits + std::uint64_t(j >> ((e >> 23) & 1)) * bpw;
    return lerp(ends(records, bit), read_bits(records, wb, bpw), bpw);
  }

  // Colors j, j + 1, ... of that block into out.
  static void decode_run(const std::uint8_t* records, std::uint64_t bit, std::uint32_t mode,
                         std::uint32_t j, std::span<Rgb8> out) {
    if (mode == 0) {
      std::fill(out.begin(), out.end(), unpack_rgb24(read_bits(records, bit, 24)));
      return;
    }
    const int bpw = kVbr3Width[mode], shift = kVbr3Shift[mode];
    const Ends e = ends(records, bit);
    const std::uint64_t w0 = bit + 2 * kVbr3EndBits;
    for (std::size_t q = 0; q < out.size(); ++q, ++j)
      out[q] = lerp(e, read_bits(records, w0 + std::uint64_t(j >> shift) * bpw, bpw), bpw);
  }

  std::span<const std::uint8_t> payload_;  // borrowed
  Layout l_;
  std::vector<Chunk> chunks_;           // one per macro block
  std::vector<std::uint64_t> entries_;  // one per 256 colors: macro m's bucket q at m·64 + q
};

}  // namespace

std::unique_ptr<ColorDecoder> make_decoder_v3(std::span<const std::uint8_t> payload,
                                              const Layout& l) {
  return std::unique_ptr<ColorDecoder>(new VbrDecoderV3(payload, l));
}

}  // namespace voxdag::detail::vbr
