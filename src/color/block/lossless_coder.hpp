// lossless_coder.hpp (private) — the block codec's lossless mode (payload version 2): exact
// colors over the same merge tree as the lossy transform.
//
// Every node of a block's BlockTree stands for the color of its leftmost leaf (its "sample"); a
// merge of a and b passes a's sample up, so coding the block coarse to fine (merges in reverse
// order) reveals one new color per merge: b's sample, the color of the first voxel of the right
// half. After the DC (the block's first color, as a literal), each merge codes that color as:
// a "same as a's" flag (context: level, whether the parent merge's flag and the previous merge's
// flag said same); else an "in the cache" flag (context: level) and the index into a
// move-to-front cache of the block's 16 most recent distinct colors (a 4-bit binary tree of
// contexts); else a literal: R, G, B as 8-bit binary trees of contexts (the per-file table learns
// a scene's palette). Piecewise-constant voxel art (MagicaVoxel scenes of a few hundred colors)
// costs almost only the flags. Probabilities start from a per-file LosslessTable in every block.
// docs/codecs.md is the byte-level description. Pure functions (per-thread scratch); thread-safe.
// Header-only, like range_coder.hpp.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "block_transform.hpp"
#include "range_coder.hpp"
#include "voxdag/srgb.hpp"

namespace voxdag::block {

inline constexpr int kLosslessCache = 16;  // move-to-front cache entries
// Contexts: same flags 16 levels x 3 parent states x 2 previous; cache flags 16 levels; cache
// index tree 15; literal trees 3 x 255.
inline constexpr std::size_t kLosslessContexts = 16 * 3 * 2 + 16 + 15 + 3 * 255;

// Bit counts per context (for the per-file table) and the table of initial probabilities.
using LosslessCounts = BitCounts<kLosslessContexts>;
using LosslessTable = ProbTable<kLosslessContexts>;

// Adds to `counts` the bits that encode_lossless would code for the block's `colors` (one per
// leaf of `tree`, in key order). No allocation once the per-thread scratch is warm.
void count_lossless(const BlockTree& tree, std::span<const Rgb8> colors, LosslessCounts& counts);

// Appends the coded block to `out`. colors.size() == tree.leaves.
void encode_lossless(const BlockTree& tree, std::span<const Rgb8> colors, const LosslessTable& init,
                     std::vector<std::uint8_t>& out);

// Decodes one block's bytes into `colors` (size tree.leaves). False when the bytes are
// inconsistent: a cache index past the cache's fill, or the decoder needing bytes past the end
// of `in`. No allocation once the per-thread scratch is warm.
bool decode_lossless(const BlockTree& tree, std::span<const std::uint8_t> in,
                     const LosslessTable& init, std::span<Rgb8> colors);

// ---- implementation (header-only: the block codec's inner loop inlines it) --------------------

namespace lossless_detail {

inline constexpr int kLevels = 16;

struct Model {
  Prob same[kLevels][3][2];
  Prob cached[kLevels];
  Prob index[kLosslessCache - 1];
  Prob literal[3][255];
  explicit Model(const LosslessTable& init) {
    static_assert(sizeof(Model) == sizeof(Prob) * kLosslessContexts);
    std::memcpy(this, init.p.data(), sizeof(Model));
  }
};

inline std::uint32_t pack(Rgb8 c) {
  return c.r | (std::uint32_t{c.g} << 8) | (std::uint32_t{c.b} << 16);
}
inline Rgb8 unpack(std::uint32_t v) {
  return {static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8),
          static_cast<std::uint8_t>(v >> 16)};
}

// The block's most recent distinct colors, most recent first.
struct Cache {
  std::array<std::uint32_t, kLosslessCache> c{};
  int size = 0;
  int find(std::uint32_t v) const {
    for (int i = 0; i < size; ++i)
      if (c[i] == v) return i;
    return -1;
  }
  // Moves entry i (or a new value, i = -1) to the front.
  void touch(int i, std::uint32_t v) {
    if (i < 0) {
      i = std::min(size, kLosslessCache - 1);
      if (size < kLosslessCache) ++size;
    }
    for (; i > 0; --i) c[i] = c[i - 1];
    c[0] = v;
  }
};

inline int level_bucket(std::uint16_t level) {
  return level < kLevels ? level : kLevels - 1;
}

template <class Coder>
void put_tree(Coder& e, Prob* p, std::uint32_t v, int bits) {
  std::uint32_t ctx = 1;
  for (int i = bits - 1; i >= 0; --i) {
    const unsigned b = (v >> i) & 1u;
    e.bit(p[ctx - 1], b);
    ctx = ctx * 2 + b;
  }
}

inline std::uint32_t get_tree(BinDecoder& d, Prob* p, int bits) {
  std::uint32_t ctx = 1;
  for (int i = 0; i < bits; ++i) ctx = ctx * 2 + d.bit(p[ctx - 1]);
  return ctx - (1u << bits);
}

template <class Coder>
void put_literal(Coder& e, Model& model, Rgb8 c) {
  put_tree(e, model.literal[0], c.r, 8);
  put_tree(e, model.literal[1], c.g, 8);
  put_tree(e, model.literal[2], c.b, 8);
}

// Per-thread scratch: per merge its flag (1 = same) and the leftmost leaf of each node.
struct Scratch {
  std::vector<std::uint8_t> same;
  std::vector<std::uint32_t> leftmost;
  std::vector<std::uint32_t> sample;  // decoder: each node's sample color, packed
};
inline Scratch& scratch() {
  thread_local Scratch s;
  return s;
}

template <class Coder>
void code_block(const BlockTree& tree, std::span<const Rgb8> colors, Model& model, Coder& e) {
  const std::size_t n = tree.leaves, merges = tree.merges.size();
  Scratch& s = scratch();
  s.leftmost.resize(merges);
  s.same.resize(merges);
  auto leftmost = [&](std::uint32_t node) { return node < n ? node : s.leftmost[node - n]; };
  for (std::size_t m = 0; m < merges; ++m) s.leftmost[m] = leftmost(tree.merges[m].a);
  Cache cache;
  put_literal(e, model, colors[0]);  // the root's sample: the block's first color
  cache.touch(-1, pack(colors[0]));
  unsigned prev = 0;
  for (std::size_t m = merges; m-- > 0;) {
    const Merge& g = tree.merges[m];
    const std::uint32_t a = pack(colors[leftmost(g.a)]), b = pack(colors[leftmost(g.b)]);
    const int lv = level_bucket(g.level);
    const unsigned parent = g.parent >= 0 ? s.same[static_cast<std::size_t>(g.parent)] : 2u;
    const unsigned same = a == b;
    e.bit(model.same[lv][parent][prev], same);
    s.same[m] = static_cast<std::uint8_t>(same);
    prev = same;
    const int at = cache.find(b);
    if (!same) {
      e.bit(model.cached[lv], at >= 0);
      if (at >= 0) {
        put_tree(e, model.index, static_cast<std::uint32_t>(at), 4);
      } else {
        put_literal(e, model, unpack(b));
      }
    }
    cache.touch(at, b);
  }
}

}  // namespace lossless_detail

