// The vbr color codec: variable-bit-rate blocks in the layout of Dolonius et al. (i3D 2017).
// See vbr_codec.hpp for the payload and docs/codecs.md for the encoder.
#include "vbr_codec.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "color/codec_options.hpp"

namespace voxdag {

static_assert(std::endian::native == std::endian::little, "payload loads assume little-endian");

namespace {

using codec_bytes::load;
using codec_bytes::store;

// ---- shared decoding arithmetic (the encoder measures error with exactly these) ----------------

constexpr std::array<std::uint8_t, 32> make_expand5() {
  std::array<std::uint8_t, 32> t{};
  for (int v = 0; v < 32; ++v) t[v] = static_cast<std::uint8_t>((v * 255 + 15) / 31);
  return t;
}
constexpr std::array<std::uint8_t, 64> make_expand6() {
  std::array<std::uint8_t, 64> t{};
  for (int v = 0; v < 64; ++v) t[v] = static_cast<std::uint8_t>((v * 255 + 31) / 63);
  return t;
}
constexpr auto kExpand5 = make_expand5();
constexpr auto kExpand6 = make_expand6();

struct Ends {
  int a[3], b[3];
};

inline Ends unpack_ends(std::uint32_t word) {
  Ends e;
  e.a[0] = kExpand5[(word >> 11) & 31];
  e.a[1] = kExpand6[(word >> 5) & 63];
  e.a[2] = kExpand5[word & 31];
  e.b[0] = kExpand5[(word >> 27) & 31];
  e.b[1] = kExpand6[(word >> 21) & 63];
  e.b[2] = kExpand5[(word >> 16) & 31];
  return e;
}

inline Rgb8 unpack_constant(std::uint32_t word) {
  const std::uint32_t r = word & 1023, g = (word >> 10) & 4095, b = (word >> 22) & 1023;
  return {static_cast<std::uint8_t>((r * 255 + 511) / 1023),
          static_cast<std::uint8_t>((g * 255 + 2047) / 4095),
          static_cast<std::uint8_t>((b * 255 + 511) / 1023)};
}

// round((a·(M−w) + b·w) / M) for M = 2^bpw − 1 via a multiply: exact for numerators < 2^12,
// checked below for every value that can occur.
constexpr std::uint32_t kRecip[5] = {0, 1u << 20, (1u << 20) / 3 + 1, (1u << 20) / 7 + 1,
                                     (1u << 20) / 15 + 1};
constexpr bool check_recip() {
  for (int bpw = 1; bpw <= 4; ++bpw) {
    const std::uint32_t m = (1u << bpw) - 1;
    for (std::uint32_t x = 0; x <= 255 * m + m / 2; ++x)
      if ((x * kRecip[bpw]) >> 20 != x / m) return false;
  }
  return true;
}
static_assert(check_recip());

inline int lerp_channel(int a, int b, std::uint32_t w, int bpw) {
  const std::uint32_t m = (1u << bpw) - 1;
  const std::uint32_t x =
      static_cast<std::uint32_t>(a) * (m - w) + static_cast<std::uint32_t>(b) * w + m / 2;
  return static_cast<int>((x * kRecip[bpw]) >> 20);
}

inline Rgb8 lerp(const Ends& e, std::uint32_t w, int bpw) {
  return {static_cast<std::uint8_t>(lerp_channel(e.a[0], e.b[0], w, bpw)),
          static_cast<std::uint8_t>(lerp_channel(e.a[1], e.b[1], w, bpw)),
          static_cast<std::uint8_t>(lerp_channel(e.a[2], e.b[2], w, bpw))};
}

inline std::uint32_t read_weight(const std::uint8_t* weights, std::uint64_t bit, int bpw) {
  const std::uint32_t two = load<std::uint16_t>(weights + (bit >> 3));
  return (two >> (bit & 7)) & ((1u << bpw) - 1);
}

// ---- validated view of a payload -------------------------------------------------------------

struct Layout {
  std::uint64_t count = 0, macros = 0, blocks = 0, weight_bits = 0;
  std::size_t macro_off = 0, header_off = 0, color_off = 0, weight_off = 0, total = 0;
};

std::uint64_t macro_size(std::uint64_t count, std::uint64_t m) {
  return std::min<std::uint64_t>(kVbrMacroSize, count - m * kVbrMacroSize);
}

// Checks every field that at() and decode() rely on. O(blocks), no allocation.
Result<Layout> validate(std::span<const std::uint8_t> p, std::uint64_t count) {
  if (p.size() < kVbrHeaderBytes)
    return fail(ErrorCode::kTruncated, "vbr payload shorter than its 40-byte header", {},
                static_cast<std::int64_t>(p.size()));
  if (load<std::uint32_t>(p.data()) != kVbrMagic)
    return fail(ErrorCode::kBadMagic, "not a vbr payload (magic)", {}, 0);
  if (load<std::uint32_t>(p.data() + 4) != kVbrVersion)
    return fail(ErrorCode::kUnsupported, "unsupported vbr payload version", {}, 4);
  Layout l;
  l.count = load<std::uint64_t>(p.data() + 8);
  l.blocks = load<std::uint64_t>(p.data() + 16);
  l.weight_bits = load<std::uint64_t>(p.data() + 24);
  if (l.count != count)
    return fail(ErrorCode::kCorrupt,
                "vbr payload holds " + std::to_string(l.count) + " colors, expected " +
                    std::to_string(count),
                {}, 8);
  if (load<std::uint32_t>(p.data() + 36) != 0)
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
    const std::uint64_t first = load<std::uint64_t>(base + mo);
    const std::uint64_t bit0 = load<std::uint64_t>(base + mo + 8);
    std::uint64_t last = l.blocks, bit_end = l.weight_bits;
    if (m + 1 < l.macros) {
      last = load<std::uint64_t>(base + mo + 16);
      bit_end = load<std::uint64_t>(base + mo + 24);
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
      const std::uint32_t h = load<std::uint32_t>(base + ho);
      const std::uint32_t start = h & 0x3FFF;
      const std::uint32_t end =
          b + 1 < last ? (load<std::uint32_t>(base + ho + 4) & 0x3FFF) : std::uint32_t(msize);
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
      const std::uint64_t first = load<std::uint64_t>(macros_ + m * 16);
      const std::uint64_t last =
          m + 1 < l_.macros ? load<std::uint64_t>(macros_ + m * 16 + 16) : l_.blocks;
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
    const std::uint64_t first = load<std::uint64_t>(macros_ + m * 16);
    const std::uint64_t bit0 = load<std::uint64_t>(macros_ + m * 16 + 8);
    const std::uint64_t last =
        m + 1 < l_.macros ? load<std::uint64_t>(macros_ + m * 16 + 16) : l_.blocks;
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
    std::uint64_t b = load<std::uint64_t>(macros_ + m * 16);
    std::uint64_t last = m + 1 < l_.macros ? load<std::uint64_t>(macros_ + m * 16 + 16) : l_.blocks;
    std::uint64_t bit0 = load<std::uint64_t>(macros_ + m * 16 + 8);
    b = find_block(b, last, local);
    std::size_t k = 0;
    while (k < out.size()) {
      const std::uint32_t h = header(b);
      const std::uint32_t start = h & 0x3FFF;
      const std::uint32_t end = b + 1 < last ? (header(b + 1) & 0x3FFF)
                                             : static_cast<std::uint32_t>(macro_size(l_.count, m));
      const std::size_t n = std::min<std::size_t>(end - local, out.size() - k);
      const std::uint32_t color = load<std::uint32_t>(colors_ + b * 4);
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
        bit0 = load<std::uint64_t>(macros_ + m * 16 + 8);
        last = m + 1 < l_.macros ? load<std::uint64_t>(macros_ + m * 16 + 16) : l_.blocks;
      }
    }
  }

