// The vbr decoder of payload version 3 (docs/codecs.md): a chunk per macro block, found through
// the directory; a color's block through a coarse index built at open (for every 256 colors, the
// group, slot, start and record bit of the block holding the first) and a walk over the slots of
// its group's 128-bit header from there; or, when the color lies in a later group, through the
// chunk's 16-bit group starts and a walk from that group's first slot.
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
    for (std::uint64_t m = 0; m < l_.macros; ++m) {
      Chunk& c = chunks_[m];
      const std::uint8_t* p = base + load_le<std::uint64_t>(base + l_.dir_off + 8 * m);
      c.blocks = load_le<std::uint16_t>(p);
      c.groups = static_cast<std::uint32_t>(v3_groups(c.blocks));
      c.starts = p + 4;
      c.headers = p + v3_headers_at(c.blocks);
      c.records = p + v3_records_at(c.blocks);
      c.size = static_cast<std::uint32_t>(macro_size(l_.count, m));
      // Every block in order; the bucket of each color 256k that it holds.
      std::uint32_t s = 0, next = 0;
      std::uint64_t bit = 0;
      for (std::uint32_t b = 0; b < c.blocks; ++b) {
        const std::uint32_t g = b / kVbr3GroupBlocks, k = b % kVbr3GroupBlocks;
        const u128 h = load_v3_header(c.headers + 16 * g);
        if (k == 0) bit = static_cast<std::uint64_t>(h) & 0xFFFFF;
        const std::uint32_t f = v3_slot(h, static_cast<int>(k)), len = (f >> 3) + 1;
        for (; next < kBuckets && next * kBucketSize < s + len; ++next)
          c.entry[next] = {static_cast<std::uint16_t>(g | k << 12), static_cast<std::uint16_t>(s),
                           static_cast<std::uint32_t>(bit)};
        bit += v3_record_bits(static_cast<int>(f & 7), len);
        s += len;
      }
    }
  }

  std::uint64_t size() const override { return l_.count; }
  std::size_t memory_bytes() const override {
    return payload_.size() + chunks_.size() * sizeof(Chunk);
  }

  Rgb8 at(std::uint64_t i) const override {
    const Chunk& c = chunks_[i / kVbrMacroSize];
    const std::uint32_t local = static_cast<std::uint32_t>(i % kVbrMacroSize);
    const Entry e = c.entry[local / kBucketSize];
    std::uint32_t g = e.group_slot & 0xFFF, k = e.group_slot >> 12, s = e.start;
    std::uint64_t bit = e.bit;
    const bool later = g + 1 < c.groups && start(c, g + 1) <= local;
    if (later) {
      g = group_of(c, local);
      k = 0;
      s = start(c, g);
    }
    const u128 h = load_v3_header(c.headers + 16 * g);
    if (later) bit = static_cast<std::uint64_t>(h) & 0xFFFFF;
    // The group's blocks cover [start(g), start(g + 1)) (validated), which holds local: the walk
    // ends within the group's 8 slots.
    for (u128 slots = h >> (20 + 13 * k);; slots >>= 13) {
      const std::uint32_t f = static_cast<std::uint32_t>(slots) & 0x1FFF;
      const std::uint32_t mode = f & 7, len = (f >> 3) + 1;
      if (local < s + len) return color(c.records, bit, mode, local - s);
      bit += v3_record_bits(static_cast<int>(mode), len);
      s += len;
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
      for (std::uint32_t g = group_of(c, local); g < c.groups && k < out.size(); ++g) {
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

  // The block holding a bucket's first color: its group (bits 0-11) and slot (bits 12-14), its
  // start within the macro block and its record's bit offset within the records.
  struct Entry {
    std::uint16_t group_slot = 0, start = 0;
    std::uint32_t bit = 0;
  };

  struct Chunk {
    const std::uint8_t* starts = nullptr;   // u16 per group
    const std::uint8_t* headers = nullptr;  // 16 bytes per group
    const std::uint8_t* records = nullptr;
    std::uint32_t blocks = 0, groups = 0, size = 0;
    Entry entry[kBuckets];  // for the colors 256k
  };

  static std::uint32_t start(const Chunk& c, std::uint32_t g) {
    return load_le<std::uint16_t>(c.starts + 2 * g);
  }

  // The group holding color `local` of the chunk: its bucket's group, then the groups after it
  // while they start at or before local (a bucket spans 256 colors, most groups more).
  static std::uint32_t group_of(const Chunk& c, std::uint32_t local) {
    std::uint32_t g = c.entry[local / kBucketSize].group_slot & 0xFFF;
    while (g + 1 < c.groups && start(c, g + 1) <= local) ++g;
    return g;
  }

  static Ends ends(const std::uint8_t* records, std::uint64_t bit) {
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

  // Color j of the block of `mode` whose record starts at `bit`.
  static Rgb8 color(const std::uint8_t* records, std::uint64_t bit, std::uint32_t mode,
                    std::uint32_t j) {
    if (mode == 0) return unpack_rgb24(read_bits(records, bit, 24));
    const int bpw = kVbr3Width[mode];
    const std::uint64_t wb = bit + 2 * kVbr3EndBits + std::uint64_t(j >> kVbr3Shift[mode]) * bpw;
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
  std::vector<Chunk> chunks_;  // one per macro block
};

}  // namespace

std::unique_ptr<ColorDecoder> make_decoder_v3(std::span<const std::uint8_t> payload,
                                              const Layout& l) {
  return std::unique_ptr<ColorDecoder>(new VbrDecoderV3(payload, l));
}

}  // namespace voxdag::detail::vbr
