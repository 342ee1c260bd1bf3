// Tests of the block color codec (src/color/block/): the merge tree and transform against a
// naive map-based RAHT, the range coder and coefficient coder (round trips, code length against
// the model's ideal length), codec round trips within the error bound derived from the
// quantizer, the PSNR search, random access against sequential decode, golden payloads
// (tests/data/color/block-v1-*.bin, regenerated with VOXDAG_REGENERATE_GOLDEN=1), corrupted and
// truncated payloads, options, and the codec through a .vdag scene.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <random>
#include <string_view>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "color/block/block_codec.hpp"
#include "color/block/block_transform.hpp"
#include "color/block/coef_coder.hpp"
#include "color/block/range_coder.hpp"
#include "color/block/ycocg.hpp"
#include "core/bytes.hpp"
#include "test_util.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/io.hpp"
#include "voxdag/metrics.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {
namespace {

using block::BlockTree;
using block::Vec3f;
using block::Vec3i;

// ---- streams ----------------------------------------------------------------------------------

std::vector<Rgb8> random_stream(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<Rgb8> c(n);
  for (auto& x : c) x = {std::uint8_t(rng()), std::uint8_t(rng()), std::uint8_t(rng())};
  return c;
}

std::vector<Rgb8> smooth_stream(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<Rgb8> c(n);
  const double f = 0.001 + (rng() % 100) * 1e-4;
  for (std::size_t i = 0; i < n; ++i) {
    auto ch = [&](double ph) {
      return std::uint8_t(
          std::clamp(128 + 100 * std::sin(f * i + ph) + int(rng() % 5) - 2, 0.0, 255.0));
    };
    c[i] = {ch(0), ch(1), ch(2)};
  }
  return c;
}

std::vector<Rgb8> few_color_stream(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  const Rgb8 palette[3] = {{200, 30, 30}, {20, 200, 40}, {250, 250, 250}};
  std::vector<Rgb8> c(n);
  std::size_t i = 0;
  while (i < n) {
    const Rgb8 p = palette[rng() % 3];
    for (std::size_t k = rng() % 300 + 1; k > 0 && i < n; --k) c[i++] = p;
  }
  return c;
}

// ---- the transform against a naive RAHT -----------------------------------------------------

struct NaiveNode {
  Vec3f v;
  double w;
};

// RAHT by definition: a map key -> (value, weight); per level, siblings (keys equal above bit 0)
// merge with the weighted butterfly in key order, then every key drops its low bit.
void naive_raht(std::vector<std::uint64_t> keys, const std::vector<Vec3f>& leaves, Vec3f& dc,
                std::vector<Vec3f>& coefs) {
  std::map<std::uint64_t, NaiveNode> level;
  for (std::size_t i = 0; i < keys.size(); ++i) level[keys[i]] = {leaves[i], 1.0};
  coefs.clear();
  while (level.size() > 1) {
    std::map<std::uint64_t, NaiveNode> up;
    for (auto it = level.begin(); it != level.end(); ++it) {
      auto next = std::next(it);
      if (next != level.end() && (it->first >> 1) == (next->first >> 1)) {
        const double wa = it->second.w, wb = next->second.w;
        const double ca = std::sqrt(wa / (wa + wb)), cb = std::sqrt(wb / (wa + wb));
        NaiveNode n{{}, wa + wb};
        Vec3f h;
        for (int c = 0; c < 3; ++c) {
          n.v[c] = float(ca * it->second.v[c] + cb * next->second.v[c]);
          h[c] = float(ca * next->second.v[c] - cb * it->second.v[c]);
        }
        coefs.push_back(h);
        up[it->first >> 1] = n;
        it = next;
      } else {
        up[it->first >> 1] = it->second;
      }
    }
    level = std::move(up);
  }
  dc = level.begin()->second.v;
}

std::vector<std::uint64_t> sorted_keys(std::size_t n, std::mt19937& rng, std::uint64_t range) {
  std::map<std::uint64_t, int> s;
  while (s.size() < n) s[rng() % range] = 0;
  std::vector<std::uint64_t> k;
  for (auto& [key, _] : s) k.push_back(key);
  return k;
}

RC_GTEST_PROP(BlockTransform, MatchesNaiveRahtAndInverts, ()) {
  const auto n = *rc::gen::inRange<std::size_t>(1, 300);
  const bool positions = *rc::gen::arbitrary<bool>();
  std::mt19937 rng(*rc::gen::arbitrary<std::uint32_t>());
  std::vector<std::uint64_t> keys;
  if (positions) {
    for (std::size_t i = 0; i < n; ++i) keys.push_back(i);
  } else {
    keys = sorted_keys(n, rng, std::uint64_t{1} << 20);
  }
  std::vector<Vec3f> leaves(n);
  for (auto& v : leaves)
    v = {float(rng() % 256), float(rng() % 256) - 128, float(rng() % 256) - 128};
  const BlockTree tree =
      positions ? block::position_tree(std::uint32_t(n)) : block::block_tree(keys);
  RC_ASSERT(tree.merges.size() == n - 1);
  Vec3f dc, ndc;
  std::vector<Vec3f> coefs(n - 1), ncoefs, work, back(n);
  block::forward(tree, leaves, dc, coefs, work);
  naive_raht(keys, leaves, ndc, ncoefs);
  RC_ASSERT(ncoefs.size() == coefs.size());
  double energy_in = 0, energy_out = 0;
  for (int c = 0; c < 3; ++c) {
    RC_ASSERT(std::fabs(dc[c] - ndc[c]) <= 1e-3f * (1 + std::fabs(ndc[c])));
    energy_out += double(dc[c]) * dc[c];
  }
  for (std::size_t m = 0; m < coefs.size(); ++m)
    for (int c = 0; c < 3; ++c) {
      RC_ASSERT(std::fabs(coefs[m][c] - ncoefs[m][c]) <= 1e-2f);
      energy_out += double(coefs[m][c]) * coefs[m][c];
    }
  for (auto& v : leaves)
    for (int c = 0; c < 3; ++c) energy_in += double(v[c]) * v[c];
  RC_ASSERT(std::fabs(energy_in - energy_out) <= 1e-4 * energy_in + 1e-3);  // orthonormal
  block::inverse(tree, dc, coefs, back, work);
  for (std::size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) RC_ASSERT(std::fabs(back[i][c] - leaves[i][c]) <= 1e-2f);
}

// n increasing keys for the tree properties: positions 0..n-1 (for a few bits of key width or
// n < 3), else n distinct random keys of a random width in 12..64 bits.
std::vector<std::uint64_t> tree_keys(std::size_t n) {
  const auto bits = *rc::gen::inRange(1, 64);
  std::mt19937_64 rng(*rc::gen::arbitrary<std::uint64_t>());
  std::vector<std::uint64_t> keys;
  if (bits < 12 || n < 3) {
    for (std::size_t i = 0; i < n; ++i) keys.push_back(i);
  } else {
    std::map<std::uint64_t, int> s;
    const std::uint64_t mask = bits == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1;
    while (s.size() < n) s[rng() & mask] = 0;
    for (auto& [key, _] : s) keys.push_back(key);
  }
  return keys;
}

RC_GTEST_PROP(BlockTransform, FastTreeEqualsReference, ()) {
  const auto n = *rc::gen::inRange<std::size_t>(1, 2000);
  const std::vector<std::uint64_t> keys = tree_keys(n);
  BlockTree fast, ref;
  block::build_block_tree(keys, fast, false);
  block::build_block_tree_reference(keys, ref);
  RC_ASSERT(fast.leaves == ref.leaves);
  RC_ASSERT(fast.root == ref.root);
  RC_ASSERT(fast.merges.size() == ref.merges.size());
  for (std::size_t m = 0; m < ref.merges.size(); ++m) {
    const auto &f = fast.merges[m], &r = ref.merges[m];
    RC_ASSERT(f.a == r.a);
    RC_ASSERT(f.b == r.b);
    RC_ASSERT(f.parent == r.parent);
    RC_ASSERT(f.level == r.level);
    RC_ASSERT(std::memcmp(&f.ca, &r.ca, sizeof(float)) == 0);  // bit-identical butterflies
    RC_ASSERT(std::memcmp(&f.cb, &r.cb, sizeof(float)) == 0);
  }
  BlockTree with;
  block::build_block_tree(keys, with, true);  // neighbors: the reference
  RC_ASSERT(with.merges.size() == ref.merges.size());
  for (std::size_t m = 0; m < ref.merges.size(); ++m) {
    RC_ASSERT(with.merges[m].left == ref.merges[m].left);
    RC_ASSERT(with.merges[m].right == ref.merges[m].right);
  }
}

// The fused decoder's split tree is BlockTree renumbered: merge m is split order[m], BlockTree
// node n + m is node n + order[m]; children, parents, levels and butterflies agree exactly.
RC_GTEST_PROP(BlockTransform, SplitTreeEqualsBlockTree, ()) {
  const auto n = *rc::gen::inRange<std::size_t>(1, 3000);
  const std::vector<std::uint64_t> keys = tree_keys(n);
  const BlockTree ref = block::block_tree(keys);
  block::SplitTree split;
  block::build_split_tree(keys, split);
  RC_ASSERT(split.leaves == ref.leaves);
  RC_ASSERT(split.splits.size() == ref.merges.size());
  RC_ASSERT(split.order.size() == ref.merges.size());
  const auto leaves = static_cast<std::uint32_t>(n);
  // BlockTree node -> split-tree node.
  auto node = [&](std::uint32_t v) { return v < leaves ? v : leaves + split.order[v - leaves]; };
  RC_ASSERT(split.root == node(ref.root));
  for (std::size_t m = 0; m < ref.merges.size(); ++m) {
    const auto& r = ref.merges[m];
    const auto& s = split.splits[split.order[m]];
    RC_ASSERT(s.a == node(r.a));
    RC_ASSERT(s.b == node(r.b));
    RC_ASSERT(s.parent == (r.parent < 0 ? block::kNone : split.order[r.parent]));
    RC_ASSERT(s.level == r.level);
    RC_ASSERT(std::memcmp(&s.ca, &r.ca, sizeof(float)) == 0);
    RC_ASSERT(std::memcmp(&s.cb, &r.cb, sizeof(float)) == 0);
  }
}

// The fused decoder's YCoCg -> RGB (SSE4.1 where built with it) against the scalar one, on
// values around the rounding ties and the clamps as well as anywhere.
RC_GTEST_PROP(BlockTransform, VectorToRgbEqualsScalar, ()) {
  std::mt19937 rng(*rc::gen::arbitrary<std::uint32_t>());
  for (int k = 0; k < 2000; ++k) {
    Vec3f v;
    for (auto& c : v) {
      switch (rng() % 4) {
        case 0:
          c = float(int(rng() % 1200) - 600) * 0.5f;
          break;  // halves: ties
        case 1:
          c = float(int(rng() % 1200) - 600) * 0.25f;
          break;
        case 2:
          c = (rng() % 2 ? -0.0f : 0.0f);
          break;
        default:
          c = std::ldexp(float(int(rng() % 2000001) - 1000000), -int(rng() % 24));
          break;
      }
    }
    const block::Vec4f w = {v[0], v[1], v[2], 0.0f};
    const Rgb8 a = block::to_rgb(v), b = block::to_rgb(w);
    RC_ASSERT(a == b);
  }
}

// ---- the range coder and the coefficient coder -----------------------------------------------

RC_GTEST_PROP(BlockRangeCoder, RoundTripNearIdealLength, ()) {
  const auto n = *rc::gen::inRange<std::size_t>(0, 5000);
  std::mt19937 rng(*rc::gen::arbitrary<std::uint32_t>());
  const unsigned skew = *rc::gen::inRange<unsigned>(1, 4096);
  std::vector<unsigned> bits(n), ctx(n), direct(n);
  for (std::size_t i = 0; i < n; ++i) {
    ctx[i] = rng() % 4;
    bits[i] = (rng() % 4096) < (ctx[i] == 0 ? skew : 2048) ? 1u : 0u;
    direct[i] = rng() % 8 == 0 ? 1 + rng() % 24 : 0;
  }
  std::vector<std::uint8_t> out;
  block::BinEncoder e(out);
  block::Prob p[4] = {block::kProbInit, block::kProbInit, 1000, 3000};
  block::Prob ideal[4] = {block::kProbInit, block::kProbInit, 1000, 3000};
  double ideal_bits = 0;
  std::vector<std::uint32_t> dvals(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double p0 = ideal[ctx[i]] / 4096.0;
    ideal_bits += -std::log2(bits[i] ? 1 - p0 : p0);
    // the reference model update, written out
    ideal[ctx[i]] =
        bits[i] ? block::Prob(ideal[ctx[i]] - (ideal[ctx[i]] >> block::kAdaptShift))
                : block::Prob(ideal[ctx[i]] + ((4096 - ideal[ctx[i]]) >> block::kAdaptShift));
    e.bit(p[ctx[i]], bits[i]);
    if (direct[i]) {
      dvals[i] = rng() & ((1u << direct[i]) - 1);
      e.direct(dvals[i], int(direct[i]));
      ideal_bits += direct[i];
    }
  }
  e.finish();
  RC_ASSERT(out.size() * 8.0 <= ideal_bits * 1.01 + 48);
  block::BinDecoder d(out);
  block::Prob q[4] = {block::kProbInit, block::kProbInit, 1000, 3000};
  for (std::size_t i = 0; i < n; ++i) {
    RC_ASSERT(d.bit(q[ctx[i]]) == bits[i]);
    if (direct[i]) RC_ASSERT(d.direct(int(direct[i])) == dvals[i]);
  }
  RC_ASSERT(!d.overrun());
}

// The compact framing (payload version 3): the same symbols decode from fewer bytes (no leading
// byte, a short flush) and the decoder reads every byte and at most 4 past the end (changed or
// appended bytes are the checksums' to catch: a decoder reading zeros past the end may not
// notice them).
RC_GTEST_PROP(BlockRangeCoder, CompactFramingRoundTrip, ()) {
  const auto n = *rc::gen::inRange(0, 3000);
  std::mt19937 rng(*rc::gen::arbitrary<std::uint32_t>());
  const int skew = *rc::gen::inRange(1, 12);
  std::vector<unsigned> bits(n);
  std::vector<int> kind(n);
  for (int i = 0; i < n; ++i) {
    kind[i] = int(rng() % 5);  // 0..3: one of four adaptive contexts; 4: a direct bit
    bits[i] = rng() % (1u << skew) == 0 ? 1u : 0u;
  }
  auto encode = [&](block::Framing f) {
    std::vector<std::uint8_t> out;
    block::BinEncoder e(out, f);
    block::Prob p[4] = {block::kProbInit, block::kProbInit, block::kProbInit, block::kProbInit};
    for (int i = 0; i < n; ++i)
      if (kind[i] == 4)
        e.direct(bits[i], 1);
      else
        e.bit(p[kind[i]], bits[i]);
    e.finish();
    return out;
  };
  auto decodes = [&](std::span<const std::uint8_t> in, block::Framing f) {
    block::BinDecoder d(in, f);
    block::Prob p[4] = {block::kProbInit, block::kProbInit, block::kProbInit, block::kProbInit};
    for (int i = 0; i < n; ++i) {
      const unsigned b = kind[i] == 4 ? d.direct(1) : d.bit(p[kind[i]]);
      if (b != bits[i]) return false;
    }
    return d.whole();
  };
  const auto lzma = encode(block::Framing::kLzma), compact = encode(block::Framing::kCompact);
  RC_ASSERT(lzma.size() >= 5);
  RC_ASSERT(compact.size() + 1 <= lzma.size());
  RC_ASSERT(lzma[0] == 0);  // the byte the compact framing leaves out
  RC_ASSERT(decodes(lzma, block::Framing::kLzma));
  RC_ASSERT(decodes(compact, block::Framing::kCompact));
}

// The coefficient coding of payload versions 1 (0), 3 (1) and 4 (2).
block::CoefFormat coef_format_of(int k) {
  return k == 2   ? block::kMergeFlagFormat
         : k == 1 ? block::CoefFormat(block::Framing::kCompact)
                  : block::CoefFormat(block::Framing::kLzma);
}

// Every format (versions 1, 3, 4) gives back its coefficients exactly.
RC_GTEST_PROP(BlockCoefCoder, RoundTrip, ()) {
  const auto n = *rc::gen::inRange<std::uint32_t>(1, 2000);
  const BlockTree tree = block::position_tree(n);
  std::mt19937 rng(*rc::gen::arbitrary<std::uint32_t>());
  const int spread = *rc::gen::element(0, 1, 3, 40, 5000, block::kMaxMagnitude);
  std::vector<Vec3i> q(tree.merges.size());
  auto value = [&] {
    if (spread == 0 || rng() % 3 == 0) return 0;
    const int v = int(rng() % (std::uint32_t(spread) + 1));
    return rng() % 2 ? -v : v;
  };
  for (auto& v : q) v = {value(), value(), value()};
  const Vec3i dc = {value(), value(), -value()};
  const block::CoefFormat format = coef_format_of(*rc::gen::inRange(0, 3));
  block::ContextCounts counts;
  block::count_contexts(tree, dc, q, counts, format);
  const bool trained = *rc::gen::arbitrary<bool>();
  const block::ContextTable table =
      trained ? block::ContextTable::from_counts(counts) : block::ContextTable::uniform();
  std::vector<std::uint8_t> out;
  block::encode_coefficients(tree, dc, q, table, out, format);
  Vec3i dc2;
  std::vector<Vec3i> q2(q.size());
  RC_ASSERT(block::decode_coefficients(tree, out, table, dc2, q2, format));
  RC_ASSERT(dc2 == dc);
  RC_ASSERT(q2 == q);
  // A block cut short never decodes to success silently beyond its bytes.
  if (out.size() > 6) {
    std::vector<std::uint8_t> cut(out.begin(), out.begin() + out.size() / 2);
    Vec3i dc3;
    std::vector<Vec3i> q3(q.size());
    const bool ok = block::decode_coefficients(tree, cut, table, dc3, q3, format);
    RC_ASSERT(!ok || q3 != q || dc3 != dc || cut.size() >= out.size() - 5);
  }
}

// The decoder's fused pass (decode_values: coefficients and inverse butterflies at once) against
// the obviously-correct two-pass path (decode_coefficients, then reconstruct without
// prediction): bit-identical node values, and the same verdict on a block cut short. Trees over
// positions or random sorted keys; coefficients of random, smooth or uniformly random streams
// quantized at a random step, or raw random values of any magnitude.
RC_GTEST_PROP(BlockCoefCoder, FusedDecodeEqualsReference, ()) {
  const auto n = *rc::gen::inRange<std::uint32_t>(1, 3000);
  std::mt19937 rng(*rc::gen::arbitrary<std::uint32_t>());
  const bool positions = *rc::gen::arbitrary<bool>();
  std::vector<std::uint64_t> keys(n);
  if (positions)
    for (std::uint32_t i = 0; i < n; ++i) keys[i] = i;
  else
    keys = sorted_keys(n, rng, 1ull << 36);
  const BlockTree tree = block::block_tree(keys);
  block::Quantizer quant;
  quant.predict = false;
  const float step = *rc::gen::element(0.5f, 2.0f, 7.5f, 24.0f);
  quant.step = {step, step * 1.2247449f, step};
  const int kind = *rc::gen::inRange(0, 4);
  std::vector<Vec3i> q(tree.merges.size());
  Vec3i dc{};
  if (kind < 3) {  // a stream's quantized coefficients
    const auto colors = kind == 0   ? random_stream(n, rng())
                        : kind == 1 ? smooth_stream(n, rng())
                                    : few_color_stream(n, rng());
    std::vector<Vec3f> leaves(n), coefs(tree.merges.size()), work, work2, recon(n);
    for (std::uint32_t i = 0; i < n; ++i) {
      const float r = colors[i].r, g = colors[i].g, b = colors[i].b;
      leaves[i] = {(r + 2 * g + b) * 0.25f, (r - b) * 0.5f, (2 * g - r - b) * 0.25f};
    }
    Vec3f fdc;
    block::forward(tree, leaves, fdc, coefs, work);
    block::quantize(tree, work, quant, dc, q, recon, work2);
  } else {  // raw values of any magnitude the coder allows
    const int spread = *rc::gen::element(1, 3, 40, 5000, block::kMaxMagnitude);
    auto value = [&] {
      if (rng() % 3 == 0) return 0;
      const int v = int(rng() % (std::uint32_t(spread) + 1));
      return rng() % 2 ? -v : v;
    };
    for (auto& v : q) v = {value(), value(), value()};
    dc = {value(), value(), -value()};
  }
  const block::CoefFormat format = coef_format_of(*rc::gen::inRange(0, 3));
  block::ContextCounts counts;
  block::count_contexts(tree, dc, q, counts, format);
  const block::ContextTable table = block::ContextTable::from_counts(counts);
  std::vector<std::uint8_t> bytes;
  block::encode_coefficients(tree, dc, q, table, bytes, format);
  auto reference = [&](std::span<const std::uint8_t> in, std::vector<Vec3f>& leaves) {
    Vec3i rdc;
    std::vector<Vec3i> rq(tree.merges.size());
    if (!block::decode_coefficients(tree, in, table, rdc, rq, format)) return false;
    std::vector<Vec3f> work;
    leaves.resize(n);
    block::reconstruct(tree, rdc, rq, quant, leaves, work);
    return true;
  };
  block::SplitTree split;
  block::build_split_tree(keys, split);
  auto fused = [&](std::span<const std::uint8_t> in, std::vector<Vec3f>& leaves) {
    std::vector<block::Vec4f> nodes(2 * n - 1);
    std::vector<std::uint32_t> classes;
    if (!block::decode_values(split, in, table, quant.step, nodes, classes, format)) return false;
    leaves.resize(n);
    for (std::uint32_t i = 0; i < n; ++i) leaves[i] = {nodes[i][0], nodes[i][1], nodes[i][2]};
    return true;
  };
  std::vector<Vec3f> a, b;
  RC_ASSERT(reference(bytes, a));
  RC_ASSERT(fused(bytes, b));
  RC_ASSERT(std::memcmp(a.data(), b.data(), n * sizeof(Vec3f)) == 0);
  const std::size_t cut = bytes.size() / 2;
  const std::span<const std::uint8_t> half(bytes.data(), cut);
  RC_ASSERT(reference(half, a) == fused(half, b));
}

// ---- the codec --------------------------------------------------------------------------------

std::vector<Rgb8> decode_all(const ColorDecoder& d) {
  std::vector<Rgb8> out(d.size());
  d.decode(0, out);
  return out;
}

double sse(const std::vector<Rgb8>& a, const std::vector<Rgb8>& b) {
  double e = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const int dr = int(a[i].r) - b[i].r, dg = int(a[i].g) - b[i].g, db = int(a[i].b) - b[i].b;
    e += dr * dr + dg * dg + db * db;
  }
  return e;
}

