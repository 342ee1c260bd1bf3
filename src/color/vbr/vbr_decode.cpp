// The vbr decoder: random access through a coarse bucket index, sequential block decoding.
#include <algorithm>
#include <vector>

#include "vbr_format.hpp"

namespace voxdag::detail::vbr {
namespace {

class VbrDecoder final : public ColorDecoder {
 public:
  VbrDecoder(std::span<const std::uint8_t> payload, const Layout& l) : payload_(payload), l_(l) {
    const std::uint8_t* b = payload_.data();
    macros_ = b + l_.macro_off;
    headers_ = b + l_.header_off;
    colors_ = b + l_.color_off;
    weights_ = b + l_.weight_off;
    // Coarse index: for every 256 colors of a macro block, the block holding its first color
    // (relative to the macro block's first block; at most 16383, so u16). It narrows the binary
    // search to the blocks of one 256-color bucket. 128 bytes per macro block (< 0.07 bits per
    // color), bounded by the payload's own macro headers (16 bytes each).
    buckets_.resize(l_.macros * kBuckets);
    for (std::uint64_t m = 0; m < l_.macros; ++m) {
      const std::uint64_t first = load_le<std::uint64_t>(macros_ + m * 16);
      const std::uint64_t last =
          m + 1 < l_.macros ? load_le<std::uint64_t>(macros_ + m * 16 + 16) : l_.blocks;
      std::uint64_t blk = first;
      for (std::uint32_t k = 0; k < kBuckets; ++k) {
        const std::uint32_t pos = k * kBucketSize;
        while (blk + 1 < last && (header(blk + 1) & 0x3FFF) <= pos) ++blk;
        buckets_[m * kBuckets + k] = static_cast<std::uint16_t>(blk - first);
      }
    }
  }

  std::uint64_t size() const override { return l_.count; }
  std::size_t memory_bytes() const override {
    return payload_.size() + buckets_.size() * sizeof(std::uint16_t);
  }

  Rgb8 at(std::uint64_t i) const override {
    const std::uint64_t m = i / kVbrMacroSize;
    const std::uint32_t local = static_cast<std::uint32_t>(i % kVbrMacroSize);
    const std::uint64_t first = load_le<std::uint64_t>(macros_ + m * 16);
    const std::uint64_t bit0 = load_le<std::uint64_t>(macros_ + m * 16 + 8);
    const std::uint64_t last =
        m + 1 < l_.macros ? load_le<std::uint64_t>(macros_ + m * 16 + 16) : l_.blocks;
    // The block holding `local` lies between the blocks holding the bucket's first color and
    // the next bucket's first color (both inclusive).
    const std::uint32_t k = local / kBucketSize;
    const std::uint16_t* bk = buckets_.data() + m * kBuckets;
    const std::uint64_t lo = first + bk[k];
    const std::uint64_t hi = k + 1 < kBuckets ? std::min(last, first + bk[k + 1] + 1) : last;
    return decode_in_block(find_block(lo, hi, local), bit0, local);
  }

  void decode(std::uint64_t first, std::span<Rgb8> out) const override {
    if (out.empty()) return;
    std::uint64_t i = first;
    std::uint64_t m = i / kVbrMacroSize;
    std::uint32_t local = static_cast<std::uint32_t>(i % kVbrMacroSize);
    std::uint64_t b = load_le<std::uint64_t>(macros_ + m * 16);
    std::uint64_t last =
        m + 1 < l_.macros ? load_le<std::uint64_t>(macros_ + m * 16 + 16) : l_.blocks;
    std::uint64_t bit0 = load_le<std::uint64_t>(macros_ + m * 16 + 8);
    b = find_block(b, last, local);
    std::size_t k = 0;
    while (k < out.size()) {
      const std::uint32_t h = header(b);
      const std::uint32_t start = h & 0x3FFF;
      const std::uint32_t end = b + 1 < last ? (header(b + 1) & 0x3FFF)
                                             : static_cast<std::uint32_t>(macro_size(l_.count, m));
      const std::size_t n = std::min<std::size_t>(end - local, out.size() - k);
      const std::uint32_t color = load_le<std::uint32_t>(colors_ + b * 4);
      const std::uint32_t off = h >> 16;
      if (off == kVbrConstantOffset) {
        std::fill_n(out.begin() + k, n, unpack_constant(color));
      } else {
        const int bpw = static_cast<int>((h >> 14) & 3) + 1;
        const Ends e = unpack_ends(color);
        std::uint64_t bit = bit0 + off + std::uint64_t(local - start) * bpw;
        for (std::size_t j = 0; j < n; ++j, bit += bpw)
          out[k + j] = lerp(e, read_weight(weights_, bit, bpw), bpw);
      }
      k += n;
      local += static_cast<std::uint32_t>(n);
      ++b;
      if (local == end && b == last && k < out.size()) {
        ++m;
        local = 0;
        bit0 = load_le<std::uint64_t>(macros_ + m * 16 + 8);
        last = m + 1 < l_.macros ? load_le<std::uint64_t>(macros_ + m * 16 + 16) : l_.blocks;
      }
    }
  }

 private:
  std::uint32_t header(std::uint64_t b) const { return load_le<std::uint32_t>(headers_ + b * 4); }

  // Largest block in [first, last) with start <= local (the first block starts at 0).
  std::uint64_t find_block(std::uint64_t first, std::uint64_t last, std::uint32_t local) const {
    std::uint64_t lo = first, hi = last;
    while (hi - lo > 1) {
      const std::uint64_t mid = lo + (hi - lo) / 2;
      if ((header(mid) & 0x3FFF) <= local)
        lo = mid;
      else
        hi = mid;
    }
    return lo;
  }

  Rgb8 decode_in_block(std::uint64_t b, std::uint64_t bit0, std::uint32_t local) const {
    const std::uint32_t h = header(b);
    const std::uint32_t color = load_le<std::uint32_t>(colors_ + b * 4);
    const std::uint32_t off = h >> 16;
    if (off == kVbrConstantOffset) return unpack_constant(color);
    const int bpw = static_cast<int>((h >> 14) & 3) + 1;
    const std::uint64_t bit = bit0 + off + std::uint64_t(local - (h & 0x3FFF)) * bpw;
    return lerp(unpack_ends(color), read_weight(weights_, bit, bpw), bpw);
  }

  static constexpr std::uint32_t kBucketSize = 256;
  static constexpr std::uint32_t kBuckets = kVbrMacroSize / kBucketSize;

  std::span<const std::uint8_t> payload_;  // borrowed
  Layout l_;
  std::vector<std::uint16_t> buckets_;  // macros x kBuckets, see the constructor
  const std::uint8_t* macros_ = nullptr;
  const std::uint8_t* headers_ = nullptr;
  const std::uint8_t* colors_ = nullptr;
  const std::uint8_t* weights_ = nullptr;
};

}  // namespace

std::unique_ptr<ColorDecoder> make_decoder(std::span<const std::uint8_t> payload, const Layout& l) {
  return std::unique_ptr<ColorDecoder>(new VbrDecoder(payload, l));
}

}  // namespace voxdag::detail::vbr
