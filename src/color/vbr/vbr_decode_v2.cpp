// The vbr decoder of payload version 2 (docs/codecs.md): a chunk per macro block, found through
// the directory; a block through a coarse bucket index and a binary search of its chunk's shapes;
// its record through the record offset of its group of 8 blocks plus the sizes of at most 7
// blocks before it.
#include <algorithm>
#include <vector>

#include "vbr_format.hpp"

namespace voxdag::detail::vbr {
namespace {

class VbrDecoderV2 final : public ColorDecoder {
 public:
  VbrDecoderV2(std::span<const std::uint8_t> payload, const Layout& l) : payload_(payload), l_(l) {
    const std::uint8_t* base = payload_.data();
    chunks_.resize(l_.macros);
    buckets_.resize(l_.macros * kBuckets);
    for (std::uint64_t m = 0; m < l_.macros; ++m) {
      Chunk& c = chunks_[m];
      c.shapes = base + load_le<std::uint64_t>(base + l_.dir_off + 8 * m);
      c.blocks = load_le<std::uint16_t>(c.shapes);
      c.table = load_le<std::uint16_t>(c.shapes + 2);
      c.groups = c.shapes + v2_groups_at(c.blocks);
      c.records = c.shapes + v2_records_at(c.blocks);
      c.size = static_cast<std::uint32_t>(macro_size(l_.count, m));
      c.shapes += 4;
      // For every 256 colors, the block holding the first of them.
      std::uint32_t blk = 0;
      for (std::uint32_t k = 0; k < kBuckets; ++k) {
        while (blk + 1 < c.blocks && start(c, blk + 1) <= k * kBucketSize) ++blk;
        buckets_[m * kBuckets + k] = static_cast<std::uint16_t>(blk);
      }
    }
  }

  std::uint64_t size() const override { return l_.count; }
  std::size_t memory_bytes() const override {
    return payload_.size() + buckets_.size() * sizeof(std::uint16_t) +
           chunks_.size() * sizeof(Chunk);
  }

  Rgb8 at(std::uint64_t i) const override {
    const std::uint64_t m = i / kVbrMacroSize;
    const std::uint32_t local = static_cast<std::uint32_t>(i % kVbrMacroSize);
    const Chunk& c = chunks_[m];
    const std::uint32_t k = local / kBucketSize;
    const std::uint16_t* bk = buckets_.data() + m * kBuckets;
    const std::uint32_t lo = bk[k];
    const std::uint32_t hi =
        k + 1 < kBuckets ? std::min<std::uint32_t>(c.blocks, bk[k + 1] + 1u) : c.blocks;
    const std::uint32_t b = find_block(c, lo, hi, local);
    return color_in_block(c, b, record_bit(c, b), local);
  }

  void decode(std::uint64_t first, std::span<Rgb8> out) const override {
    if (out.empty()) return;
    std::uint64_t m = first / kVbrMacroSize;
    std::uint32_t local = static_cast<std::uint32_t>(first % kVbrMacroSize);
    const Chunk* c = &chunks_[m];
    std::uint32_t b = find_block(*c, 0, c->blocks, local);
    std::uint64_t bit = record_bit(*c, b);
    std::size_t k = 0;
    while (k < out.size()) {
      const std::uint32_t shape = load_le<std::uint16_t>(c->shapes + 2 * b);
      const std::uint32_t s = shape & 0x3FFF;
      const std::uint32_t end = b + 1 < c->blocks ? start(*c, b + 1) : c->size;
      const std::size_t n = std::min<std::size_t>(end - local, out.size() - k);
      const int bpw = v2_width(c->table, shape >> 14);
      if (bpw == 0) {
        std::fill_n(out.begin() + k, n, unpack_rgb24(read_bits(c->records, bit, 24)));
      } else {
        const Ends e = unpack_ends(read_bits(c->records, bit, 32));
        std::uint64_t wb = bit + 32 + std::uint64_t(local - s) * bpw;
        for (std::size_t j = 0; j < n; ++j, wb += bpw)
          out[k + j] = lerp(e, read_bits(c->records, wb, bpw), bpw);
      }
      k += n;
      local += static_cast<std::uint32_t>(n);
      bit += v2_record_bits(bpw, end - s);
      if (++b == c->blocks && k < out.size()) {
        c = &chunks_[++m];
        b = 0;
        local = 0;
        bit = 0;
      }
    }
  }

 private:
  struct Chunk {
    const std::uint8_t* shapes = nullptr;  // u16 per block
    const std::uint8_t* groups = nullptr;  // u32 record offset per 8 blocks
    const std::uint8_t* records = nullptr;
    std::uint32_t blocks = 0, table = 0, size = 0;
  };

  static std::uint32_t start(const Chunk& c, std::uint32_t b) {
    return load_le<std::uint16_t>(c.shapes + 2 * b) & 0x3FFF;
  }

  // Largest block in [lo, hi) with start <= local (the first block starts at 0).
  static std::uint32_t find_block(const Chunk& c, std::uint32_t lo, std::uint32_t hi,
                                  std::uint32_t local) {
    while (hi - lo > 1) {
      const std::uint32_t mid = lo + (hi - lo) / 2;
      if (start(c, mid) <= local)
        lo = mid;
      else
        hi = mid;
    }
    return lo;
  }

  // The bit offset of block b's record: its group's offset plus the records of the blocks of the
  // group before it.
  static std::uint64_t record_bit(const Chunk& c, std::uint32_t b) {
    const std::uint32_t g = b / kVbr2GroupBlocks;
    std::uint64_t bit = load_le<std::uint32_t>(c.groups + 4 * g);
    std::uint32_t s = start(c, g * kVbr2GroupBlocks);
    for (std::uint32_t j = g * kVbr2GroupBlocks; j < b; ++j) {
      const std::uint32_t shape = load_le<std::uint16_t>(c.shapes + 2 * j);
      const std::uint32_t next = start(c, j + 1);
      bit += v2_record_bits(v2_width(c.table, shape >> 14), next - s);
      s = next;
    }
    return bit;
  }

  static Rgb8 color_in_block(const Chunk& c, std::uint32_t b, std::uint64_t bit,
                             std::uint32_t local) {
    const std::uint32_t shape = load_le<std::uint16_t>(c.shapes + 2 * b);
    const int bpw = v2_width(c.table, shape >> 14);
    if (bpw == 0) return unpack_rgb24(read_bits(c.records, bit, 24));
    const Ends e = unpack_ends(read_bits(c.records, bit, 32));
    const std::uint64_t wb = bit + 32 + std::uint64_t(local - (shape & 0x3FFF)) * bpw;
    return lerp(e, read_bits(c.records, wb, bpw), bpw);
  }

  static constexpr std::uint32_t kBucketSize = 256;
  static constexpr std::uint32_t kBuckets = kVbrMacroSize / kBucketSize;

  std::span<const std::uint8_t> payload_;  // borrowed
  Layout l_;
  std::vector<Chunk> chunks_;           // one per macro block
  std::vector<std::uint16_t> buckets_;  // macros x kBuckets, see the constructor
};

}  // namespace

std::unique_ptr<ColorDecoder> make_decoder_v2(std::span<const std::uint8_t> payload,
                                              const Layout& l) {
  return std::unique_ptr<ColorDecoder>(new VbrDecoderV2(payload, l));
}

}  // namespace voxdag::detail::vbr