std::vector<Rgb8> stream_of_kind(int kind, std::size_t n, std::uint32_t seed) {
  return kind == 0 ? random_stream(n, seed)
                   : (kind == 1 ? smooth_stream(n, seed) : few_color_stream(n, seed));
}

// The error bound of a fixed step: each coefficient (orthonormal transform) is off by at most
// (1 - rounding)·step of its channel, the YCoCg -> RGB map at most doubles luma and Cg errors'
// energy (|eR|²+|eG|²+|eB|² <= 4eY² + 2eCo² + 4eCg²), and rounding to 8 bits adds 0.5 per value.
RC_GTEST_PROP(BlockCodec, RoundTripWithinStepBound, ()) {
  const int kind = *rc::gen::inRange(0, 3);
  const auto n = *rc::gen::inRange<std::size_t>(0, 6000);
  const auto colors = stream_of_kind(kind, n, *rc::gen::arbitrary<std::uint32_t>());
  BlockOptions o;
  o.psnr = 0;
  o.step = *rc::gen::element(0.5, 2.0, 8.0, 30.0);
  o.block = *rc::gen::element(64u, 256u, 4096u);
  o.rounding = *rc::gen::element(0.5, 0.35, 0.2);
  o.chroma = *rc::gen::element(1.0, 2.0);
  o.predict = *rc::gen::arbitrary<bool>();
  o.version = *rc::gen::element(1u, 3u, 4u);
  BlockEncodeReport report;
  auto p = encode_block_payload(colors, {}, o, &report);
  RC_ASSERT(p.has_value());
  RC_ASSERT((*p)[20] == 0);
  RC_ASSERT(p.has_value());
  auto d = block_codec().open(*p, n);
  RC_ASSERT(d.has_value());
  const auto out = decode_all(**d);
  const auto& s = report.steps;
  const double k = 1 - o.rounding;
  const double bound = k * std::sqrt(n * (4 * s[0] * s[0] + 2 * s[1] * s[1] + 4 * s[2] * s[2])) +
                       0.5 * std::sqrt(3.0 * n);
  RC_ASSERT(std::sqrt(sse(out, colors)) <= bound * 1.001 + 1e-6);
  const double expected_psnr = sse(out, colors) == 0
                                   ? std::numeric_limits<double>::infinity()
                                   : 10 * std::log10(255.0 * 255.0 * 3 * n / sse(out, colors));
  RC_ASSERT(report.rgb_psnr == expected_psnr);  // the encoder measured what the decoder gives
}

