// block_transform.hpp (private) — the block codec's hierarchical transform (RAHT-style lifting).
//
// A block's colors sit at increasing keys (the block codec uses their positions 0..n-1 in the
// stream; the geometry experiment uses their 3D Morton codes). The tree merges, level by level,
// the two nodes whose keys agree above the lowest bit (siblings), then drops that bit; a node
// without a sibling moves up unchanged. Each merge of nodes a, b with weights (voxel counts)
// wa, wb is the orthonormal butterfly of RAHT:
//     low  =  ca·a + cb·b,   high = −cb·a + ca·b,   ca = √(wa/(wa+wb)), cb = √(wb/(wa+wb))
// so the transform is orthonormal (a coefficient's error is the same squared error in the
// colors) and the low-pass value of a node is √weight × its mean color. The root's low-pass
// value is the block's DC. Pure functions; no shared state; thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace voxdag::block {

// One merge of two nodes into a new node. Nodes 0..n-1 are the leaves (colors), node n+m is the
// output of merge m. `parent` is the merge that later consumes this merge's output, or -1 when
// the output is the root. `level` counts the merges' key shifts (1 = siblings of leaves).
struct Merge {
  std::uint32_t a = 0, b = 0;
  std::int32_t parent = -1;
  std::uint16_t level = 0;
  float ca = 0, cb = 0;
  // The output's neighbors in key order at its level (kNone at the ends), for the prediction of
  // the high-pass value from the neighbors' means, and f = √(wa·wb/(wa+wb)).
  std::uint32_t left = 0, right = 0;
  float f = 0;
};
inline constexpr std::uint32_t kNone = 0xFFFFFFFFu;

// The merge tree of one block: merges in forward (fine to coarse) order and the root node.
struct BlockTree {
  std::uint32_t leaves = 0;
  std::uint32_t root = 0;  // node index of the root (0 for one leaf)
  std::vector<Merge> merges;
  std::vector<float> inv_sqrt_weight;  // per node: 1 / √(voxels below it)
};

// The tree of the keys (strictly increasing; keys.size() >= 1), neighbors and weights included
// (build_block_tree_reference). Allocates the tree.
BlockTree block_tree(std::span<const std::uint64_t> keys);
// The tree of the keys into `tree`, reusing its capacity (no allocation once warm; per-thread
// scratch): the binary radix tree of the keys (a Cartesian tree of the adjacent pairs' highest
// differing bits, built with a stack) with merges counting-sorted by level, O(n) whatever the
// keys. Without `neighbors` the merges' left / right / f and inv_sqrt_weight (used only by the
// prediction) are left empty (kNone, 0); with it the reference builder runs. Bit-identical to
// build_block_tree_reference otherwise (the tests hold it to that).
void build_block_tree(std::span<const std::uint64_t> keys, BlockTree& tree, bool neighbors);
// The slow, obviously-correct builder (the tests' oracle): merges level by level the adjacent
// siblings, jumping over levels without merges. O(n · levels with merges).
void build_block_tree_reference(std::span<const std::uint64_t> keys, BlockTree& tree);
// The tree of positions 0..n-1 (n >= 1): the same as block_tree of those keys.
BlockTree position_tree(std::uint32_t n);

// The merge tree in the fused decoder's form (decode_values): one record per split, i.e. per
// adjacent key pair (i, i+1), indexed by i, and the merge order as a list of splits. Nodes are
// the leaves 0..n-1 and split x's output n + x (not n + its merge rank, as in BlockTree): the
// records are final when the builder's stack pops them, so no pass renumbers them.
struct Split {
  std::uint32_t a = 0, b = 0;    // the merged nodes (left, right)
  std::uint32_t parent = kNone;  // the split whose merge consumes this one's output; kNone: root
  std::uint32_t level = 0;       // as Merge::level (1 + the pair's highest differing key bit)
  float ca = 0, cb = 0;          // the butterfly, bit-identical to BlockTree's
};
struct SplitTree {
  std::uint32_t leaves = 0;
  std::uint32_t root = 0;            // node index of the root (0 for one leaf)
  std::vector<Split> splits;         // by split index: leaves - 1 of them
  std::vector<std::uint32_t> order;  // order[m] = the split of BlockTree's merge m
};

