// The palette color codec: a global palette of the stream's distinct colors, and macro blocks of
// 16384 colors cut into blocks of variable length, each with a local palette (indices into the
// global one) and indices of the fewest bits that address it. Lossless; at(i) is a binary search
// and two bit reads. Payload layout: docs/codecs.md ("palette — payload, version 1").
#include <algorithm>
#include <bit>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tsl/robin_map.h>

#include "core/int_hash.hpp"
#include "palette_codec.hpp"

namespace voxdag {
namespace {

using bytes::load_le;
using bytes::store_le;

constexpr std::uint32_t kStartBits = 14, kCountBits = 14, kOffsetBits = 20;
static_assert(kPaletteMacroSize == 1u << kStartBits);
static_assert(kStartBits + kCountBits + kOffsetBits == 8 * kPaletteBlockHeaderBytes);
// A macro block's bits: at most 16 palette bits, 14 index bits and one group flag per color.
static_assert(kPaletteMacroSize * (16 + 14 + 1) < (1u << kOffsetBits));
static_assert(ColorStream::kMinBlockColors % kPaletteMacroSize == 0);

// Bits that address `k` entries: 0 for k <= 1, else ceil(log2 k).
inline unsigned index_bits(std::uint64_t k) {
  return k <= 1 ? 0 : static_cast<unsigned>(std::bit_width(k - 1));
}

inline std::uint32_t pack(Rgb8 c) {
  return std::uint32_t{c.r} | std::uint32_t{c.g} << 8 | std::uint32_t{c.b} << 16;
}

inline std::uint64_t macros_of(std::uint64_t count) {
  return count / kPaletteMacroSize + (count % kPaletteMacroSize != 0);
}
inline std::uint32_t macro_size(std::uint64_t count, std::uint64_t m) {
  return static_cast<std::uint32_t>(
      std::min<std::uint64_t>(kPaletteMacroSize, count - m * kPaletteMacroSize));
}

// `n` <= 16 bits at bit `bit` of a stream followed by at least 4 readable bytes.
inline std::uint32_t read_bits(const std::uint8_t* s, std::uint64_t bit, unsigned n) {
  return (load_le<std::uint32_t>(s + (bit >> 3)) >> (bit & 7)) & ((1u << n) - 1);
}

inline std::uint64_t load48(const std::uint8_t* p) {
  return std::uint64_t{load_le<std::uint32_t>(p)} | std::uint64_t{load_le<std::uint16_t>(p + 4)}
                                                        << 32;
}
inline void store48(std::uint8_t* p, std::uint64_t v) {
  store_le<std::uint32_t>(p, static_cast<std::uint32_t>(v));
  store_le<std::uint16_t>(p + 4, static_cast<std::uint16_t>(v >> 32));
}

struct BlockHeader {
  std::uint32_t start, count;  // first color within the macro block; local palette entries
  std::uint32_t offset;        // bit offset of the block's data within the macro block's bits
};
inline BlockHeader unpack_header(std::uint64_t h) {
  return {static_cast<std::uint32_t>(h & 0x3FFF),
          static_cast<std::uint32_t>((h >> kStartBits) & 0x3FFF) + 1,
          static_cast<std::uint32_t>(h >> (kStartBits + kCountBits))};
}

// The index groups of a block of colors [start, end) of a macro block: the aligned runs of
// kGroup positions it overlaps (the first and last may be partial). A uniform group (flag 1)
// stores one index for all its colors.
constexpr std::uint32_t kGroup = 16;
struct Groups {
  std::uint32_t start, end;
  std::uint32_t count() const { return (end - 1) / kGroup - start / kGroup + 1; }
  std::uint32_t begin(std::uint32_t g) const {
    return g == 0 ? start : (start / kGroup + g) * kGroup;
  }
  std::uint32_t finish(std::uint32_t g) const {
    return std::min(end, (start / kGroup + g + 1) * kGroup);
  }
  // Index slots before group g when `uniform` of the groups before it are uniform and group 0's
  // flag is `flag0`.
  std::uint32_t slots_before(std::uint32_t g, std::uint32_t uniform, bool flag0) const {
    if (g == 0) return 0;
    const std::uint32_t first = finish(0) - start;
    return first + kGroup * (g - 1) - (kGroup - 1) * uniform +
           (flag0 ? kGroup - first : 0);  // group 0 saved first - 1, not kGroup - 1
  }
};

// Popcount of the `n` bits at `bit` of a stream followed by at least 8 readable bytes.
inline std::uint32_t count_ones(const std::uint8_t* s, std::uint64_t bit, std::uint32_t n) {
  std::uint32_t ones = 0;
  for (; n > 0;) {
    const std::uint32_t take = std::min<std::uint32_t>(n, 56);
    const std::uint64_t v = load_le<std::uint64_t>(s + (bit >> 3)) >> (bit & 7);
    ones += static_cast<std::uint32_t>(std::popcount(v & ((std::uint64_t{1} << take) - 1)));
    bit += take;
    n -= take;
  }
  return ones;
}

// Where the sections of a payload lie (computed by validate()).
struct Layout {
  std::uint64_t count = 0, macros = 0, blocks = 0, bits = 0;
  std::uint32_t palette = 0;
  unsigned palette_bits = 0;  // bits of one global palette index
  std::size_t palette_off = 0, macro_off = 0, header_off = 0, stream_off = 0;
};

// ---- encoder ---------------------------------------------------------------------------------

struct MacroOut {
  std::vector<std::uint64_t> headers;
  std::vector<std::uint16_t> values;  // palette entries and indices, in stream order
  std::vector<std::uint8_t> widths;   // their widths in bits
  std::uint64_t bits = 0;
};

// Cuts one macro block (global palette indices g[0..n)) into the blocks of fewest bits among,
// for every index width w, the longest block from each position whose distinct colors fit w
// bits (a dynamic program over those candidates), and writes them.
void encode_macro(const std::uint16_t* g, std::uint32_t n, std::uint32_t palette,
                  unsigned palette_bits, MacroOut& out) {
  std::vector<std::uint16_t> seen(palette, 0);
  std::uint32_t distinct = 0;
  for (std::uint32_t i = 0; i < n; ++i) distinct += seen[g[i]]++ == 0;
  const unsigned max_w = index_bits(distinct);
  // end[w][i], cnt[w][i]: the longest block from i with at most 2^w distinct colors.
  std::vector<std::vector<std::uint32_t>> end(max_w + 1, std::vector<std::uint32_t>(n));
  std::vector<std::vector<std::uint32_t>> cnt(max_w + 1, std::vector<std::uint32_t>(n));
  for (unsigned w = 0; w <= max_w; ++w) {
    std::fill(seen.begin(), seen.end(), 0);
    const std::uint32_t cap = 1u << w;
    std::uint32_t e = 0, k = 0;
    for (std::uint32_t i = 0; i < n; ++i) {
      while (e < n && (seen[g[e]] != 0 || k < cap)) k += seen[g[e++]]++ == 0;
      end[w][i] = e;
      cnt[w][i] = k;
      k -= --seen[g[i]] == 0;
    }
  }
  // run[x]: colors equal to g[x] from x on; full[t]: uniform aligned groups among the first t.
  std::vector<std::uint32_t> run(n + 1, 0), full(n / kGroup + 2, 0);
  for (std::uint32_t x = n; x-- > 0;) run[x] = x + 1 < n && g[x + 1] == g[x] ? run[x + 1] + 1 : 1;
  for (std::uint32_t t = 0; t <= n / kGroup; ++t)
    full[t + 1] = full[t] + (t * kGroup + kGroup <= n && run[t * kGroup] >= kGroup);
  // Index slots of block [i, e): its colors less what its uniform groups save.
  auto slots = [&](std::uint32_t i, std::uint32_t e) {
    const Groups gr{i, e};
    const std::uint32_t gc = gr.count(), len = e - i;
    if (gc == 1) return run[i] >= len ? 1u : len;
    const std::uint32_t first = gr.finish(0) - i, last_begin = gr.begin(gc - 1);
    std::uint32_t saved = (run[i] >= first ? first - 1 : 0) +
                          (run[last_begin] >= e - last_begin ? e - last_begin - 1 : 0);
    saved += (kGroup - 1) * (full[i / kGroup + gc - 1] - full[i / kGroup + 1]);
    return len - saved;
  };
  constexpr std::uint64_t kHeaderCost = 8 * kPaletteBlockHeaderBytes;
  std::vector<std::uint64_t> best(n + 1, 0);
  std::vector<std::uint8_t> choice(n, 0);
  for (std::uint32_t i = n; i-- > 0;) {
    best[i] = std::numeric_limits<std::uint64_t>::max();
    for (unsigned w = 0; w <= max_w; ++w) {
      const std::uint32_t e = end[w][i], k = cnt[w][i];
      const unsigned bits = index_bits(k);
      const std::uint64_t data =
          bits ? Groups{i, e}.count() + std::uint64_t{bits} * slots(i, e) : 0;
      const std::uint64_t c = kHeaderCost + std::uint64_t{k} * palette_bits + data + best[e];
      if (c < best[i]) best[i] = c, choice[i] = static_cast<std::uint8_t>(w);
    }
  }
  std::vector<std::uint16_t> local(palette, 0xFFFF);
  std::vector<std::uint16_t> entries;
  auto put = [&](std::uint32_t v, unsigned width) {
    out.values.push_back(static_cast<std::uint16_t>(v));
    out.widths.push_back(static_cast<std::uint8_t>(width));
    out.bits += width;
  };
  for (std::uint32_t i = 0; i < n;) {
    const std::uint32_t e = end[choice[i]][i], k = cnt[choice[i]][i];
    const unsigned w = index_bits(k);
    out.headers.push_back(std::uint64_t{i} | std::uint64_t{k - 1} << kStartBits |
                          out.bits << (kStartBits + kCountBits));
    entries.clear();
    for (std::uint32_t j = i; j < e; ++j) {
      if (local[g[j]] != 0xFFFF) continue;
      local[g[j]] = static_cast<std::uint16_t>(entries.size());
      entries.push_back(g[j]);
    }
    for (std::uint16_t v : entries) put(v, palette_bits);
    if (w > 0) {
      const Groups gr{i, e};
      for (std::uint32_t t = 0; t < gr.count(); ++t)
        put(run[gr.begin(t)] >= gr.finish(t) - gr.begin(t), 1);
      for (std::uint32_t t = 0; t < gr.count(); ++t) {
        if (run[gr.begin(t)] >= gr.finish(t) - gr.begin(t)) {
          put(local[g[gr.begin(t)]], w);
          continue;
        }
        for (std::uint32_t j = gr.begin(t); j < gr.finish(t); ++j) put(local[g[j]], w);
      }
    }
    for (std::uint16_t v : entries) local[v] = 0xFFFF;
    i = e;
  }
}

// The sorted distinct colors of a stream and each color's index among them; kInvalidArgument past
// kPaletteMaxColors distinct colors.
Result<std::vector<std::uint32_t>> global_palette(std::span<const Rgb8> colors,
                                                  std::vector<std::uint16_t>& index) {
  tsl::robin_map<std::uint32_t, std::uint32_t, detail::IntHash> ids;
  for (std::size_t i = 0; i < colors.size(); ++i) {
    ids.try_emplace(pack(colors[i]), 0);
    if (ids.size() > kPaletteMaxColors)
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("codec palette: the stream has more than {} distinct colors (the "
                              "{}th appears at color {} of {}); use another codec",
                              kPaletteMaxColors, kPaletteMaxColors + 1, i, colors.size()));
  }
  std::vector<std::uint32_t> palette;
  palette.reserve(ids.size());
  for (const auto& [c, id] : ids) palette.push_back(c);
  std::sort(palette.begin(), palette.end());
  for (std::uint32_t k = 0; k < palette.size(); ++k) ids[palette[k]] = k;
  index.resize(colors.size());
  for (std::size_t i = 0; i < colors.size(); ++i)
    index[i] = static_cast<std::uint16_t>(ids.find(pack(colors[i]))->second);
  return palette;
}

// ---- decoder ---------------------------------------------------------------------------------

// The stream bit of the local palette index of color x (start <= x < end, positions within the
// macro block) of a block with k > 1 entries (w = index_bits(k) bits per index) whose data starts
// at stream bit `bit`: past its k entries of `pb` bits, one flag per group, then the slots.
inline std::uint64_t index_bit(const std::uint8_t* s, std::uint64_t bit, unsigned pb,
                               std::uint32_t k, unsigned w, Groups gr, std::uint32_t x) {
  const std::uint64_t flags = bit + std::uint64_t{k} * pb;
  const std::uint32_t t = x / kGroup - gr.start / kGroup;
  const std::uint32_t uniform = count_ones(s, flags, t);
  const bool flag0 = read_bits(s, flags, 1) != 0;
  const bool flag_t = read_bits(s, flags + t, 1) != 0;
  const std::uint64_t slot = gr.slots_before(t, uniform, flag0) + (flag_t ? 0 : x - gr.begin(t));
  return flags + gr.count() + slot * w;
}

// The data bits of a block (entries, flags, slots), reading its flags.
inline std::uint64_t block_bits(const std::uint8_t* s, std::uint64_t bit, unsigned pb,
                                std::uint32_t k, Groups gr) {
  const unsigned w = index_bits(k);
  if (w == 0) return std::uint64_t{k} * pb;
  const std::uint64_t flags = bit + std::uint64_t{k} * pb;
  const std::uint32_t gc = gr.count();
  const std::uint32_t uniform = count_ones(s, flags, gc - 1);
  std::uint64_t slots = gr.slots_before(gc - 1, uniform, read_bits(s, flags, 1) != 0);
  slots += read_bits(s, flags + gc - 1, 1) ? 1 : gr.finish(gc - 1) - gr.begin(gc - 1);
  return std::uint64_t{k} * pb + gc + slots * w;
}

Result<Layout> validate(std::span<const std::uint8_t> payload, std::uint64_t count);

class PaletteDecoder final : public ColorDecoder {
 public:
  PaletteDecoder(std::span<const std::uint8_t> payload, const Layout& l)
      : payload_(payload), l_(l) {}
  std::uint64_t size() const override { return l_.count; }
  Rgb8 at(std::uint64_t i) const override {
    const std::uint8_t* base = payload_.data();
    const std::uint64_t m = i / kPaletteMacroSize;
    const auto local = static_cast<std::uint32_t>(i % kPaletteMacroSize);
    const std::uint8_t* mh = base + l_.macro_off + m * 16;
    std::uint64_t lo = load_le<std::uint64_t>(mh);
    const std::uint64_t last = m + 1 < l_.macros ? load_le<std::uint64_t>(mh + 16) : l_.blocks;
    std::uint64_t hi = last;
    const std::uint8_t* hd = base + l_.header_off;
    while (hi - lo > 1) {  // the last block starting at or before `local`
      const std::uint64_t mid = lo + (hi - lo) / 2;
      if ((load_le<std::uint32_t>(hd + mid * kPaletteBlockHeaderBytes) & 0x3FFF) <= local)
        lo = mid;
      else
        hi = mid;
    }
    const BlockHeader h = unpack_header(load48(hd + lo * kPaletteBlockHeaderBytes));
    const std::uint32_t end =
        lo + 1 < last ? load_le<std::uint32_t>(hd + (lo + 1) * kPaletteBlockHeaderBytes) & 0x3FFF
                      : macro_size(l_.count, m);
    return color_of(load_le<std::uint64_t>(mh + 8) + h.offset, h, end, local);
  }
  void decode(std::uint64_t first, std::span<Rgb8> out) const override {
    const std::uint8_t* base = payload_.data();
    std::uint64_t i = first;
    const std::uint64_t last = first + out.size();
    while (i < last) {
      const std::uint64_t m = i / kPaletteMacroSize;
      const std::uint8_t* mh = base + l_.macro_off + m * 16;
      const std::uint64_t b0 = load_le<std::uint64_t>(mh);
      const std::uint64_t b1 = m + 1 < l_.macros ? load_le<std::uint64_t>(mh + 16) : l_.blocks;
      const std::uint64_t mbit = load_le<std::uint64_t>(mh + 8);
      const std::uint32_t msize = macro_size(l_.count, m);
      for (std::uint64_t b = b0; b < b1 && i < last; ++b) {
        const BlockHeader h =
            unpack_header(load48(base + l_.header_off + b * kPaletteBlockHeaderBytes));
        const std::uint32_t end = b + 1 < b1
                                      ? load_le<std::uint32_t>(base + l_.header_off +
                                                               (b + 1) * kPaletteBlockHeaderBytes) &
                                            0x3FFF
                                      : msize;
        const std::uint64_t at = i - m * kPaletteMacroSize;
        if (at >= end) continue;
        for (std::uint32_t j = static_cast<std::uint32_t>(at); j < end && i < last; ++j, ++i)
          out[i - first] = color_of(mbit + h.offset, h, end, j);
      }
    }
  }
  std::size_t memory_bytes() const override { return payload_.size(); }

