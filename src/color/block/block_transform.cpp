// The block codec's merge tree and its orthonormal weighted Haar (RAHT) butterflies.
#include "block_transform.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace voxdag::block {

void build_block_tree_reference(std::span<const std::uint64_t> keys, BlockTree& t) {
  const auto n = static_cast<std::uint32_t>(keys.size());
  t.leaves = n;
  t.merges.clear();
  t.merges.reserve(n > 0 ? n - 1 : 0);
  struct Scratch {
    std::vector<std::uint64_t> key;
    std::vector<std::uint32_t> node, weight;
    std::vector<std::int32_t> merge_of;  // per node: the merge consuming it
  };
  thread_local Scratch s;
  s.key.assign(keys.begin(), keys.end());
  s.node.resize(n);
  s.weight.assign(n, 1);
  for (std::uint32_t i = 0; i < n; ++i) s.node[i] = i;
  s.merge_of.assign(2 * static_cast<std::size_t>(n), -1);
  std::uint16_t level = 0;
  t.inv_sqrt_weight.assign(n, 1.0f);
  std::size_t size = n;
  while (size > 1) {
    // Levels where no two keys are siblings only shift: jump to the first one with a merge (the
    // adjacent pair whose highest differing bit is lowest).
    std::uint64_t closest = ~std::uint64_t{0};
    for (std::size_t i = 0; i + 1 < size; ++i) closest = std::min(closest, s.key[i] ^ s.key[i + 1]);
    const int skip = closest == 0 ? 0 : 63 - __builtin_clzll(closest);
    if (skip > 0) {
      for (std::size_t i = 0; i < size; ++i) s.key[i] >>= skip;
      level = static_cast<std::uint16_t>(level + skip);
    }
    ++level;
    const std::size_t merges_before = t.merges.size();
    std::size_t w = 0;
    for (std::size_t i = 0; i < size;) {
      if (i + 1 < size && (s.key[i] >> 1) == (s.key[i + 1] >> 1)) {
        const double wa = s.weight[i], wb = s.weight[i + 1];
        Merge m;
        m.a = s.node[i];
        m.b = s.node[i + 1];
        m.level = level;
        m.ca = static_cast<float>(std::sqrt(wa / (wa + wb)));
        m.cb = static_cast<float>(std::sqrt(wb / (wa + wb)));
        m.f = static_cast<float>(std::sqrt(wa * wb / (wa + wb)));
        t.inv_sqrt_weight.push_back(static_cast<float>(1.0 / std::sqrt(wa + wb)));
        const auto index = static_cast<std::uint32_t>(t.merges.size());
        s.merge_of[m.a] = static_cast<std::int32_t>(index);
        s.merge_of[m.b] = static_cast<std::int32_t>(index);
        t.merges.push_back(m);
        s.key[w] = s.key[i] >> 1;
        s.node[w] = n + index;
        s.weight[w] = s.weight[i] + s.weight[i + 1];
        i += 2;
      } else {
        s.key[w] = s.key[i] >> 1;
        s.node[w] = s.node[i];
        s.weight[w] = s.weight[i];
        i += 1;
      }
      ++w;
    }
    size = w;
    for (std::size_t j = 0; j < w; ++j) {
      if (s.node[j] < n + merges_before) continue;
      Merge& m = t.merges[s.node[j] - n];
      m.left = j > 0 ? s.node[j - 1] : kNone;
      m.right = j + 1 < w ? s.node[j + 1] : kNone;
    }
  }
  t.root = n == 0 ? 0 : s.node[0];
  for (std::size_t m = 0; m < t.merges.size(); ++m) t.merges[m].parent = s.merge_of[n + m];
}

namespace {

// The butterfly weights of a merge of nodes of wa and wb voxels, as the reference computes them
// (in double, rounded to float once), from a table for the small weights of most merges.
struct Butterfly {
  float ca, cb;
};
constexpr std::uint32_t kSmallWeight = 32;

inline Butterfly butterfly_exact(std::uint32_t wa, std::uint32_t wb) {
  const double a = wa, b = wb;
  return {static_cast<float>(std::sqrt(a / (a + b))), static_cast<float>(std::sqrt(b / (a + b)))};
}

const std::array<Butterfly, kSmallWeight * kSmallWeight>& small_butterflies() {
  static const auto table = [] {
    std::array<Butterfly, kSmallWeight * kSmallWeight> t{};
    for (std::uint32_t a = 1; a <= kSmallWeight; ++a)
      for (std::uint32_t b = 1; b <= kSmallWeight; ++b)
        t[(a - 1) * kSmallWeight + (b - 1)] = butterfly_exact(a, b);
    return t;
  }();
  return table;
}

}  // namespace