 private:
  std::uint32_t header(std::uint64_t b) const { return load<std::uint32_t>(headers_ + b * 4); }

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
    const std::uint32_t color = load<std::uint32_t>(colors_ + b * 4);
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

// ---- encoder -----------------------------------------------------------------------------------

inline int dist2(Rgb8 a, Rgb8 b) {
  const int dr = int(a.r) - b.r, dg = int(a.g) - b.g, db = int(a.b) - b.b;
  return dr * dr + dg * dg + db * db;
}

std::uint32_t pack_constant(double r, double g, double b) {
  auto q = [](double v, int levels) {
    return static_cast<std::uint32_t>(std::lround(std::clamp(v, 0.0, 255.0) * levels / 255.0));
  };
  return q(r, 1023) | q(g, 4095) << 10 | q(b, 1023) << 22;
}

std::uint32_t pack565(const double c[3]) {
  auto q = [](double v, int levels) {
    return static_cast<std::uint32_t>(std::lround(std::clamp(v, 0.0, 255.0) * levels / 255.0));
  };
  return q(c[0], 31) << 11 | q(c[1], 63) << 5 | q(c[2], 31);
}

// A block's encoder: the colors of one macro block and the error bound in squared 8-bit units.
struct BlockFitter {
  const Rgb8* colors;
  std::int64_t limit2;  // largest allowed squared distance (0–255 scale)
  bool inset = false;   // also try endpoints inset by half a weight step
  bool lsq = false;     // also try least-squares endpoints for the extreme fit's weights