inline void count_lossless(const BlockTree& tree, std::span<const Rgb8> colors,
                           LosslessCounts& counts) {
  using namespace lossless_detail;
  Model model(LosslessTable::uniform());
  BitCounter<kLosslessContexts> counter{&model.same[0][0][0], counts};
  code_block(tree, colors, model, counter);
}

inline void encode_lossless(const BlockTree& tree, std::span<const Rgb8> colors,
                            const LosslessTable& init, std::vector<std::uint8_t>& out) {
  using namespace lossless_detail;
  Model model(init);
  BinEncoder e(out);
  code_block(tree, colors, model, e);
  e.finish();
}

inline bool decode_lossless(const BlockTree& tree, std::span<const std::uint8_t> in,
                            const LosslessTable& init, std::span<Rgb8> colors) {
  using namespace lossless_detail;
  const std::size_t n = tree.leaves, merges = tree.merges.size();
  Model model(init);
  BinDecoder d(in);
  Scratch& s = scratch();
  s.same.resize(merges);
  s.sample.resize(n + merges);
  std::uint32_t* sample = s.sample.data();
  Cache cache;
  auto literal = [&] {
    const std::uint32_t r = get_tree(d, model.literal[0], 8), g = get_tree(d, model.literal[1], 8);
    return r | (g << 8) | (get_tree(d, model.literal[2], 8) << 16);
  };
  sample[tree.root] = literal();
  cache.touch(-1, sample[tree.root]);
  unsigned prev = 0;
  for (std::size_t m = merges; m-- > 0;) {
    const Merge& g = tree.merges[m];
    const std::uint32_t a = sample[n + m];
    const int lv = level_bucket(g.level);
    const unsigned parent = g.parent >= 0 ? s.same[static_cast<std::size_t>(g.parent)] : 2u;
    const unsigned same = d.bit(model.same[lv][parent][prev]);
    s.same[m] = static_cast<std::uint8_t>(same);
    prev = same;
    std::uint32_t b = a;
    int at = -1;
    if (!same) {
      if (d.bit(model.cached[lv]) != 0) {
        at = static_cast<int>(get_tree(d, model.index, 4));
        if (at >= cache.size) return false;
        b = cache.c[static_cast<std::size_t>(at)];
      } else {
        b = literal();
      }
    }
    if (at < 0) at = cache.find(b);
    cache.touch(at, b);
    sample[g.a] = a;
    sample[g.b] = b;
  }
  for (std::size_t i = 0; i < n; ++i) colors[i] = unpack(sample[i]);
  return !d.overrun();
}

}  // namespace voxdag::block
