// Context-adaptive binary coding of a block's quantized coefficients (see coef_coder.hpp).
#include "coef_coder.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

namespace voxdag::block {
namespace {

constexpr int kLevels = 16;
constexpr int kNeighbors = 18;
constexpr int kPrefixBits = 23;  // Exp-Golomb prefix bound: values < 2^23

struct Model {
  Prob zero[3][kLevels][kNeighbors];
  Prob gt1[3][kLevels][kNeighbors];
  Prob gt2[3][kLevels];
  Prob prefix[3][kPrefixBits];
  Prob dc_prefix[3][kPrefixBits];
  Prob merge[kLevels][3][2];  // version 4: [level][parent's largest class][previous flag]
  explicit Model(const ContextTable& init) {
    static_assert(sizeof(Model) == sizeof(Prob) * kAllContexts);
    std::memcpy(this, init.p.data(), sizeof(Model));
  }
};

inline int magnitude_class(std::int32_t v) {
  const std::int32_t a = v < 0 ? -v : v;
  return a < 2 ? a : 2;
}

inline int level_bucket(std::uint16_t level) {
  return level < kLevels ? level : kLevels - 1;
}

inline std::uint32_t zigzag(std::int32_t v) {
  return (static_cast<std::uint32_t>(v) << 1) ^ static_cast<std::uint32_t>(v >> 31);
}
inline std::int32_t unzigzag(std::uint32_t u) {
  return static_cast<std::int32_t>(u >> 1) ^ -static_cast<std::int32_t>(u & 1);
}

template <class Coder>
void put_golomb(Coder& e, Prob* prefix, std::uint32_t u) {
  const std::uint32_t x = u + 1;
  int k = 31 - __builtin_clz(x);
  for (int i = 0; i < k; ++i) e.bit(prefix[i], 1);
  e.bit(prefix[k], 0);  // k < kPrefixBits: values stay below 2^22
  e.direct(x & ((1u << k) - 1), k);
}

// False when the prefix is longer than the encoder can write.
bool get_golomb(BinDecoder& d, Prob* prefix, std::uint32_t& u) {
  int k = 0;
  while (k < kPrefixBits && d.bit(prefix[k]) == 1) ++k;
  if (k >= kPrefixBits) return false;
  u = ((1u << k) | d.direct(k)) - 1;
  return true;
}

// The rest of a non-zero coefficient value of channel c at level bucket lv in context ctx (its
// zero flag read): sign, > 1, > 2, Exp-Golomb. False when its Exp-Golomb code is longer than
// kMaxMagnitude allows.
inline bool get_nonzero(BinDecoder& d, Model& model, int c, int lv, int ctx, std::int32_t& v) {
  const bool negative = d.direct(1) != 0;
  std::uint32_t a = 1;
  if (d.bit(model.gt1[c][lv][ctx]) != 0) {
    a = 2;
    if (d.bit(model.gt2[c][lv]) != 0) {
      std::uint32_t u = 0;
      if (!get_golomb(d, model.prefix[c], u) || u > kMaxMagnitude - 3u) return false;
      a = u + 3;
    }
  }
  v = negative ? -static_cast<std::int32_t>(a) : static_cast<std::int32_t>(a);
  return true;
}

// One coefficient value of channel c at level bucket lv in context ctx (code_block's
// binarization). False when its Exp-Golomb code is longer than kMaxMagnitude allows.
inline bool get_value(BinDecoder& d, Model& model, int c, int lv, int ctx, std::int32_t& v) {
  v = 0;
  if (d.bit(model.zero[c][lv][ctx]) == 0) return true;
  return get_nonzero(d, model, c, lv, ctx, v);
}

// The largest magnitude class of a merge's three values (the merge flag's parent context).
inline int largest_class(const Vec3i& q) {
  return std::max({magnitude_class(q[0]), magnitude_class(q[1]), magnitude_class(q[2])});
}

template <class Coder>
void code_block(const BlockTree& tree, const Vec3i& dc, std::span<const Vec3i> coefs, Model& model,
                Coder& e, const CoefFormat& format) {
  for (int c = 0; c < 3; ++c) put_golomb(e, model.dc_prefix[c], zigzag(dc[c]));
  int prev[3] = {0, 0, 0};
  unsigned prev_any = 0;
  for (std::size_t m = tree.merges.size(); m-- > 0;) {
    const Merge& g = tree.merges[m];
    const int lv = level_bucket(g.level);
    const Vec3i& q = coefs[m];
    if (format.merge_flags) {
      const unsigned any = q[0] != 0 || q[1] != 0 || q[2] != 0;
      const int pc = g.parent >= 0 ? largest_class(coefs[g.parent]) : 0;
      e.bit(model.merge[lv][pc][prev_any], any);
      prev_any = any;
      if (any == 0) {
        prev[0] = prev[1] = prev[2] = 0;
        continue;
      }
    }
    for (int c = 0; c < 3; ++c) {
      const int p = g.parent >= 0 ? magnitude_class(coefs[g.parent][c]) : 0;
      const int ctx = p * 3 + prev[c] + (c > 0 && q[0] != 0 ? 9 : 0);
      const std::int32_t v = q[c];
      const std::uint32_t a = static_cast<std::uint32_t>(std::abs(v));
      // Version 4: a marked merge whose Y and Co are zero has a non-zero Cg (no flag).
      if (!(format.merge_flags && c == 2 && q[0] == 0 && q[1] == 0))
        e.bit(model.zero[c][lv][ctx], a != 0);
      if (a != 0) {
        e.direct(v < 0 ? 1u : 0u, 1);
        e.bit(model.gt1[c][lv][ctx], a > 1);
        if (a > 1) {
          e.bit(model.gt2[c][lv], a > 2);
          if (a > 2) put_golomb(e, model.prefix[c], a - 3);
        }
      }
      prev[c] = magnitude_class(v);
    }
  }
}

}  // namespace

void count_contexts(const BlockTree& tree, const Vec3i& dc, std::span<const Vec3i> coefs,
                    ContextCounts& counts, const CoefFormat& format) {
  const ContextTable init = ContextTable::uniform();
  Model model(init);
  BitCounter<kAllContexts> counter{&model.zero[0][0][0], counts};
  code_block(tree, dc, coefs, model, counter, format);
}

void encode_coefficients(const BlockTree& tree, const Vec3i& dc, std::span<const Vec3i> coefs,
                         const ContextTable& init, std::vector<std::uint8_t>& out,
                         const CoefFormat& format) {
  Model model(init);
  BinEncoder e(out, format.framing);
  code_block(tree, dc, coefs, model, e, format);
  e.finish();
}

bool decode_coefficients(const BlockTree& tree, std::span<const std::uint8_t> in,
                         const ContextTable& init, Vec3i& dc, std::span<Vec3i> coefs,
                         const CoefFormat& format) {
  Model model(init);
  BinDecoder d(in, format.framing);
  for (int c = 0; c < 3; ++c) {
    std::uint32_t u = 0;
    if (!get_golomb(d, model.dc_prefix[c], u)) return false;
    dc[c] = unzigzag(u);
  }
  int prev[3] = {0, 0, 0};
  unsigned prev_any = 0;
  for (std::size_t m = tree.merges.size(); m-- > 0;) {
    const Merge& g = tree.merges[m];
    const int lv = level_bucket(g.level);
    Vec3i& q = coefs[m];
    q = {0, 0, 0};
    if (format.merge_flags) {
      const int pc = g.parent >= 0 ? largest_class(coefs[g.parent]) : 0;
      prev_any = d.bit(model.merge[lv][pc][prev_any]);
      if (prev_any == 0) {
        prev[0] = prev[1] = prev[2] = 0;
        continue;
      }
    }
    for (int c = 0; c < 3; ++c) {
      const int p = g.parent >= 0 ? magnitude_class(coefs[g.parent][c]) : 0;
      const int ctx = p * 3 + prev[c] + (c > 0 && q[0] != 0 ? 9 : 0);
      std::int32_t v = 0;
      if (format.merge_flags && c == 2 && q[0] == 0 && q[1] == 0) {  // Cg known non-zero
        if (!get_nonzero(d, model, c, lv, ctx, v)) return false;
      } else if (!get_value(d, model, c, lv, ctx, v)) {
        return false;
      }
      q[c] = v;
      prev[c] = magnitude_class(v);
    }
  }
  return d.whole();
}

namespace {

// decode_values for one format: kMerges, version 4's merge flags.
// Per split, cls holds the three channels' magnitude classes, 2 bits each, and (kMerges) their
// largest at bits 6..7 (32-bit words: a byte array would alias every other store of the loop
// and force reloads).
template <bool kMerges>
bool decode_values_as(const SplitTree& tree, BinDecoder& d, Model& model,
                      const std::array<float, 3>& step, std::span<Vec4f> nodes,
                      std::uint32_t* cls) {
  const std::size_t n = tree.leaves, splits = tree.splits.size();
  Vec4f* node = nodes.data();
  const Split* split = tree.splits.data();
  const std::uint32_t* order = tree.order.data();
  const Vec4f steps = {step[0], step[1], step[2], 0.0f};
  {
    Vec4f dc = {0, 0, 0, 0};
    for (int c = 0; c < 3; ++c) {
      std::uint32_t u = 0;
      if (!get_golomb(d, model.dc_prefix[c], u)) return false;
      dc[c] = static_cast<float>(unzigzag(u)) * step[c];
    }
    node[tree.root] = dc;
  }
  auto cls_of = [](std::int32_t v) {
    return static_cast<unsigned>(v == 0 ? 0 : (v == 1 || v == -1 ? 1 : 2));
  };
  unsigned prev = 0;      // the previous coefficient's classes, packed as cls
  unsigned prev_any = 0;  // kMerges: the previous merge's flag
  for (std::size_t m = splits; m-- > 0;) {
    const std::uint32_t x = order[m];
    const Split& g = split[x];
    const int lv = level_bucket(static_cast<std::uint16_t>(g.level));
    const unsigned parent = g.parent != kNone ? cls[g.parent] : 0u;
    const Vec4f lo = node[n + x];
    if constexpr (kMerges) {
      prev_any = d.bit(model.merge[lv][parent >> 6][prev_any]);
      if (prev_any == 0) {  // all three zero: as below
        cls[x] = 0;
        prev = 0;
        node[g.a] = g.ca * lo;
        node[g.b] = g.cb * lo + 0.0f;
        continue;
      }
    }
    // code_block's contexts, channel by channel: 3·parent class + previous class, + 9 for Co /
    // Cg when Y is non-zero.
    const int c0 = static_cast<int>((parent & 3u) * 3 + (prev & 3u));
    const int c1 = static_cast<int>(((parent >> 2) & 3u) * 3 + ((prev >> 2) & 3u));
    const int c2 = static_cast<int>(((parent >> 4) & 3u) * 3 + ((prev >> 4) & 3u));
    std::int32_t v0 = 0, v1 = 0, v2 = 0;
    if (d.bit(model.zero[0][lv][c0]) != 0 && !get_nonzero(d, model, 0, lv, c0, v0)) return false;
    const int y9 = v0 != 0 ? 9 : 0;
    if (d.bit(model.zero[1][lv][c1 + y9]) != 0 && !get_nonzero(d, model, 1, lv, c1 + y9, v1))
      return false;
    // Version 4: Cg of a marked merge whose Y and Co are zero is non-zero (no zero flag).
    const bool cg_known = kMerges && v0 == 0 && v1 == 0;
    if ((cg_known || d.bit(model.zero[2][lv][c2 + y9]) != 0) &&
        !get_nonzero(d, model, 2, lv, c2 + y9, v2))
      return false;
    const unsigned c0v = cls_of(v0), c1v = cls_of(v1), c2v = cls_of(v2);
    unsigned packed = c0v | c1v << 2 | c2v << 4;
    prev = packed;
    if constexpr (kMerges) packed |= std::max({c0v, c1v, c2v}) << 6;
    cls[x] = packed;
    if (!kMerges && packed == 0) {  // all three zero: unmerge() with hi = +0 (b + 0 keeps its
                                    // zero's sign)
      node[g.a] = g.ca * lo;
      node[g.b] = g.cb * lo + 0.0f;
      continue;
    }
    const Vec4f q = {static_cast<float>(v0), static_cast<float>(v1), static_cast<float>(v2), 0.0f};
    const Vec4f hi = q * steps;
    node[g.a] = g.ca * lo - g.cb * hi;  // unmerge(): reconstruct()'s split with prediction 0
    node[g.b] = g.cb * lo + g.ca * hi;
  }
  return d.whole();
}

}  // namespace

bool decode_values(const SplitTree& tree, std::span<const std::uint8_t> in,
                   const ContextTable& init, const std::array<float, 3>& step,
                   std::span<Vec4f> nodes, std::vector<std::uint32_t>& classes,
                   const CoefFormat& format) {
  Model model(init);
  BinDecoder d(in, format.framing);
  classes.resize(tree.splits.size());
  return format.merge_flags ? decode_values_as<true>(tree, d, model, step, nodes, classes.data())
                            : decode_values_as<false>(tree, d, model, step, nodes, classes.data());
}

}  // namespace voxdag::block