RC_GTEST_PROP(BlockCodec, PsnrTargetIsMet, ()) {
  const int kind = *rc::gen::inRange(0, 3);
  const auto n = *rc::gen::inRange<std::size_t>(1, 20000);
  const auto colors = stream_of_kind(kind, n, *rc::gen::arbitrary<std::uint32_t>());
  const double target = *rc::gen::element(30.0, 38.5, 45.0);
  auto p = encode_colors(colors, fmt::format("block:psnr={}", target));
  RC_ASSERT(p.has_value());
  auto d = block_codec().open(*p, n);
  RC_ASSERT(d.has_value());
  const auto out = decode_all(**d);
  const double e = sse(out, colors);
  RC_ASSERT(e == 0 || 10 * std::log10(255.0 * 255.0 * 3 * n / e) >= target);
}

RC_GTEST_PROP(BlockCodec, RandomAccessEqualsSequentialDecode, ()) {
  const auto n = *rc::gen::inRange<std::size_t>(1, 9000);
  const auto colors =
      stream_of_kind(*rc::gen::inRange(0, 3), n, *rc::gen::arbitrary<std::uint32_t>());
  const auto block = *rc::gen::element(64, 512, 4096);
  const auto version = *rc::gen::element(1, 3, 4);
  auto p = encode_colors(colors, fmt::format("block:step=6,block={},version={}", block, version));
  RC_ASSERT(p.has_value());
  auto d = block_codec().open(*p, n);
  RC_ASSERT(d.has_value());
  const auto all = decode_all(**d);
  for (std::size_t i = 0; i < n; ++i) RC_ASSERT((*d)->at(i) == all[i]);
  for (std::size_t i = n; i-- > 0;) RC_ASSERT((*d)->at(i) == all[i]);
  std::mt19937 rng(*rc::gen::arbitrary<std::uint32_t>());
  for (int t = 0; t < 20; ++t) {
    const std::size_t first = rng() % n, len = rng() % (n - first + 1);
    std::vector<Rgb8> part(len);
    (*d)->decode(first, part);
    RC_ASSERT(std::equal(part.begin(), part.end(), all.begin() + first));
  }
}