// The split tree of the keys (strictly increasing; keys.size() >= 1) into `tree`, reusing its
// capacity (no allocation once warm): one stack pass over the adjacent pairs (a Cartesian tree
// of their highest differing bits, each split's weights from its nearest larger splits on either
// side) and a counting sort by level. The same tree as build_block_tree's, renumbered (the tests
// hold it to that, bit-identical butterflies included). O(n); thread-safe (per-thread scratch).
void build_split_tree(std::span<const std::uint64_t> keys, SplitTree& tree);
// The split tree of positions 0..n-1 (n >= 1). Allocates.
SplitTree position_split_tree(std::uint32_t n);

// The merge trees of position-keyed blocks of a stream of `count` colors cut into blocks of
// `block`: one for the full blocks, one for the last (the same tree when it is full). Allocates
// both trees at construction; read-only afterwards (thread-safe to share).
struct PositionTrees {
  BlockTree full, last;
  SplitTree full_split, last_split;  // the same trees in the fused decoder's form
  PositionTrees(std::uint64_t count, std::uint32_t block) {
    if (count == 0) return;
    const auto first = static_cast<std::uint32_t>(count < block ? count : block);
    full = position_tree(first);
    full_split = position_split_tree(first);
    const auto rest = static_cast<std::uint32_t>(count % block);
    last = rest == 0 ? full : position_tree(rest);
    last_split = rest == 0 ? full_split : position_split_tree(rest);
  }
  // The tree of block b of `blocks`.
  const BlockTree& of(std::uint64_t b, std::uint64_t blocks) const {
    return b + 1 == blocks ? last : full;
  }
  const SplitTree& split_of(std::uint64_t b, std::uint64_t blocks) const {
    return b + 1 == blocks ? last_split : full_split;
  }
};

// Three channels per value (Y, Co, Cg).
using Vec3f = std::array<float, 3>;

// The inverse butterfly of merge g: its children's values from its low-pass value `lo` and
// high-pass value `hi`, written to nodes[g.a] and nodes[g.b]. Inline: every decoder's inner loop.
inline void unmerge(const Merge& g, const Vec3f& lo, const Vec3f& hi, Vec3f* nodes) {
  Vec3f a, b;
  for (int c = 0; c < 3; ++c) {
    a[c] = g.ca * lo[c] - g.cb * hi[c];
    b[c] = g.cb * lo[c] + g.ca * hi[c];
  }
  nodes[g.a] = a;
  nodes[g.b] = b;
}

// Forward transform: leaf values (tree.leaves of them) -> dc and one coefficient per merge
// (coefs.size() == tree.merges.size()). `work` is scratch of leaves + merges values (resized).
void forward(const BlockTree& tree, std::span<const Vec3f> leaves, Vec3f& dc,
             std::span<Vec3f> coefs, std::vector<Vec3f>& work);
// Inverse transform: dc and coefficients -> leaf values (leaves.size() == tree.leaves).
void inverse(const BlockTree& tree, const Vec3f& dc, std::span<const Vec3f> coefs,
             std::span<Vec3f> leaves, std::vector<Vec3f>& work);

// Quantization steps per channel and the encoder's rounding offset (0.5: nearest; smaller values
// widen the dead zone around 0).
struct Quantizer {
  std::array<float, 3> step{1, 1, 1};
  float rounding = 0.5f;
  bool predict = true;  // predict each high-pass value from the neighbors' means
};

// The high-pass value the decoder predicts for merge m from the reconstructed low-pass values
// `lows` (indexed by node) of its output and the output's neighbors: the linear slope through
// the neighbors' means (one-sided at the ends, 0 without neighbors).
Vec3f predict_high(const BlockTree& tree, std::size_t m, std::span<const Vec3f> lows);

// Encoder: quantizes the block coarse to fine in closed loop (each prediction from reconstructed
// values, as the decoder forms it). `exact` is the work array of forward() (every node's exact
// low-pass value). Writes the quantized dc and residuals, and the reconstructed leaf values to
// `recon` (size tree.leaves), exactly what reconstruct() gives. `work` is scratch.
void quantize(const BlockTree& tree, std::span<const Vec3f> exact, const Quantizer& quant,
              std::array<std::int32_t, 3>& qdc, std::span<std::array<std::int32_t, 3>> qcoefs,
              std::span<Vec3f> recon, std::vector<Vec3f>& work);

// Decoder: leaf values from the quantized dc and residuals (quant.rounding unused).
void reconstruct(const BlockTree& tree, const std::array<std::int32_t, 3>& qdc,
                 std::span<const std::array<std::int32_t, 3>> qcoefs, const Quantizer& quant,
                 std::span<Vec3f> leaves, std::vector<Vec3f>& work);

}  // namespace voxdag::block