void build_block_tree(std::span<const std::uint64_t> keys, BlockTree& t, bool neighbors) {
  if (neighbors) {
    build_block_tree_reference(keys, t);
    return;
  }
  const auto n = static_cast<std::uint32_t>(keys.size());
  t.leaves = n;
  t.root = 0;
  t.merges.resize(n > 0 ? n - 1 : 0);
  t.inv_sqrt_weight.clear();
  if (n < 2) return;
  // The merge tree is the binary radix tree of the sorted keys: one merge per adjacent pair i
  // (split i between keys i and i+1) at level h_i + 1, h_i the highest bit where they differ;
  // its children are the splits of the largest h on either side up to the nearest larger one
  // (a Cartesian tree by h, built with a stack), and merges run in (level, key) order.
  thread_local std::vector<std::uint32_t> scratch;
  const std::uint32_t splits = n - 1;
  constexpr std::uint32_t kLeaf = 0xFFFFFFFFu;
  scratch.resize(8 * static_cast<std::size_t>(splits));
  // Raw pointers: the loops below would otherwise reload the thread-local vectors every step.
  std::uint32_t* h = scratch.data();
  std::uint32_t* left = h + splits;  // per split: its children's node indices
  std::uint32_t* right = left + splits;
  std::uint32_t* parent = right + splits;
  std::uint32_t* rank = parent + splits;
  std::uint32_t* order = rank + splits;
  std::uint32_t* weight = order + splits;
  std::uint32_t* stack = weight + splits;
  std::size_t top = 0;  // stack size
  std::array<std::uint32_t, 65> bucket{};
  for (std::uint32_t i = 0; i < splits; ++i) {
    const std::uint32_t hi =
        static_cast<std::uint32_t>(63 - __builtin_clzll(keys[i] ^ keys[i + 1]));
    h[i] = hi;
    ++bucket[hi + 1];
    right[i] = kLeaf;
    parent[i] = kLeaf;
    std::uint32_t last = kLeaf;
    while (top > 0 && h[stack[top - 1]] < hi) last = stack[--top];
    left[i] = last;
    if (last != kLeaf) parent[last] = i;
    if (top > 0) {
      right[stack[top - 1]] = i;
      parent[i] = stack[top - 1];
    }
    stack[top++] = i;
  }
  const std::uint32_t root_split = stack[0];
  for (std::size_t b = 1; b < bucket.size(); ++b) bucket[b] += bucket[b - 1];
  for (std::uint32_t i = 0; i < splits; ++i) {
    const std::uint32_t m = bucket[h[i]]++;
    rank[i] = m;
    order[m] = i;
  }
  const auto& small = small_butterflies();
  Merge* merges = t.merges.data();
  for (std::uint32_t m = 0; m < splits; ++m) {
    const std::uint32_t i = order[m];
    const std::uint32_t l = left[i], r = right[i];
    const std::uint32_t wa = l == kLeaf ? 1 : weight[l], wb = r == kLeaf ? 1 : weight[r];
    weight[i] = wa + wb;
    Merge& g = merges[m];
    g.a = l == kLeaf ? i : n + rank[l];
    g.b = r == kLeaf ? i + 1 : n + rank[r];
    g.parent = parent[i] == kLeaf ? -1 : static_cast<std::int32_t>(rank[parent[i]]);
    g.level = static_cast<std::uint16_t>(h[i] + 1);
    const Butterfly bf = wa <= kSmallWeight && wb <= kSmallWeight
                             ? small[(wa - 1) * kSmallWeight + (wb - 1)]
                             : butterfly_exact(wa, wb);
    g.ca = bf.ca;
    g.cb = bf.cb;
    g.left = g.right = kNone;
    g.f = 0;
  }
  t.root = n + rank[root_split];
}