// The lossless mode (payload version 2) gives back exactly the input, through at(), decode() and
// verify, with position keys and with Morton keys, for any block size.
RC_GTEST_PROP(BlockCodec, LosslessRoundTripIsExact, ()) {
  const auto n = *rc::gen::inRange<std::size_t>(0, 9000);
  const int kind = *rc::gen::inRange(0, 3);
  const auto seed = *rc::gen::arbitrary<std::uint32_t>();
  const auto colors = stream_of_kind(kind, n, seed);
  const auto block = *rc::gen::element(64, 512, 4096);
  const bool morton = *rc::gen::arbitrary<bool>();
  std::mt19937 rng(seed);
  const auto keys =
      morton ? sorted_keys(n, rng, std::uint64_t{1} << 36) : std::vector<std::uint64_t>{};
  SlotCodes source;
  if (morton)
    source = [&](std::uint64_t first, std::span<std::uint64_t> out) {
      std::copy_n(keys.begin() + first, out.size(), out.begin());
    };
  BlockEncodeReport report;
  auto o = parse_block_options(fmt::format("lossless,block={}", block));
  RC_ASSERT(o.has_value());
  auto p = encode_block_payload(colors, source, *o, &report);
  RC_ASSERT(p.has_value());
  RC_ASSERT(bytes::load_le<std::uint32_t>(p->data() + 4) == 2u);  // version 2
  RC_ASSERT((*p)[21] == 2);                                       // the lossless flag
  RC_ASSERT((*p)[20] == (morton ? 1 : 0));
  RC_ASSERT(std::isinf(report.rgb_psnr));
  auto d = open_block_payload(*p, n, source);
  RC_ASSERT(d.has_value());
  const auto all = decode_all(**d);
  RC_ASSERT(all == colors);
  for (std::size_t i = 0; i < n; i += 1 + i % 7) RC_ASSERT((*d)->at(i) == colors[i]);
  RC_ASSERT(verify_block_payload(*p, n, source).has_value());
}

