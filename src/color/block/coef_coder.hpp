// coef_coder.hpp (private) — context-adaptive coding of one block's quantized coefficients.
//
// The coefficients of a BlockTree are coded coarse to fine (merges in reverse order), the three
// channels of a coefficient together (Y, then Co, then Cg), after the block's DC. A value v is
// binarized as: zero flag; then sign (probability 1/2); |v| > 1 flag; |v| > 2 flag; then |v| − 3
// in Exp-Golomb order 0 (adaptive prefix bits, direct suffix bits). The zero and > 1 flags are
// coded in a context of (channel, level, the magnitude class 0 / 1 / 2+ of the same channel's
// parent coefficient, that of the previously coded coefficient, and for Co / Cg whether Y of
// this coefficient is zero). The DC is a zigzag Exp-Golomb value per channel. All probabilities
// start from a per-file ContextTable in every block (blocks are independent: random access).
// Payload version 4 (CoefFormat::merge_flags) codes one flag per merge first (any of its three
// values non-zero; context: level, the parent merge's largest magnitude class, the previous
// merge's flag), then the channels' values as above for the merges it marks only (Cg's zero flag
// left out where Y and Co are zero: it is 1). See docs/codecs.md.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "block_transform.hpp"
#include "range_coder.hpp"

namespace voxdag::block {

using Vec3i = std::array<std::int32_t, 3>;

// Largest coefficient magnitude the coder represents (|v| <= kMaxMagnitude); the quantizer
// clamps to it and the decoder rejects longer codes.
inline constexpr std::int32_t kMaxMagnitude = (1 << 22) - 1;

// The contexts' probabilities: zero flags, > 1 flags (3 x 16 levels x 18 neighborhoods each),
// > 2 flags (3 x 16), Exp-Golomb prefix bits of magnitudes and of the DC (3 x 23 each): the
// tables of payload versions 1 and 3. Version 4 appends the merge flags (16 levels x 3 parent
// classes x the previous merge's flag).
inline constexpr std::size_t kContexts = 2 * 3 * 16 * 18 + 3 * 16 + 2 * 3 * 23;
inline constexpr std::size_t kMergeContexts = 16 * 3 * 2;
inline constexpr std::size_t kAllContexts = kContexts + kMergeContexts;

// Bit counts per context (count_contexts) and the per-file initial probabilities (all of them;
// a version-1 or 3 payload stores and uses the first kContexts).
using ContextCounts = BitCounts<kAllContexts>;
using ContextTable = ProbTable<kAllContexts>;

// How a payload version codes its coefficients: the range coder's framing, and (version 4) a
// flag per merge. Implicit from a Framing (versions 1 and 3).
struct CoefFormat {
  Framing framing = Framing::kLzma;
  bool merge_flags = false;
  CoefFormat(Framing f = Framing::kLzma, bool merges = false)  // NOLINT: implicit on purpose
      : framing(f), merge_flags(merges) {}
  bool operator==(const CoefFormat&) const = default;
};
// Version 4's format: compact framing and merge flags.
inline const CoefFormat kMergeFlagFormat{Framing::kCompact, true};

// Adds to `counts` the bits the encoder would code per context for this block (from uniform
// probabilities: the counts do not depend on them). No allocation.
void count_contexts(const BlockTree& tree, const Vec3i& dc, std::span<const Vec3i> coefs,
                    ContextCounts& counts, const CoefFormat& format = {});

// Appends the coded block (dc, coefs[m] for every merge of `tree`) to `out`, framed as
// `framing` says (range_coder.hpp). coefs.size() == tree.merges.size(); every |value| <=
// kMaxMagnitude. Allocates only by growing `out`.
void encode_coefficients(const BlockTree& tree, const Vec3i& dc, std::span<const Vec3i> coefs,
                         const ContextTable& init, std::vector<std::uint8_t>& out,
                         const CoefFormat& format = {});

// Decodes what encode_coefficients wrote for `tree` from `in` (exactly one block's bytes, of
// that framing). Returns false when the bytes are inconsistent: a code longer than kMaxMagnitude
// allows, or the bytes not exactly one block (BinDecoder::whole). No allocation.
bool decode_coefficients(const BlockTree& tree, std::span<const std::uint8_t> in,
                         const ContextTable& init, Vec3i& dc, std::span<Vec3i> coefs,
                         const CoefFormat& format = {});

// A node value of the fused decoder: Y, Co, Cg and one lane of padding (one SSE register; the
// lanes' arithmetic is Vec3f's, operation for operation).
using Vec4f = float __attribute__((vector_size(16)));

// The fast decoder of a block without prediction: decodes what encode_coefficients wrote for the
// tree of the same keys (`tree` in the split form) and runs the inverse butterflies in the same
// coarse-to-fine pass, leaving every node's value in `nodes` (size 2·tree.leaves − 1: the leaves
// first, then split x's output at tree.leaves + x). Its leaves' first three lanes are
// bit-identical to
// decode_coefficients followed by reconstruct() with steps `step` and no prediction (the tests
// hold it to that). `classes` is scratch (resized to one word per split). Returns false where
// decode_coefficients does. No allocation once the scratch is warm.
bool decode_values(const SplitTree& tree, std::span<const std::uint8_t> in,
                   const ContextTable& init, const std::array<float, 3>& step,
                   std::span<Vec4f> nodes, std::vector<std::uint32_t>& classes,
                   const CoefFormat& format = {});

}  // namespace voxdag::block