 private:
  // Color x (within the macro block) of the block [h.start, end) whose data starts at `bit`.
  Rgb8 color_of(std::uint64_t bit, const BlockHeader& h, std::uint32_t end, std::uint32_t x) const {
    const std::uint8_t* s = payload_.data() + l_.stream_off;
    const unsigned w = index_bits(h.count);
    const std::uint32_t e =
        w ? read_bits(s, index_bit(s, bit, l_.palette_bits, h.count, w, Groups{h.start, end}, x), w)
          : 0;
    const std::uint32_t g =
        l_.palette_bits ? read_bits(s, bit + std::uint64_t{e} * l_.palette_bits, l_.palette_bits)
                        : 0;
    const std::uint8_t* p = payload_.data() + l_.palette_off + 3 * std::size_t{g};
    return {p[0], p[1], p[2]};
  }
  std::span<const std::uint8_t> payload_;  // borrowed
  Layout l_;
};

tl::unexpected<Error> corrupt(std::string what, std::size_t offset) {
  return fail(ErrorCode::kCorrupt, "palette colors: " + what, {},
              static_cast<std::int64_t>(offset));
}

// The 40-byte header and the section offsets and sizes it implies, against the payload's size.
Result<Layout> validate_header(std::span<const std::uint8_t> payload, std::uint64_t count) {
  const std::uint8_t* p = payload.data();
  const std::size_t size = payload.size();
  if (size < kPaletteHeaderBytes)
    return fail(ErrorCode::kTruncated, "palette colors: payload shorter than its 40-byte header",
                {}, static_cast<std::int64_t>(size));
  if (load_le<std::uint32_t>(p) != kPaletteMagic)
    return fail(ErrorCode::kBadMagic, "palette colors: not a palette payload (magic)", {}, 0);
  if (load_le<std::uint32_t>(p + 4) != kPaletteVersion)
    return fail(
        ErrorCode::kUnsupported,
        fmt::format("palette colors: unsupported version {}", load_le<std::uint32_t>(p + 4)), {},
        4);
  Layout l;
  l.count = load_le<std::uint64_t>(p + 8);
  if (l.count != count)
    return corrupt(fmt::format("payload holds {} colors, expected {}", l.count, count), 8);
  l.palette = load_le<std::uint32_t>(p + 16);
  if (l.palette > kPaletteMaxColors || (l.palette == 0) != (count == 0))
    return corrupt(fmt::format("palette of {} colors for {} colors", l.palette, count), 16);
  if (load_le<std::uint32_t>(p + 20) != 0) return corrupt("reserved field is not 0", 20);
  l.blocks = load_le<std::uint64_t>(p + 24);
  l.bits = load_le<std::uint64_t>(p + 32);
  l.macros = macros_of(count);
  l.palette_bits = index_bits(l.palette);
  if (l.blocks < l.macros || l.blocks > count)
    return corrupt(
        fmt::format("{} blocks for {} macro blocks and {} colors", l.blocks, l.macros, count), 24);
  l.palette_off = kPaletteHeaderBytes;
  l.macro_off = l.palette_off + 3 * std::size_t{l.palette};
  // Blocks <= count, and count can exceed the size only for long constant runs: bound the
  // sections by the payload size before multiplying.
  if (l.macros > size / 16 || l.blocks > size / kPaletteBlockHeaderBytes || l.bits / 8 > size)
    return fail(ErrorCode::kTruncated, "palette colors: payload ends inside its tables", {},
                static_cast<std::int64_t>(size));
  l.header_off = l.macro_off + 16 * l.macros;
  l.stream_off = l.header_off + kPaletteBlockHeaderBytes * l.blocks;
  const std::uint64_t need = l.stream_off + (l.bits + 7) / 8 + kPalettePadding;
  if (size < need)
    return fail(
        ErrorCode::kTruncated,
        fmt::format("palette colors: payload of {} bytes, its sections need {}", size, need), {},
        static_cast<std::int64_t>(size));
  if (size > need) return corrupt("trailing bytes after the bit stream", need);
  return l;
}

// Block b of a macro block [b0, b1) of `msize` colors whose data starts at stream bit `at`
// (`mbits` into the macro block): its span, its palette entries and every index. Returns the
// block's data bits.
Result<std::uint64_t> validate_block(std::span<const std::uint8_t> payload, const Layout& l,
                                     std::uint64_t b, std::uint64_t b0, std::uint64_t b1,
                                     std::uint32_t msize, std::uint64_t bit, std::uint64_t mbits) {
  const std::uint8_t* p = payload.data();
  const std::uint8_t* s = p + l.stream_off;
  const std::size_t ho = l.header_off + kPaletteBlockHeaderBytes * b;
  const BlockHeader h = unpack_header(load48(p + ho));
  const std::uint32_t end =
      b + 1 < b1 ? unpack_header(load48(p + ho + kPaletteBlockHeaderBytes)).start : msize;
  if ((b == b0 && h.start != 0) || end <= h.start || end > msize)
    return corrupt(
        fmt::format("block {} spans colors {}..{} of a macro block of {}", b, h.start, end, msize),
        ho);
  if (h.count > end - h.start || h.offset != mbits)
    return corrupt(fmt::format("block {} has {} palette entries for {} colors, data at bit {} "
                               "(expected {})",
                               b, h.count, end - h.start, h.offset, mbits),
                   ho);
  const unsigned w = index_bits(h.count);
  const std::uint64_t at = bit + mbits;
  const Groups gr{h.start, end};
  const std::uint64_t entry_bits = std::uint64_t{h.count} * l.palette_bits;
  if (at + entry_bits + (w ? gr.count() : 0) > l.bits)
    return corrupt(fmt::format("block {} runs past the bit stream", b), l.stream_off + at / 8);
  for (std::uint32_t e = 0; e < h.count && l.palette_bits; ++e) {
    const std::uint64_t eb = at + std::uint64_t{e} * l.palette_bits;
    if (read_bits(s, eb, l.palette_bits) >= l.palette)
      return corrupt(fmt::format("block {}: palette entry {} is not a palette color", b, e),
                     l.stream_off + eb / 8);
  }
  const std::uint64_t data = block_bits(s, at, l.palette_bits, h.count, gr);
  if (at + data > l.bits)
    return corrupt(fmt::format("block {} runs past the bit stream", b), l.stream_off + at / 8);
  for (std::uint32_t x = h.start; x < end && w; ++x) {
    const std::uint64_t xb = index_bit(s, at, l.palette_bits, h.count, w, gr, x);
    if (read_bits(s, xb, w) >= h.count)
      return corrupt(
          fmt::format("block {}: index of color {} is not one of its {} entries", b, x, h.count),
          l.stream_off + xb / 8);
  }
  return data;
}

// Checks the header and section sizes, every macro and block header, and every palette entry
// and index (so at() and decode() stay inside the payload and return palette colors only).
Result<Layout> validate(std::span<const std::uint8_t> payload, std::uint64_t count) {
  VOXDAG_ASSIGN_OR_RETURN(const Layout l, validate_header(payload, count));
  const std::uint8_t* p = payload.data();
  const std::size_t size = payload.size();
  std::uint64_t bit = 0;
  for (std::uint64_t m = 0; m < l.macros; ++m) {
    const std::size_t mo = l.macro_off + 16 * m;
    const std::uint64_t b0 = load_le<std::uint64_t>(p + mo);
    const std::uint64_t b1 = m + 1 < l.macros ? load_le<std::uint64_t>(p + mo + 16) : l.blocks;
    if ((m == 0 && b0 != 0) || b0 >= b1 || b1 > l.blocks)
      return corrupt(fmt::format("macro block {} has first block {} (next {}, {} blocks)", m, b0,
                                 b1, l.blocks),
                     mo);
    if (load_le<std::uint64_t>(p + mo + 8) != bit)
      return corrupt(fmt::format("macro block {} starts at bit {}, expected {}", m,
                                 load_le<std::uint64_t>(p + mo + 8), bit),
                     mo + 8);
    const std::uint32_t msize = macro_size(count, m);
    std::uint64_t mbits = 0;
    for (std::uint64_t b = b0; b < b1; ++b) {
      VOXDAG_ASSIGN_OR_RETURN(const std::uint64_t data,
                              validate_block(payload, l, b, b0, b1, msize, bit, mbits));
      mbits += data;
    }
    bit += mbits;
  }
  if (bit != l.bits)
    return corrupt(fmt::format("blocks hold {} bits, header says {}", bit, l.bits), 32);
  for (std::size_t i = 0; i < kPalettePadding; ++i)
    if (p[size - kPalettePadding + i] != 0)
      return corrupt("padding is not zero", size - kPalettePadding + i);
  return l;
}

class PaletteCodec final : public ColorCodec {
 public:
  std::string_view name() const override { return "palette"; }
  CodecCapabilities capabilities() const override {
    return {.random_access = true, .streams = false, .lossless = true, .gpu_decodable = false};
  }
  std::size_t encode_bound(std::uint64_t count) const override {
    return kPaletteHeaderBytes + 3 * std::min<std::uint64_t>(count, kPaletteMaxColors) +
           16 * macros_of(count) + kPaletteBlockHeaderBytes * count + (count * 31 + 7) / 8 +
           kPalettePadding;
  }