TEST(BlockCodec, LosslessBeatsTheLossyCoderOnFewColors) {
  // Piecewise-constant streams: the lossless mode's flags and color cache cost less than the
  // lossy coder at a near-lossless step (and are exact).
  const auto colors = few_color_stream(20000, 5);
  auto lossless = encode_colors(colors, "block:lossless");
  auto fine = encode_colors(colors, "block:step=0.5");
  ASSERT_TRUE(lossless && fine);
  EXPECT_LT(lossless->size(), fine->size());
  EXPECT_EQ(decode_all(**block_codec().open(*lossless, colors.size())), colors);
}

TEST(BlockCodec, MortonKeysRoundTripThroughKeySource) {
  std::mt19937 rng(7);
  const std::size_t n = 5000;
  const auto keys = sorted_keys(n, rng, std::uint64_t{1} << 30);
  const auto colors = smooth_stream(n, 3);
  BlockOptions o;
  o.keys = BlockKeys::kMorton;
  o.block = 1024;
  BlockEncodeReport report;
  auto source = [&](std::uint64_t first, std::span<std::uint64_t> out) {
    std::copy_n(keys.begin() + first, out.size(), out.begin());
  };
  auto p = encode_block_payload(colors, source, o, &report);
  ASSERT_TRUE(p) << p.error().to_string();
  EXPECT_EQ((*p)[20], 1);  // Morton keys
  EXPECT_GE(report.rgb_psnr, o.psnr);
  auto without = block_codec().open(*p, n);
  ASSERT_FALSE(without);
  EXPECT_EQ(without.error().code, ErrorCode::kUnsupported);
  auto d = open_block_payload(*p, n, source);
  ASSERT_TRUE(d) << d.error().to_string();
  const auto all = decode_all(**d);
  EXPECT_NEAR(10 * std::log10(255.0 * 255.0 * 3 * n / sse(all, colors)), report.rgb_psnr, 1e-9);
  for (std::size_t i = 0; i < n; i += 37) EXPECT_EQ((*d)->at(i), all[i]);
  EXPECT_TRUE(verify_block_payload(*p, n, source));
  // Codes not increasing are refused by the encoder.
  auto bad = keys;
  std::swap(bad[10], bad[11]);
  auto bad_source = [&](std::uint64_t first, std::span<std::uint64_t> out) {
    std::copy_n(bad.begin() + first, out.size(), out.begin());
  };
  EXPECT_FALSE(encode_block_payload(colors, bad_source, o));
  // keys=auto with codes: Morton; keys=position: positions.
  auto autop = encode_colors(colors, "block:block=1024", source);
  ASSERT_TRUE(autop);
  EXPECT_EQ(*autop, *encode_block_payload(colors, source, o));
  auto posp = encode_colors(colors, "block:keys=position,block=1024", source);
  ASSERT_TRUE(posp);
  EXPECT_EQ((*posp)[20], 0);
}

