// voxdag/dag_view.hpp — read-only views of a Dag's node arrays, and the queries built on them.
//
// A DagView is what traversals need from a DAG (DESIGN.md practice 9): no virtual calls, every
// member inline and O(1) except where said, so a template over a view compiles to the same loop
// as hand-written word reads. The word layout itself lives in node_layout.hpp; the views only
// call it. CountsView and PrefixView implement the concept over the two index variants of a Dag;
// visit_view() picks the right one for a Dag at run time, once per call, so the variant costs no
// branch inside a loop.
//
// Node handles are small structs (`V::Node`), not raw integers, so that a future variant can
// carry more per child (e.g. a mirror/transform bit of a symmetry-aware DAG) without changing the
// callers: they only pass handles back to the view. For the views here a Node is one 32-bit
// index (NodeRef): the word offset of an inner node, or the brick index for nodes of level
// levels()-2 (and for the root when levels() == 2). `depth` is a node's level (0 = root).
//
// Thread safety: views are immutable and hold pointers into the Dag, which must outlive them.
#pragma once

#include <bit>
#include <concepts>
#include <cstdint>
#include <optional>
#include <utility>

#include "voxdag/dag.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/node_layout.hpp"

namespace voxdag {

// Handle of a node inside CountsView / PrefixView: a word offset (inner node) or brick index.
struct NodeRef {
  std::uint32_t index = 0;
  friend constexpr bool operator==(NodeRef, NodeRef) = default;
};

template <class V>
concept DagView = requires(const V& v, typename V::Node node, std::uint32_t depth,
                           std::uint32_t rank, std::uint32_t mask, std::uint32_t c) {
  typename V::Node;
  { v.levels() } -> std::same_as<std::uint32_t>;          // L: grid 2^L per axis
  { v.empty() } -> std::same_as<bool>;                    // no voxels at all
  { v.mips() } -> std::same_as<bool>;                     // color slots at every level
  { v.root() } -> std::same_as<typename V::Node>;         // the root node
  { v.child_mask(node) } -> std::same_as<std::uint32_t>;  // 8-bit mask of an inner node
  // The child with the given rank among the existing children (rank < popcount(mask)).
  { v.child(node, rank) } -> std::same_as<typename V::Node>;
  // The child of index c (bit c of mask set), where mask == child_mask(node): the same node as
  // child(node, node_layout::child_rank(mask, c)). Walks that know c call this one, so a view
  // whose stored order differs from the instance's (a mirrored PackedView node) maps c directly
  // instead of turning a rank back into an index; the mask is passed so a view need not read it
  // again.
  { v.child_at(node, mask, c) } -> std::same_as<typename V::Node>;
  // Sum of the color slots of the existing children before the one with this rank.
  { v.slots_before(node, depth, rank) } -> std::same_as<std::uint64_t>;
  { v.brick(node) } -> std::same_as<std::uint64_t>;  // 64-bit mask of a brick
};

namespace view_detail {

// What both views share: the arrays, the grid and the members that do not depend on the index
// variant. Not a DagView by itself (no child / slots_before).
class WordsView {
 public:
  using Node = NodeRef;
  explicit WordsView(const Dag& d)
      : words_(d.words().data()),
        bricks_(d.bricks().data()),
        levels_(d.levels()),
        mips_(d.mips()),
        empty_(d.empty()) {}
  std::uint32_t levels() const { return levels_; }
  bool empty() const { return empty_; }
  bool mips() const { return mips_; }
  Node root() const { return {0}; }
  std::uint32_t child_mask(Node n) const { return node_layout::mask(words_[n.index]); }
  std::uint64_t brick(Node n) const { return bricks_[n.index]; }

 protected:
  const std::uint32_t* words_;
  const std::uint64_t* bricks_;
  std::uint32_t levels_;
  bool mips_, empty_;
};

}  // namespace view_detail

// DagView over a Dag built with IndexVariant::kCounts: slots_before loops over the preceding
// siblings' counts (O(rank)). O(1) construction, no allocation.
class CountsView : public view_detail::WordsView {
 public:
  explicit CountsView(const Dag& d) : WordsView(d), big_(d.big_counts().data()) {}
  Node child(Node n, std::uint32_t rank) const { return {words_[first(n) + rank]}; }
  Node child_at(Node n, std::uint32_t mask, std::uint32_t c) const {
    return child(n, node_layout::child_rank(mask, c));
  }
  std::uint64_t slots_before(Node n, std::uint32_t depth, std::uint32_t rank) const {
    const std::uint32_t* p = words_ + first(n);
    std::uint64_t sum = 0;
    if (depth + 3 == levels_) {
      for (std::uint32_t j = 0; j < rank; ++j) sum += brick_slot_count(bricks_[p[j]], mips_);
    } else {
      for (std::uint32_t j = 0; j < rank; ++j) sum += slots(p[j]);
    }
    return sum;
  }