  // Squared error of [s, e) under `word` at `bpw` (0 = constant); *valid: all within the bound.
  std::int64_t sse(std::uint32_t s, std::uint32_t e, int bpw, std::uint32_t word,
                   bool* valid) const {
    std::int64_t sum = 0;
    *valid = true;
    const Ends en = unpack_ends(word);
    const Rgb8 c = unpack_constant(word);
    for (std::uint32_t i = s; i < e; ++i) {
      int d = 0;
      if (bpw == 0) {
        d = dist2(colors[i], c);
      } else {
        best_weight(en, colors[i], bpw, &d);
      }
      *valid = *valid && d <= limit2;
      sum += d;
    }
    return sum;
  }

  // refine=1: the block's word moved towards the least-squares optimum while every color stays
  // within the bound. Constant: the mean on the 10-12-10 grid. Weighted: for the current weights,
  // the endpoints minimizing the squared error (2x2 normal equations per channel), quantized to
  // RGB565, weights recomputed; kept only when valid and strictly better; at most 3 rounds.
  std::uint32_t refine(std::uint32_t s, std::uint32_t e, int bpw, std::uint32_t word) const {
    bool valid = true;
    std::int64_t best = sse(s, e, bpw, word, &valid);
    if (bpw == 0) {
      double sum[3] = {0, 0, 0};
      for (std::uint32_t i = s; i < e; ++i) {
        sum[0] += colors[i].r;
        sum[1] += colors[i].g;
        sum[2] += colors[i].b;
      }
      const double n = e - s;
      const std::uint32_t cand = pack_constant(sum[0] / n, sum[1] / n, sum[2] / n);
      if (cand != word && sse(s, e, 0, cand, &valid) < best && valid) return cand;
      return word;
    }
    const double m = double((1u << bpw) - 1);
    for (int round = 0; round < 3; ++round) {
      const Ends en = unpack_ends(word);
      double s00 = 0, s01 = 0, s11 = 0, r0[3] = {0, 0, 0}, r1[3] = {0, 0, 0};
      for (std::uint32_t i = s; i < e; ++i) {
        int d = 0;
        const double t = best_weight(en, colors[i], bpw, &d) / m, u = 1 - t;
        const double c[3] = {double(colors[i].r), double(colors[i].g), double(colors[i].b)};
        s00 += u * u;
        s01 += u * t;
        s11 += t * t;
        for (int k = 0; k < 3; ++k) {
          r0[k] += u * c[k];
          r1[k] += t * c[k];
        }
      }
      const double det = s00 * s11 - s01 * s01;
      if (std::abs(det) < 1e-9) break;
      double a[3], b[3];
      for (int k = 0; k < 3; ++k) {
        a[k] = (s11 * r0[k] - s01 * r1[k]) / det;
        b[k] = (s00 * r1[k] - s01 * r0[k]) / det;
      }
      const std::uint32_t cand = pack565(a) | pack565(b) << 16;
      if (cand == word) break;
      const std::int64_t err = sse(s, e, bpw, cand, &valid);
      if (!valid || err >= best) break;
      best = err;
      word = cand;
    }
    return word;
  }