// encode_stream (capabilities().streams): piece by piece, in memory or spilled, the bytes of
// encode_colors, with the compare callback seeing every color and its decoded value; streams of
// more than 256 blocks (a sample smaller than the stream) and several pieces.
void stream_encode_case(std::size_t n, const std::string& spec, bool morton, bool spill) {
  const auto colors = stream_of_kind(static_cast<int>(n % 3), n, static_cast<std::uint32_t>(n));
  std::mt19937 rng(static_cast<std::uint32_t>(n));
  std::vector<std::uint64_t> keys(morton ? n : 0);
  for (std::size_t i = 0; i < keys.size(); ++i) keys[i] = (i ? keys[i - 1] : 0) + 1 + rng() % 64;
  SlotCodes source;
  if (morton)
    source = [&](std::uint64_t first, std::span<std::uint64_t> out) {
      std::copy_n(keys.begin() + first, out.size(), out.begin());
    };
  auto expected = encode_colors(colors, spec, source);
  ASSERT_TRUE(expected.has_value());
  test::TempDir dir;
  ColorStreamBuilder builder(5, false, ColorStream::kMinBlockColors);
  if (spill) ASSERT_TRUE(builder.spill(dir.path).has_value());
  ASSERT_TRUE(builder.add({}, colors).has_value());
  auto stream = builder.finish_stream();
  ASSERT_TRUE(stream.has_value());
  StreamEncodeSettings es;
  es.spec = spec;
  es.spill = spill;
  es.spill_dir = dir.path;
  es.codes = source;
  std::vector<Rgb8> seen_exact, seen_decoded;
  es.compare = [&](std::span<const Rgb8> e, std::span<const Rgb8> d) -> Result<void> {
    seen_exact.insert(seen_exact.end(), e.begin(), e.end());
    seen_decoded.insert(seen_decoded.end(), d.begin(), d.end());
    return {};
  };
  auto p = encode_color_stream(std::make_shared<const ColorStream>(std::move(*stream)), es);
  ASSERT_TRUE(p.has_value());
  std::vector<std::uint8_t> bytes;
  ASSERT_TRUE(p->read([&](std::span<const std::uint8_t> b) -> Result<void> {
                 bytes.insert(bytes.end(), b.begin(), b.end());
                 return {};
               }).has_value());
  ASSERT_TRUE(bytes == *expected);
  if (n > 0) ASSERT_TRUE((p->spilled_bytes() > 0) == spill);
  ASSERT_TRUE(seen_exact == colors);
  auto d = open_block_payload(*expected, n, source);
  ASSERT_TRUE(d.has_value());
  ASSERT_TRUE(seen_decoded == decode_all(**d));
}

TEST(BlockCodec, StreamEncodeGivesTheSameBytes) {
  for (const std::size_t n :
       {std::size_t{0}, std::size_t{1}, std::size_t{5000}, std::size_t{40000}})
    for (const char* spec :
         {"block:psnr=38,block=64", "block:psnr=46,block=64", "block:step=5,block=256",
          "block:lossless,block=64", "block", "block:psnr=38,block=64,version=3",
          "block:psnr=38,block=64,version=1"})
      for (const bool morton : {false, true})
        for (const bool spill : {false, true}) {
          SCOPED_TRACE(fmt::format("n={} {} morton={} spill={}", n, spec, morton, spill));
          stream_encode_case(n, spec, morton, spill);
        }
}