void build_split_tree(std::span<const std::uint64_t> keys, SplitTree& t) {
  const auto n = static_cast<std::uint32_t>(keys.size());
  t.leaves = n;
  t.root = 0;
  const std::uint32_t splits = n > 0 ? n - 1 : 0;
  t.splits.resize(splits);
  t.order.resize(splits);
  if (n < 2) return;
  // build_block_tree's Cartesian tree by h (the pairs' highest differing bits), but each split's
  // record is written once, when the stack pops it: by then its children are known (left: the
  // last split it popped, right: the last split pushed onto it), its parent is the split below
  // it if that one pops too, else the popping split, and its voxels are the leaves between its
  // nearest larger splits: (below, x] on the left, (x, popper] on the right. Equal h never meet
  // inside one subtree (two pairs differing first at the same bit have a larger split between).
  // A stack entry holds its split's h and children, so the loop touches only the stack's top;
  // a sentinel at the bottom (x = -1, h = 65, above any h and any popper's) ends every pop loop.
  struct Entry {
    std::uint32_t x, h, left, right;
  };
  thread_local std::vector<std::uint32_t> hs;
  thread_local std::vector<Entry> stack_scratch;
  hs.resize(splits);
  stack_scratch.resize(static_cast<std::size_t>(splits) + 1);
  constexpr std::uint32_t kLeaf = 0xFFFFFFFFu;
  std::uint32_t* h = hs.data();
  Entry* stack = stack_scratch.data();
  Split* rec = t.splits.data();
  const auto& small = small_butterflies();
  std::array<std::uint32_t, 65> bucket{};
  stack[0] = {kLeaf, 65, 0, 0};
  std::size_t top = 1;
  std::uint32_t last = kLeaf;
  // Pops the stack's top split x (into `last`), whose subtree ends at leaf `last_leaf`, the
  // popper having highest differing bit `popper_h` (64: the end) and index `popper`. Forced
  // inline: gcc 12 called it otherwise, at twice the cost.
  auto pop = [&](std::uint32_t last_leaf, std::uint32_t popper_h, std::uint32_t popper)
      __attribute__((always_inline)) {
    const Entry e = stack[--top];
    const Entry& below = stack[top - 1];
    const std::uint32_t wa = e.x - below.x, wb = last_leaf - e.x;  // sentinel: x + 1
    Split& r = rec[e.x];
    r.a = e.left;
    r.b = e.right;
    r.parent = below.h < popper_h ? below.x : popper;
    r.level = e.h + 1;
    const Butterfly bf = wa <= kSmallWeight && wb <= kSmallWeight
                             ? small[(wa - 1) * kSmallWeight + (wb - 1)]
                             : butterfly_exact(wa, wb);
    r.ca = bf.ca;
    r.cb = bf.cb;
    last = e.x;
  };
  for (std::uint32_t i = 0; i < splits; ++i) {
    const auto hi = static_cast<std::uint32_t>(63 - __builtin_clzll(keys[i] ^ keys[i + 1]));
    h[i] = hi;
    ++bucket[hi + 1];
    last = kLeaf;
    while (stack[top - 1].h < hi) pop(i, hi, i);
    stack[top - 1].right = n + i;  // the sentinel's too: never read
    // Right child: leaf i + 1 until a split is pushed onto split i.
    stack[top++] = {i, hi, last == kLeaf ? i : n + last, i + 1};
  }
  const std::uint32_t root = stack[1].x;
  while (top > 1) pop(splits, 64, kNone);
  t.root = n + root;
  for (std::size_t b = 1; b < bucket.size(); ++b) bucket[b] += bucket[b - 1];
  std::uint32_t* order = t.order.data();
  for (std::uint32_t i = 0; i < splits; ++i) order[bucket[h[i]]++] = i;
}

SplitTree position_split_tree(std::uint32_t n) {
  std::vector<std::uint64_t> keys(n);
  for (std::uint32_t i = 0; i < n; ++i) keys[i] = i;
  SplitTree t;
  build_split_tree(keys, t);
  return t;
}

BlockTree block_tree(std::span<const std::uint64_t> keys) {
  BlockTree t;
  build_block_tree_reference(keys, t);
  return t;
}

BlockTree position_tree(std::uint32_t n) {
  std::vector<std::uint64_t> keys(n);
  for (std::uint32_t i = 0; i < n; ++i) keys[i] = i;
  return block_tree(keys);
}

void forward(const BlockTree& tree, std::span<const Vec3f> leaves, Vec3f& dc,
             std::span<Vec3f> coefs, std::vector<Vec3f>& work) {
  const std::size_t n = tree.leaves;
  work.resize(n + tree.merges.size());
  for (std::size_t i = 0; i < n; ++i) work[i] = leaves[i];
  for (std::size_t m = 0; m < tree.merges.size(); ++m) {
    const Merge& g = tree.merges[m];
    const Vec3f a = work[g.a], b = work[g.b];
    Vec3f lo, hi;
    for (int c = 0; c < 3; ++c) {
      lo[c] = g.ca * a[c] + g.cb * b[c];
      hi[c] = g.ca * b[c] - g.cb * a[c];
    }
    work[n + m] = lo;
    coefs[m] = hi;
  }
  dc = work[tree.root];
}