  // Best weight of color c for endpoints e: the projection rounded, then w−1, w, w+1.
  std::uint32_t best_weight(const Ends& e, Rgb8 c, int bpw, int* err2) const {
    const std::uint32_t m = (1u << bpw) - 1;
    const int d0 = e.b[0] - e.a[0], d1 = e.b[1] - e.a[1], d2 = e.b[2] - e.a[2];
    const int dd = d0 * d0 + d1 * d1 + d2 * d2;
    std::int64_t w0 = 0;
    if (dd > 0) {
      const int t = (int(c.r) - e.a[0]) * d0 + (int(c.g) - e.a[1]) * d1 + (int(c.b) - e.a[2]) * d2;
      w0 = std::llround(static_cast<double>(t) * m / dd);
      w0 = std::clamp<std::int64_t>(w0, 0, m);
    }
    std::uint32_t best = static_cast<std::uint32_t>(w0);
    int best_err = std::numeric_limits<int>::max();
    for (std::int64_t w = w0 - 1; w <= w0 + 1; ++w) {
      if (w < 0 || w > std::int64_t(m)) continue;
      const int err = dist2(lerp(e, static_cast<std::uint32_t>(w), bpw), c);
      if (err < best_err) {
        best_err = err;
        best = static_cast<std::uint32_t>(w);
      }
    }
    *err2 = best_err;
    return best;
  }

  // True when every color of [s, e) is within the bound under `word` at `bpw` (0 = constant).
  bool check(std::uint32_t s, std::uint32_t e, int bpw, std::uint32_t word) const {
    if (bpw == 0) {
      const Rgb8 c = unpack_constant(word);
      for (std::uint32_t i = s; i < e; ++i)
        if (dist2(colors[i], c) > limit2) return false;
      return true;
    }
    const Ends en = unpack_ends(word);
    int err = 0;
    for (std::uint32_t i = s; i < e; ++i) {
      best_weight(en, colors[i], bpw, &err);
      if (err > limit2) return false;
    }
    return true;
  }