TEST(BlockCodec, EmptyAndTinyStreams) {
  for (std::size_t n : {0, 1, 2, 63, 64, 65}) {
    const auto colors = random_stream(n, 1);
    auto p = encode_colors(colors, "block");
    ASSERT_TRUE(p) << p.error().to_string();
    auto d = block_codec().open(*p, n);
    ASSERT_TRUE(d) << d.error().to_string();
    EXPECT_EQ((*d)->size(), n);
    auto fine = encode_colors(colors, "block:step=0.05");  // near-lossless: exact here
    ASSERT_TRUE(fine);
    EXPECT_EQ(decode_all(**block_codec().open(*fine, n)), colors);
    auto lossless = encode_colors(colors, "block:lossless");
    ASSERT_TRUE(lossless);
    EXPECT_EQ(decode_all(**block_codec().open(*lossless, n)), colors);
    for (const char* spec :
         {"block:step=0.05,block=64,version=3", "block:step=0.05,block=64,version=1"}) {
      auto other = encode_colors(colors, spec);
      ASSERT_TRUE(other) << spec;
      EXPECT_EQ(decode_all(**block_codec().open(*other, n)), colors) << spec;
    }
  }
}

TEST(BlockCodec, Options) {
  EXPECT_TRUE(parse_block_options(""));
  EXPECT_TRUE(parse_block_options("psnr=40,block=1024,round=0.3,chroma=1.5,predict=1"));
  auto o = parse_block_options("step=7,keys=morton");
  ASSERT_TRUE(o);
  EXPECT_EQ(o->psnr, 0);
  EXPECT_EQ(o->step, 7);
  EXPECT_EQ(o->keys, BlockKeys::kMorton);
  EXPECT_FALSE(parse_block_options("keys=auto")->keys.has_value());
  EXPECT_TRUE(parse_block_options("lossless")->lossless);
  EXPECT_TRUE(parse_block_options("lossless=1,block=256")->lossless);
  EXPECT_FALSE(parse_block_options("lossless=0")->lossless);
  EXPECT_EQ(parse_block_options("version=3,block=256")->version, 3u);
  EXPECT_EQ(parse_block_options("version=1")->version, 1u);
  EXPECT_EQ(parse_block_options("psnr=40")->version, 4u);  // the default
  for (const char* bad : {"psnr",
                          "psnr=",
                          "psnr=abc",
                          "psnr=5",
                          "step=0",
                          "block=1000",
                          "block=32",
                          "block=131072",
                          "round=0.7",
                          "predict=2",
                          "keys=hilbert",
                          "psnr=40,step=3",
                          "foo=1",
                          "psnr=40,",
                          "chroma=100",
                          "lossless=2",
                          "lossless,psnr=40",
                          "lossless,step=2",
                          "lossless,predict=1",
                          "version=2",
                          "version=5",
                          "version=",
                          "version=04",
                          "lossless,version=3",
                          "lossless,version=4"}) {
    auto r = parse_block_options(bad);
    EXPECT_FALSE(r) << bad;
    if (!r) EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument) << bad;
  }
  EXPECT_FALSE(encode_colors(random_stream(10, 1), "block:keys=morton"));
}

// ---- golden payloads and corrupted input ---------------------------------------------------

std::vector<Rgb8> golden_stream() {
  auto c = smooth_stream(3000, 11);
  const auto f = few_color_stream(1500, 12);
  c.insert(c.end(), f.begin(), f.end());
  return c;
}

// Golden payloads are kept forever: each must decode to its .rgb. The encoder must reproduce
// the current ones byte for byte (regenerated with VOXDAG_REGENERATE_GOLDEN=1, which never
// rewrites the retired ones: psnr40 is the output of the bisection search before the sampled
// regula falsi search of the same payload version).
TEST(BlockCodec, GoldenPayloadsDecode) {
  const bool regen = std::getenv("VOXDAG_REGENERATE_GOLDEN") &&
                     std::string_view(std::getenv("VOXDAG_REGENERATE_GOLDEN")) == "1";
  const auto colors = golden_stream();
  struct Case {
    const char* name;
    const char* spec;
    bool current;  // the encoder of today writes exactly these bytes
  };
  const Case cases[] = {{"v1-psnr40", "block:psnr=40,block=1024,version=1", false},
                        {"v1-psnr40-search2", "block:psnr=40,block=1024,version=1", true},
                        {"v1-step8-predict", "block:step=8,block=256,predict=1,version=1", true},
                        {"v2-lossless", "block:lossless,block=512", true},
                        {"v3-psnr40", "block:psnr=40,block=256,version=3", true},
                        {"v4-psnr40", "block:psnr=40,block=256", true},
                        {"v4-step8-predict", "block:step=8,block=512,predict=1", true}};
  for (const auto& [name, spec, current] : cases) {
    SCOPED_TRACE(name);
    const auto path = test::test_data() / "color" / fmt::format("block-{}.bin", name);
    const auto decoded_path = test::test_data() / "color" / fmt::format("block-{}.rgb", name);
    auto p = encode_colors(colors, spec);
    ASSERT_TRUE(p);
    if (regen && current) {
      ASSERT_TRUE(write_file_atomic(path, *p));
      auto d = block_codec().open(*p, colors.size());
      ASSERT_TRUE(d);
      const auto out = decode_all(**d);
      std::vector<std::uint8_t> raw(out.size() * 3);
      std::memcpy(raw.data(), out.data(), raw.size());
      ASSERT_TRUE(write_file_atomic(decoded_path, raw));
    }
    auto bytes = read_file_bytes(path);
    ASSERT_TRUE(bytes) << bytes.error().to_string() << " (VOXDAG_REGENERATE_GOLDEN=1 creates it)";
    auto expect = read_file_bytes(decoded_path);
    ASSERT_TRUE(expect) << expect.error().to_string();
    if (current)
      EXPECT_EQ(*p, *bytes) << "the encoder's output changed: bump the format version or add a "
                               "golden case (keep the old one as decode-only)";
    auto d = block_codec().open(*bytes, colors.size());
    ASSERT_TRUE(d) << d.error().to_string();
    const auto out = decode_all(**d);
    ASSERT_EQ(out.size() * 3, expect->size());
    EXPECT_EQ(std::memcmp(out.data(), expect->data(), expect->size()), 0);
  }
}