 private:
  std::uint32_t first(Node n) const {
    return n.index + node_layout::counts_first_child(words_[n.index]);
  }
  // v of the inner node at word offset w.
  std::uint64_t slots(std::uint32_t w) const {
    const std::uint32_t count = node_layout::count_field(words_[w]);
    return count == kCountEscape ? big_[words_[w + node_layout::kEscapeWord]] : count;
  }
  const std::uint64_t* big_;
};

// DagView over a Dag built with IndexVariant::kPrefix: slots_before reads the stored prefix
// (O(1)). O(1) construction, no allocation.
class PrefixView : public view_detail::WordsView {
 public:
  explicit PrefixView(const Dag& d) : WordsView(d) {}
  Node child(Node n, std::uint32_t rank) const { return {*entry(n, rank)}; }
  Node child_at(Node n, std::uint32_t mask, std::uint32_t c) const {
    return child(n, node_layout::child_rank(mask, c));
  }
  std::uint64_t slots_before(Node n, std::uint32_t, std::uint32_t rank) const {
    return node_layout::prefix_value(words_[n.index], entry(n, rank));
  }

 private:
  const std::uint32_t* entry(Node n, std::uint32_t rank) const {
    return words_ + n.index + node_layout::prefix_entry(words_[n.index], rank);
  }
};

static_assert(DagView<CountsView> && DagView<PrefixView>);

// Calls fn(view) with the view matching dag's index variant and returns its result (both calls
// must return the same type). O(1) besides fn.
template <class F>
decltype(auto) visit_view(const Dag& dag, F&& fn) {
  if (dag.index_variant() == IndexVariant::kPrefix) return std::forward<F>(fn)(PrefixView(dag));
  return std::forward<F>(fn)(CountsView(dag));
}

// Color slot of the node at `level` (0 = root ... levels() = voxel) whose cell, in units of that
// level's cell size, is (x, y, z); see Dag::node_index. Cost O(L) node visits (counts variant:
// plus the preceding siblings), no allocation.
template <DagView V>
std::optional<std::uint64_t> node_index(const V& v, std::uint32_t level, std::uint32_t x,
                                        std::uint32_t y, std::uint32_t z) {
  const std::uint32_t L = v.levels();
  if (v.empty() || level > L) return std::nullopt;
  if (level < L && !v.mips()) return std::nullopt;
  const std::uint32_t cells = 1u << level;
  if (x >= cells || y >= cells || z >= cells) return std::nullopt;
  // Work in voxel coordinates: the target cell's first voxel.
  const std::uint32_t up = L - level;
  x <<= up;
  y <<= up;
  z <<= up;
  const std::uint64_t mip = v.mips() ? 1 : 0;
  std::uint64_t idx = 0;
  typename V::Node node = v.root();
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    if (d == level) return idx;
    const std::uint32_t mask = v.child_mask(node);
    const std::uint32_t shift = L - 1 - d;
    const std::uint32_t c = ((x >> shift) & 1) | ((y >> shift) & 1) << 1 | ((z >> shift) & 1) << 2;
    if (!((mask >> c) & 1)) return std::nullopt;
    idx += mip + v.slots_before(node, d, node_layout::child_rank(mask, c));
    node = v.child_at(node, mask, c);
  }
  // Brick level L-2.
  if (level == L - 2) return idx;
  const std::uint64_t mask = v.brick(node);
  const auto local = static_cast<std::uint32_t>(morton_encode3(x & 3, y & 3, z & 3));
  const std::uint32_t sub = local >> 3;
  const std::uint32_t sub_mask = (mask >> (8 * sub)) & 0xff;
  if (sub_mask == 0) return std::nullopt;
  if (!v.mips()) {
    if (!((mask >> local) & 1)) return std::nullopt;
    return idx + static_cast<std::uint64_t>(std::popcount(mask & ((1ull << local) - 1)));
  }
  idx += 1;  // the brick's own slot
  for (std::uint32_t s = 0; s < sub; ++s) {
    const std::uint32_t b = (mask >> (8 * s)) & 0xff;
    if (b) idx += 1 + static_cast<std::uint64_t>(std::popcount(b));
  }
  if (level == L - 1) return idx;
  if (!((mask >> local) & 1)) return std::nullopt;
  return idx + 1 + static_cast<std::uint64_t>(std::popcount(sub_mask & ((1u << (local & 7)) - 1)));
}