  // A fresh fit of [s, e) at `bpw`; true and *word when it is valid.
  bool fit(std::uint32_t s, std::uint32_t e, int bpw, std::uint32_t* word) const {
    int lo[3] = {255, 255, 255}, hi[3] = {0, 0, 0};
    double sum[3] = {0, 0, 0};
    for (std::uint32_t i = s; i < e; ++i) {
      const int c[3] = {colors[i].r, colors[i].g, colors[i].b};
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], c[k]);
        hi[k] = std::max(hi[k], c[k]);
        sum[k] += c[k];
      }
    }
    const double n = e - s;
    const double mean[3] = {sum[0] / n, sum[1] / n, sum[2] / n};
    if (bpw == 0) {
      // Two colors whose distance exceeds twice the bound (a channel range alone suffices)
      // cannot both lie within the bound of one color.
      for (int k = 0; k < 3; ++k)
        if (std::int64_t(hi[k] - lo[k]) * (hi[k] - lo[k]) > 4 * limit2) return false;
      const std::uint32_t box =
          pack_constant((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, (lo[2] + hi[2]) / 2.0);
      if (check(s, e, 0, box)) return *word = box, true;
      const std::uint32_t avg = pack_constant(mean[0], mean[1], mean[2]);
      if (avg != box && check(s, e, 0, avg)) return *word = avg, true;
      return false;
    }
    // Covariance and its principal axis by power iteration.
    double cov[3][3] = {};
    for (std::uint32_t i = s; i < e; ++i) {
      const double d[3] = {colors[i].r - mean[0], colors[i].g - mean[1], colors[i].b - mean[2]};
      for (int a = 0; a < 3; ++a)
        for (int b = a; b < 3; ++b) cov[a][b] += d[a] * d[b];
    }
    cov[1][0] = cov[0][1];
    cov[2][0] = cov[0][2];
    cov[2][1] = cov[1][2];
    int col = 0;
    for (int k = 1; k < 3; ++k)
      if (cov[k][k] > cov[col][col]) col = k;
    double v[3] = {cov[0][col], cov[1][col], cov[2][col]};
    double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (norm < 1e-12) {
      v[0] = v[1] = v[2] = 1.0 / std::sqrt(3.0);
    } else {
      for (double& x : v) x /= norm;
      for (int it = 0; it < 8; ++it) {
        double w[3];
        for (int a = 0; a < 3; ++a) w[a] = cov[a][0] * v[0] + cov[a][1] * v[1] + cov[a][2] * v[2];
        norm = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
        if (norm < 1e-12) break;
        for (int a = 0; a < 3; ++a) v[a] = w[a] / norm;
      }
    }
    double tmin = 0, tmax = 0;
    for (std::uint32_t i = s; i < e; ++i) {
      const double t = (colors[i].r - mean[0]) * v[0] + (colors[i].g - mean[1]) * v[1] +
                       (colors[i].b - mean[2]) * v[2];
      tmin = std::min(tmin, t);
      tmax = std::max(tmax, t);
    }
    auto try_ends = [&](double t0, double t1) {
      const double a[3] = {mean[0] + t0 * v[0], mean[1] + t0 * v[1], mean[2] + t0 * v[2]};
      const double b[3] = {mean[0] + t1 * v[0], mean[1] + t1 * v[1], mean[2] + t1 * v[2]};
      const std::uint32_t w = pack565(a) | pack565(b) << 16;
      if (!check(s, e, bpw, w)) return false;
      *word = w;
      return true;
    };
    if (try_ends(tmin, tmax)) return true;
    if (inset) {
      const double step = (tmax - tmin) / (2.0 * double(1u << bpw));
      if (try_ends(tmin + step, tmax - step)) return true;
    }
    if (lsq) {
      const double a[3] = {mean[0] + tmin * v[0], mean[1] + tmin * v[1], mean[2] + tmin * v[2]};
      const double b[3] = {mean[0] + tmax * v[0], mean[1] + tmax * v[1], mean[2] + tmax * v[2]};
      const std::uint32_t start = pack565(a) | pack565(b) << 16;
      const std::uint32_t w = refine(s, e, bpw, start);
      if (w != start && check(s, e, bpw, w)) return *word = w, true;
    }
    return false;
  }
};

struct Candidate {
  std::uint32_t start = 0, len = 0, word = 0;
  bool valid = false;
};

// Greedy merging at `bpw` of the blocks starting at `starts` (which tile [0, n)).
std::vector<Candidate> merge_pass(const BlockFitter& f, const std::vector<std::uint32_t>& starts,
                                  std::uint32_t n, int bpw) {
  std::vector<Candidate> out;
  out.reserve(starts.size());
  const std::size_t nb = starts.size();
  auto end_of = [&](std::size_t j) { return j + 1 < nb ? starts[j + 1] : n; };
  std::size_t i = 0;
  while (i < nb) {
    Candidate c;
    c.start = starts[i];
    std::uint32_t e = end_of(i);
    c.valid = f.fit(c.start, e, bpw, &c.word);
    std::size_t j = i + 1;
    while (j < nb) {
      const std::uint32_t e2 = end_of(j);
      if (c.valid && f.check(e, e2, bpw, c.word)) {
        e = e2;
        ++j;
        continue;
      }
      std::uint32_t w = 0;
      if (f.fit(c.start, e2, bpw, &w)) {
        c.word = w;
        c.valid = true;
        e = e2;
        ++j;
        continue;
      }
      break;
    }
    c.len = e - c.start;
    out.push_back(c);
    i = j;
  }
  return out;
}