TEST(BlockCodec, EveryByteFlipAndTruncationIsRejected) {
  const auto colors = golden_stream();
  for (const char* spec : {"block:psnr=40,block=512,version=1", "block:lossless,block=512",
                           "block:psnr=40,block=128,version=3", "block:psnr=40,block=128"}) {
    SCOPED_TRACE(spec);
    auto p = encode_colors(colors, spec);
    ASSERT_TRUE(p);
    const std::vector<std::uint8_t> good = *p;
    for (std::size_t i = 0; i < good.size(); ++i) {
      auto bad = good;
      bad[i] ^= std::uint8_t(1u << (i % 8));
      auto r = block_codec().open(bad, colors.size());
      ASSERT_FALSE(r) << "flip at byte " << i << " accepted";
      EXPECT_GE(r.error().offset, 0) << r.error().to_string();
      EXPECT_NE(r.error().message.find("block colors"), std::string::npos);
    }
    for (std::size_t len = 0; len < good.size(); len += 1 + len / 16) {
      const std::vector<std::uint8_t> cut(good.begin(), good.begin() + len);
      auto r = block_codec().open(cut, colors.size());
      ASSERT_FALSE(r) << "truncated to " << len << " accepted";
      EXPECT_GE(r.error().offset, 0);
    }
    auto extra = good;
    extra.push_back(0);
    EXPECT_FALSE(block_codec().open(extra, colors.size()));
    EXPECT_FALSE(block_codec().open(good, colors.size() + 1));
  }
}

TEST(BlockCodec, VersionAndFlagsMustAgree) {
  const auto colors = golden_stream();
  auto lossy = encode_colors(colors, "block:step=8,block=512,version=1");
  auto lossless = encode_colors(colors, "block:lossless,block=512");
  ASSERT_TRUE(lossy && lossless);
  EXPECT_EQ(bytes::load_le<std::uint32_t>(lossy->data() + 4), 1u);  // v1 readers read it
  auto expect_refused = [&](std::vector<std::uint8_t> p, std::size_t at, std::uint8_t v,
                            std::int64_t offset) {
    p[at] = v;
    block_payload_fix_checksums(p);
    auto r = block_codec().open(p, colors.size());
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().offset, offset) << r.error().to_string();
  };
  expect_refused(*lossy, 21, 2, 21);     // lossless flag in a version-1 payload
  expect_refused(*lossless, 21, 3, 21);  // prediction with lossless
  expect_refused(*lossless, 4, 1, 21);   // version 1 with the lossless flag
  expect_refused(*lossy, 4, 5, 4);       // an unknown version
  auto compact = encode_colors(colors, "block:step=8,block=512,version=3");
  ASSERT_TRUE(compact);
  EXPECT_EQ(bytes::load_le<std::uint32_t>(compact->data() + 4), 3u);
  EXPECT_LT(compact->size(), lossy->size());
  EXPECT_EQ(decode_all(**block_codec().open(*compact, colors.size())),
            decode_all(**block_codec().open(*lossy, colors.size())));  // the same colors
  expect_refused(*compact, 21, 2, 21);  // lossless flag in a version-3 payload
  expect_refused(*lossy, 4, 3, 40);     // a version-1 index read as version 3's
  expect_refused(*compact, 4, 1, 40);   // version 3's index word in a version-1 payload
  // Version 4 (the default): the same colors again; its table is longer (kAllContexts: 96
  // bytes more), so a version-3 payload read as version 4 (or back) fails on its table size. Its
  // blocks are smaller than version 3's (here by fewer bytes than the table adds; on a stream of
  // 200,000 colors the whole payload is smaller).
  auto merges = encode_colors(colors, "block:step=8,block=512");
  ASSERT_TRUE(merges);
  EXPECT_EQ(bytes::load_le<std::uint32_t>(merges->data() + 4), 4u);
  EXPECT_LT(merges->size() - block::kMergeContexts, compact->size());
  const auto big = smooth_stream(200000, 5);
  EXPECT_LT(encode_colors(big, "block:step=8,block=512")->size(),
            encode_colors(big, "block:step=8,block=512,version=3")->size());
  EXPECT_EQ(decode_all(**block_codec().open(*merges, colors.size())),
            decode_all(**block_codec().open(*lossy, colors.size())));
  expect_refused(*merges, 21, 2, 21);  // lossless flag in a version-4 payload
  expect_refused(*compact, 4, 4, 36);  // version 3's table in a version-4 payload
  expect_refused(*merges, 4, 3, 36);   // version 4's table in a version-3 payload
  expect_refused(*merges, 4, 1, 40);   // version 4's index word in a version-1 payload
}

// ---- through a scene ------------------------------------------------------------------------

TEST(BlockCodec, SceneBuildSaveOpenQuery) {
  const VoxelSet voxels = demo_voxels(6);
  BuildSettings s;
  s.codec = "block:psnr=35";
  auto contents = build_contents(voxels, s, "demo");
  ASSERT_TRUE(contents) << contents.error().to_string();
  test::TempDir dir;
  const auto path = dir / "demo.vdag";
  ASSERT_TRUE(write_vdag(path, *contents));
  auto scene = Scene::open(path);
  ASSERT_TRUE(scene) << scene.error().to_string();
  EXPECT_EQ(scene->codec(), "block");
  const auto decoded = scene->decoded_colors();
  ASSERT_EQ(decoded.size(), voxels.size());
  double e = 0;
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    const Coord3 p = morton_decode3(voxels.codes[i]);
    const auto c = scene->color(p.x, p.y, p.z);
    ASSERT_TRUE(c);
    ASSERT_EQ(*c, decoded[i]);
    const int dr = int(c->r) - voxels.colors[i].r, dg = int(c->g) - voxels.colors[i].g,
              db = int(c->b) - voxels.colors[i].b;
    e += dr * dr + dg * dg + db * db;
  }
  EXPECT_GE(10 * std::log10(255.0 * 255.0 * 3 * voxels.size() / std::max(e, 1e-9)), 35.0);
}

}  // namespace
}  // namespace voxdag