void inverse(const BlockTree& tree, const Vec3f& dc, std::span<const Vec3f> coefs,
             std::span<Vec3f> leaves, std::vector<Vec3f>& work) {
  const std::size_t n = tree.leaves;
  work.resize(n + tree.merges.size());
  work[tree.root] = dc;
  for (std::size_t m = tree.merges.size(); m-- > 0;) {
    const Merge& g = tree.merges[m];
    unmerge(g, work[n + m], coefs[m], work.data());
  }
  for (std::size_t i = 0; i < n; ++i) leaves[i] = work[i];
}

Vec3f predict_high(const BlockTree& tree, std::size_t m, std::span<const Vec3f> lows) {
  const Merge& g = tree.merges[m];
  const std::size_t self = tree.leaves + m;
  Vec3f h{0, 0, 0};
  const float* isw = tree.inv_sqrt_weight.data();
  if (g.left != kNone && g.right != kNone) {
    const float s = 0.25f * g.f;
    for (int c = 0; c < 3; ++c)
      h[c] = s * (lows[g.right][c] * isw[g.right] - lows[g.left][c] * isw[g.left]);
  } else if (g.left != kNone) {
    const float s = 0.5f * g.f;
    for (int c = 0; c < 3; ++c)
      h[c] = s * (lows[self][c] * isw[self] - lows[g.left][c] * isw[g.left]);
  } else if (g.right != kNone) {
    const float s = 0.5f * g.f;
    for (int c = 0; c < 3; ++c)
      h[c] = s * (lows[g.right][c] * isw[g.right] - lows[self][c] * isw[self]);
  }
  return h;
}

namespace {

inline std::int32_t quantize_value(float v, float step, float rounding) {
  const float a = std::fabs(v) / step + rounding;
  const auto q = static_cast<std::int32_t>(a < 4.0e6f ? a : 4.0e6f);
  return v < 0 ? -q : q;
}

// The children of merge m from its reconstructed output and high-pass value.
inline void split(const BlockTree& tree, const Merge& g, std::size_t m, const Vec3f& hi,
                  std::span<Vec3f> work) {
  unmerge(g, work[tree.leaves + m], hi, work.data());
}

}  // namespace

void quantize(const BlockTree& tree, std::span<const Vec3f> exact, const Quantizer& quant,
              std::array<std::int32_t, 3>& qdc, std::span<std::array<std::int32_t, 3>> qcoefs,
              std::span<Vec3f> recon, std::vector<Vec3f>& work) {
  const std::size_t n = tree.leaves;
  work.resize(n + tree.merges.size());
  Vec3f dc;
  for (int c = 0; c < 3; ++c) {
    const float d = std::clamp(exact[tree.root][c] / quant.step[c], -4.0e6f, 4.0e6f);
    qdc[c] = static_cast<std::int32_t>(std::lround(d));
    dc[c] = static_cast<float>(qdc[c]) * quant.step[c];
  }
  work[tree.root] = dc;
  for (std::size_t m = tree.merges.size(); m-- > 0;) {
    const Merge& g = tree.merges[m];
    const Vec3f a = exact[g.a], b = exact[g.b];
    const Vec3f pred = quant.predict ? predict_high(tree, m, work) : Vec3f{0, 0, 0};
    Vec3f hi;
    for (int c = 0; c < 3; ++c) {
      const float h = g.ca * b[c] - g.cb * a[c];
      qcoefs[m][c] = quantize_value(h - pred[c], quant.step[c], quant.rounding);
      hi[c] = pred[c] + static_cast<float>(qcoefs[m][c]) * quant.step[c];
    }
    split(tree, g, m, hi, work);
  }
  for (std::size_t i = 0; i < n; ++i) recon[i] = work[i];
}

void reconstruct(const BlockTree& tree, const std::array<std::int32_t, 3>& qdc,
                 std::span<const std::array<std::int32_t, 3>> qcoefs, const Quantizer& quant,
                 std::span<Vec3f> leaves, std::vector<Vec3f>& work) {
  const std::size_t n = tree.leaves;
  work.resize(n + tree.merges.size());
  Vec3f dc;
  for (int c = 0; c < 3; ++c) dc[c] = static_cast<float>(qdc[c]) * quant.step[c];
  work[tree.root] = dc;
  for (std::size_t m = tree.merges.size(); m-- > 0;) {
    const Merge& g = tree.merges[m];
    const Vec3f pred = quant.predict ? predict_high(tree, m, work) : Vec3f{0, 0, 0};
    Vec3f hi;
    for (int c = 0; c < 3; ++c) hi[c] = pred[c] + static_cast<float>(qcoefs[m][c]) * quant.step[c];
    split(tree, g, m, hi, work);
  }
  for (std::size_t i = 0; i < n; ++i) leaves[i] = work[i];
}

}  // namespace voxdag::block