struct MacroOut {
  std::vector<std::uint32_t> headers, colors;
  std::vector<std::uint8_t> weights;  // one weight per entry, packed later
  std::vector<std::uint8_t> widths;   // bits of each weight
  std::uint64_t weight_bits = 0;
};

void encode_macro(const Rgb8* colors, std::uint32_t n, std::int64_t limit2, bool inset, bool lsq,
                  bool refine, MacroOut& out) {
  const BlockFitter f{colors, limit2, inset, lsq};
  std::vector<Candidate> passes[5];
  std::vector<std::uint32_t> starts(n);
  for (std::uint32_t i = 0; i < n; ++i) starts[i] = i;
  for (int bpw = 0; bpw <= 4; ++bpw) {
    passes[bpw] = merge_pass(f, starts, n, bpw);
    starts.clear();
    for (const Candidate& c : passes[bpw]) starts.push_back(c.start);
  }
  // Cheapest cut: best[p] = fewest bits for [0, p); a block costs 64 + bpw·len bits.
  constexpr std::uint64_t kInf = std::numeric_limits<std::uint64_t>::max();
  std::vector<std::uint64_t> best(n + 1, kInf);
  std::vector<std::int32_t> at[5];
  for (int k = 0; k <= 4; ++k) {
    at[k].assign(n, -1);
    for (std::size_t c = 0; c < passes[k].size(); ++c)
      if (passes[k][c].valid) at[k][passes[k][c].start] = static_cast<std::int32_t>(c);
  }
  std::vector<std::pair<std::int8_t, std::int32_t>> choice(n + 1, {-1, -1});
  best[0] = 0;
  for (std::uint32_t p = 0; p < n; ++p) {
    if (best[p] == kInf) continue;
    for (int k = 0; k <= 4; ++k) {
      const std::int32_t c = at[k][p];
      if (c < 0) continue;
      const Candidate& cd = passes[k][c];
      const std::uint64_t cost = best[p] + 64 + std::uint64_t(k) * cd.len;
      if (cost < best[p + cd.len]) {
        best[p + cd.len] = cost;
        choice[p + cd.len] = {static_cast<std::int8_t>(k), c};
      }
    }
  }
  std::vector<std::pair<int, const Candidate*>> chosen;
  for (std::uint32_t p = n; p > 0;) {
    const auto [k, c] = choice[p];
    const Candidate* cd = &passes[k][c];
    chosen.emplace_back(k, cd);
    p = cd->start;
  }
  std::reverse(chosen.begin(), chosen.end());
  for (const auto& [bpw, cd] : chosen) {
    // A weight offset that would not fit in 16 bits (0xFFFF is the constant marker) cannot occur
    // with at most 4·16384 weight bits unless a 1-color 1-bit block ends the macro block; should
    // any block start past it, its colors are split into exact 1-color constant blocks.
    if (bpw == 0 || out.weight_bits >= kVbrConstantOffset) {
      if (bpw == 0) {
        out.headers.push_back(cd->start | kVbrConstantOffset << 16);
        out.colors.push_back(refine ? f.refine(cd->start, cd->start + cd->len, 0, cd->word)
                                    : cd->word);
      } else {
        for (std::uint32_t i = cd->start; i < cd->start + cd->len; ++i) {
          out.headers.push_back(i | kVbrConstantOffset << 16);
          out.colors.push_back(pack_constant(colors[i].r, colors[i].g, colors[i].b));
        }
      }
      continue;
    }
    out.headers.push_back(cd->start | std::uint32_t(bpw - 1) << 14 |
                          static_cast<std::uint32_t>(out.weight_bits) << 16);
    const std::uint32_t word =
        refine ? f.refine(cd->start, cd->start + cd->len, bpw, cd->word) : cd->word;
    out.colors.push_back(word);
    const Ends e = unpack_ends(word);
    int err = 0;
    for (std::uint32_t i = cd->start; i < cd->start + cd->len; ++i) {
      out.weights.push_back(static_cast<std::uint8_t>(f.best_weight(e, colors[i], bpw, &err)));
      out.widths.push_back(static_cast<std::uint8_t>(bpw));
    }
    out.weight_bits += std::uint64_t(bpw) * cd->len;
  }
}