// Color slot of the voxel at (x, y, z), or nullopt when that cell is empty or outside the grid.
// Same cost as node_index.
template <DagView V>
std::optional<std::uint64_t> voxel_index(const V& v, std::uint32_t x, std::uint32_t y,
                                         std::uint32_t z) {
  return node_index(v, v.levels(), x, y, z);
}

// Calls fn(morton code, color slot) for the voxels whose slot is >= `first`, in increasing Morton
// order, until fn returns false. The walk first descends to the child holding `first` at each
// level (slots_before), so the subgraphs before it cost nothing: O(L · 8 · rank cost + voxels
// visited + nodes entered); no allocation (a fixed stack of L frames).
template <DagView V, class F>
void for_each_voxel_from(const V& v, std::uint64_t first, F&& fn) {
  if (v.empty()) return;
  const std::uint32_t L = v.levels();
  std::uint64_t slot = 0;
  const std::uint64_t mip = v.mips() ? 1 : 0;
  bool go = true;
  auto visit_brick = [&](std::uint64_t mask, std::uint64_t prefix) {
    slot += mip;
    for (std::uint32_t s = 0; s < 8 && go; ++s) {
      std::uint32_t b = (mask >> (8 * s)) & 0xff;
      if (!b) continue;
      slot += mip;
      while (b && go) {
        const auto bit = static_cast<std::uint32_t>(std::countr_zero(b));
        b &= b - 1;
        if (slot >= first) go = fn(prefix << 6 | s << 3 | bit, slot);
        ++slot;
      }
    }
  };
  if (L == 2) {
    visit_brick(v.brick(v.root()), 0);
    return;
  }
  struct Frame {
    typename V::Node node;
    std::uint32_t depth;
    std::uint64_t prefix;     // Morton code of the node's cell at its level
    std::uint32_t remaining;  // mask bits not yet visited
  };
  Frame stack[kMaxLevels];
  int top = 0;
  stack[0] = {v.root(), 0, 0, v.child_mask(v.root())};
  slot += mip;
  // Descent to `first`: at each node, the last child starting at or before it; the frame keeps
  // the children after that one for the walk below.
  while (first > slot) {
    Frame& f = stack[top];
    const std::uint32_t k = static_cast<std::uint32_t>(std::popcount(f.remaining));
    std::uint32_t rank = 0;
    std::uint64_t before = 0;
    for (std::uint32_t j = 1; j < k; ++j) {
      const std::uint64_t b = v.slots_before(f.node, f.depth, j);
      if (slot + b > first) break;
      rank = j;
      before = b;
    }
    std::uint32_t rest = f.remaining;
    for (std::uint32_t j = 0; j < rank; ++j) rest &= rest - 1;
    const auto c = static_cast<std::uint32_t>(std::countr_zero(rest));
    f.remaining = rest & (rest - 1);
    slot += before;
    const typename V::Node child = v.child(f.node, rank);
    const std::uint64_t prefix = f.prefix << 3 | c;
    if (f.depth + 3 == L) {
      visit_brick(v.brick(child), prefix);
      break;
    }
    stack[++top] = {child, f.depth + 1, prefix, v.child_mask(child)};
    slot += mip;
  }
  while (top >= 0 && go) {
    Frame& f = stack[top];
    if (f.remaining == 0) {
      --top;
      continue;
    }
    const auto c = static_cast<std::uint32_t>(std::countr_zero(f.remaining));
    f.remaining &= f.remaining - 1;
    const typename V::Node child = v.child_at(f.node, v.child_mask(f.node), c);
    const std::uint64_t prefix = f.prefix << 3 | c;
    if (f.depth + 3 == L) {
      visit_brick(v.brick(child), prefix);
    } else {
      stack[++top] = {child, f.depth + 1, prefix, v.child_mask(child)};
      slot += mip;
    }
  }
}

// Calls fn(morton code, color slot) for every voxel in increasing Morton order. Cost O(voxels +
// nodes of the tree); no allocation (a fixed stack of L frames).
template <DagView V, class F>
void for_each_voxel(const V& v, F&& fn) {
  for_each_voxel_from(v, 0, [&](std::uint64_t code, std::uint64_t slot) {
    fn(code, slot);
    return true;
  });
}

}  // namespace voxdag