  Result<std::size_t> encode(std::span<const Rgb8> colors, std::string_view options,
                             std::span<std::uint8_t> out) const override {
    if (!options.empty())
      return fail(ErrorCode::kInvalidArgument,
                  "codec palette takes no options, got '" + std::string(options) + "'");
    if (out.size() < encode_bound(colors.size()))
      return fail(ErrorCode::kInvalidArgument, "palette output buffer smaller than encode_bound");
    std::vector<std::uint16_t> index;
    auto palette = global_palette(colors, index);
    VOXDAG_RETURN_IF_ERROR(palette);
    const std::uint64_t count = colors.size();
    const std::uint64_t macros = macros_of(count);
    const auto pal = static_cast<std::uint32_t>(palette->size());
    const unsigned pbits = index_bits(pal);
    std::vector<MacroOut> parts(macros);
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, macros, 1),
                      [&](const tbb::blocked_range<std::uint64_t>& r) {
                        for (std::uint64_t m = r.begin(); m != r.end(); ++m)
                          encode_macro(index.data() + m * kPaletteMacroSize, macro_size(count, m),
                                       pal, pbits, parts[m]);
                      });
    std::uint64_t blocks = 0, bits = 0;
    for (const MacroOut& p : parts) blocks += p.headers.size(), bits += p.bits;
    std::uint8_t* o = out.data();
    store_le<std::uint32_t>(o, kPaletteMagic);
    store_le<std::uint32_t>(o + 4, kPaletteVersion);
    store_le<std::uint64_t>(o + 8, count);
    store_le<std::uint32_t>(o + 16, pal);
    store_le<std::uint32_t>(o + 20, 0);
    store_le<std::uint64_t>(o + 24, blocks);
    store_le<std::uint64_t>(o + 32, bits);
    std::uint8_t* po = o + kPaletteHeaderBytes;
    for (std::uint32_t k = 0; k < pal; ++k) {
      po[3 * k] = static_cast<std::uint8_t>((*palette)[k]);
      po[3 * k + 1] = static_cast<std::uint8_t>((*palette)[k] >> 8);
      po[3 * k + 2] = static_cast<std::uint8_t>((*palette)[k] >> 16);
    }
    std::uint8_t* mh = po + 3 * std::size_t{pal};
    std::uint8_t* hd = mh + 16 * macros;
    std::uint8_t* st = hd + kPaletteBlockHeaderBytes * blocks;
    const std::size_t stream_bytes = (bits + 7) / 8 + kPalettePadding;
    std::memset(st, 0, stream_bytes);
    std::uint64_t b = 0, bit = 0;
    for (std::uint64_t m = 0; m < macros; ++m) {
      const MacroOut& p = parts[m];
      store_le<std::uint64_t>(mh + 16 * m, b);
      store_le<std::uint64_t>(mh + 16 * m + 8, bit);
      for (std::uint64_t h : p.headers) store48(hd + kPaletteBlockHeaderBytes * b++, h);
      for (std::size_t k = 0; k < p.values.size(); ++k) {
        const std::uint32_t v = std::uint32_t{p.values[k]} << (bit & 7);
        for (unsigned byte = 0; byte < 3; ++byte)
          st[(bit >> 3) + byte] |= static_cast<std::uint8_t>(v >> (8 * byte));
        bit += p.widths[k];
      }
    }
    return static_cast<std::size_t>(st + stream_bytes - o);
  }

  Result<std::unique_ptr<ColorDecoder>> open(std::span<const std::uint8_t> payload,
                                             std::uint64_t count) const override {
    auto l = validate(payload, count);
    VOXDAG_RETURN_IF_ERROR(l);
    return std::unique_ptr<ColorDecoder>(new PaletteDecoder(payload, *l));
  }
};

}  // namespace

const ColorCodec& palette_codec() {
  static const PaletteCodec codec;
  return codec;
}

}  // namespace voxdag