class VbrCodec final : public ColorCodec {
 public:
  std::string_view name() const override { return "vbr"; }
  CodecCapabilities capabilities() const override {
    return {.random_access = true, .streams = true, .lossless = false, .gpu_decodable = true};
  }

  std::size_t encode_bound(std::uint64_t count) const override {
    const std::uint64_t macros = count / kVbrMacroSize + 1;
    return kVbrHeaderBytes + macros * 16 + count * 8 + (count * 4 + 7) / 8 + kVbrWeightPadding;
  }

  Result<std::size_t> encode(std::span<const Rgb8> colors, std::string_view options,
                             std::span<std::uint8_t> out) const override {
    auto opt = parse_vbr_options(options);
    VOXDAG_RETURN_IF_ERROR(opt);
    if (out.size() < encode_bound(colors.size()))
      return fail(ErrorCode::kInvalidArgument, "vbr output buffer smaller than encode_bound");
    const std::uint64_t count = colors.size();
    const std::uint64_t macros = count / kVbrMacroSize + (count % kVbrMacroSize != 0);
    // Squared bound in 8-bit units; the tiny slack absorbs rounding of thr·255 only.
    const double lim = opt->threshold * 255.0;
    const auto limit2 = static_cast<std::int64_t>(std::floor(lim * lim + 1e-9));
    std::vector<MacroOut> parts(macros);
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, macros, 1),
                      [&](const tbb::blocked_range<std::uint64_t>& r) {
                        for (std::uint64_t m = r.begin(); m != r.end(); ++m)
                          encode_macro(colors.data() + m * kVbrMacroSize,
                                       static_cast<std::uint32_t>(macro_size(count, m)), limit2,
                                       opt->inset_endpoints, opt->lsq_endpoints, opt->refine,
                                       parts[m]);
                      });
    std::uint64_t blocks = 0, bits = 0;
    for (const MacroOut& p : parts) {
      blocks += p.headers.size();
      bits += p.weight_bits;
    }
    std::uint8_t* o = out.data();
    store<std::uint32_t>(o, kVbrMagic);
    store<std::uint32_t>(o + 4, kVbrVersion);
    store<std::uint64_t>(o + 8, count);
    store<std::uint64_t>(o + 16, blocks);
    store<std::uint64_t>(o + 24, bits);
    store<std::uint32_t>(o + 32, static_cast<std::uint32_t>(std::lround(opt->threshold * 1e6)));
    store<std::uint32_t>(o + 36, 0);
    std::uint8_t* mh = o + kVbrHeaderBytes;
    std::uint8_t* hd = mh + macros * 16;
    std::uint8_t* cl = hd + blocks * 4;
    std::uint8_t* wt = cl + blocks * 4;
    const std::size_t weight_bytes = (bits + 7) / 8 + kVbrWeightPadding;
    std::memset(wt, 0, weight_bytes);
    std::uint64_t b = 0, bit = 0;
    for (std::uint64_t m = 0; m < macros; ++m) {
      const MacroOut& p = parts[m];
      store<std::uint64_t>(mh + m * 16, b);
      store<std::uint64_t>(mh + m * 16 + 8, bit);
      for (std::size_t k = 0; k < p.headers.size(); ++k, ++b) {
        store<std::uint32_t>(hd + b * 4, p.headers[k]);
        store<std::uint32_t>(cl + b * 4, p.colors[k]);
      }
      for (std::size_t k = 0; k < p.weights.size(); ++k) {
        wt[bit >> 3] |= static_cast<std::uint8_t>(p.weights[k] << (bit & 7));
        if ((bit & 7) + p.widths[k] > 8)
          wt[(bit >> 3) + 1] |= static_cast<std::uint8_t>(p.weights[k] >> (8 - (bit & 7)));
        bit += p.widths[k];
      }
    }
    return static_cast<std::size_t>(wt + weight_bytes - o);
  }

  Result<EncodedPayload> encode_stream(std::shared_ptr<const ColorStream> colors,
                                       std::string_view options,
                                       const StreamEncodeSettings& settings) const override {
    return vbr_encode_stream(*this, std::move(colors), options, settings);
  }

  Result<std::unique_ptr<ColorDecoder>> open(std::span<const std::uint8_t> payload,
                                             std::uint64_t count) const override {
    auto l = validate(payload, count);
    VOXDAG_RETURN_IF_ERROR(l);
    return std::unique_ptr<ColorDecoder>(new VbrDecoder(payload, *l));
  }
};

}  // namespace

Result<VbrOptions> parse_vbr_options(std::string_view options) {
  VbrOptions o;
  for (const auto& [key, value, has_value] : detail::split_codec_options(options)) {
    if (key != "threshold" && key != "endpoints" && key != "refine")
      return fail(ErrorCode::kInvalidArgument, "unknown vbr option '" + std::string(key) +
                                                   "' (known: threshold, endpoints, refine)");
    if (!has_value)
      return fail(ErrorCode::kInvalidArgument, "vbr option " + std::string(key) + " needs a value");
    if (key == "endpoints") {
      if (value != "extreme" && value != "inset" && value != "lsq")
        return fail(ErrorCode::kInvalidArgument,
                    "vbr endpoints '" + std::string(value) + "' is not extreme, inset or lsq");
      o.inset_endpoints = value == "inset";
      o.lsq_endpoints = value == "lsq";
      continue;
    }
    if (key == "refine") {
      if (value != "0" && value != "1")
        return fail(ErrorCode::kInvalidArgument,
                    "vbr refine '" + std::string(value) + "' is not 0 or 1");
      o.refine = value == "1";
      continue;
    }
    double t = 0;
    const auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), t);
    if (ec != std::errc{} || ptr != value.data() + value.size() || !std::isfinite(t) || t < 0 ||
        t > std::sqrt(3.0))
      return fail(ErrorCode::kInvalidArgument,
                  "vbr threshold '" + std::string(value) + "' is not a number in [0, 1.732]");
    o.threshold = t;
  }
  return o;
}

Result<VbrStats> vbr_payload_stats(std::span<const std::uint8_t> payload, std::uint64_t count) {
  auto l = validate(payload, count);
  VOXDAG_RETURN_IF_ERROR(l);
  VbrStats s;
  s.colors = count;
  s.blocks = l->blocks;
  s.weight_bits = l->weight_bits;
  const std::uint8_t* base = payload.data();
  for (std::uint64_t m = 0; m < l->macros; ++m) {
    const std::uint64_t first = load<std::uint64_t>(base + l->macro_off + m * 16);
    const std::uint64_t last =
        m + 1 < l->macros ? load<std::uint64_t>(base + l->macro_off + m * 16 + 16) : l->blocks;
    for (std::uint64_t b = first; b < last; ++b) {
      const std::uint32_t h = load<std::uint32_t>(base + l->header_off + b * 4);
      const std::uint32_t end =
          b + 1 < last ? (load<std::uint32_t>(base + l->header_off + b * 4 + 4) & 0x3FFF)
                       : static_cast<std::uint32_t>(macro_size(count, m));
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

const ColorCodec& vbr_codec() {
  static const VbrCodec codec;
  return codec;
}

}  // namespace voxdag
