// voxdag/packed_dag.hpp — DAG variants with geometry compression: subtrees merged up to mirroring
// (SSVDAG, Villanueva et al. 2016) and bit-packed nodes (child references and counts with as few
// bits as their level needs), with exact per-node color counts.
//
// A PackedDag is built from a plain Dag (a post-pass; PackedDag::from_dag) and answers the same
// queries through its DagView, PackedView, so voxel_index / node_index / for_each_voxel and the
// ray caster of dag_view.hpp / render.hpp run on it unchanged and give the same answers.
//
// Mirroring (settings.mirrors): a child reference carries 3 mirror bits m (bit a set: mirrored
// along axis a, x -> size-1-x). A stored node K referenced with bits m stands for the subtree
// mirror_m(K): its child c is the stored child c ^ m, itself mirrored by m ^ (that child's own
// bits); a brick's voxel i is the stored voxel i ^ (m | m << 3). Every subtree is stored once
// per class of subtrees equal up to the 8 mirror images (the canonical image: the least node key,
// bottom-up), and the reference to it uses the least m that gives it, so the DAG is minimal
// within the variant. Counts stay exact: v (color slots of a subgraph) is the same for every
// mirror image; PackedView presents each instance as an ordinary octree (mirrored child mask,
// children and preceding-sibling sums in the instance's own Morton order, mirrored brick masks),
// so the color index is the DFS Morton order of the instance, as in the plain DAG.
// The prefix index variant is not offered here: a stored per-child prefix depends on the
// instance's mirror bits (8 possible orders of the children), so it would need 8 prefix tables
// per node or lose the O(1) prefix; the counts form sums the children's counts instead.
//
// Packed node layout (one bit stream, little-endian bit order: bit i of the stream is bit i % 64
// of 64-bit word i / 64; fields are stored low bit first). Level d (0 = root .. L-3) starts at
// bit level_start[d]; its nodes follow one another, each starting at a multiple of 2^a_d bits
// from level_start[d] (zero padding before it; a_d = node_align[d]):
//   [mask 8] [tags tb_d x k] [wide 0|1] [count ws_d|cw_d] [ref 0] .. [ref k-1]  (k =
//   popcount(mask))
// The tags pick, per child reference, one of the level's 2^tb_d reference formats (tb_d in 0..2;
// the tags are two bit planes: bit j of the first k bits is bit 0 of ref j's tag, bit j of the
// next k bits its bit 1). Format f is [offset w_f] ([mirror 3] when it carries mirror bits; a
// format without them means m = 0), so ref j starts after the sizes of refs 0..j-1: O(1) with
// three popcounts. offset = bit offset of the child node from level_start[d+1], divided by
// 2^a_{d+1} (for d = L-3: the index of the child brick); count = v of the node minus the level's
// count_base (cw_d = bits of the level's largest v - count_base; in a level with short counts,
// ws_d < cw_d, a 1-bit flag `wide` says whether the count has ws_d or cw_d bits, the writer
// using ws_d where the value fits: v spans orders of magnitude in a level, most counts are
// shorter than its widest), or no count at all (cw_d = 0) in
// a level marked count_derived: the last inner level, where v = mips + the slots of the node's
// bricks, so a count there costs up to 8 brick reads instead of a field. The builder stores each
// level's nodes (and the bricks) in decreasing reference count, so the most referenced nodes have
// the smallest offsets and take the short formats (frequency-ordered ids, Dado et al. 2016), and
// re-bases each stored node to the mirror image its references use most, so that most references
// need no mirror bits, and picks per level the alignment a_d that makes the level's padding plus
// the bits of the references into it least (a_d <= 5; DVAR version 3 files are the case
// a_d <= 3). DVAR version 2 files are the special case a_d = 0,
// version 1 files also tb_d = 0, one format (pointer width, mirror bits iff ssvdag), count_base 0;
// both load as such. Bricks are 64-bit masks as in the plain Dag. Count widths are at most 64 bits,
// offset widths at most kMaxPointerBits (widths of 0 are legal and read as 0).
//
// Thread safety: a built PackedDag and its views are immutable; all const members may be
// called concurrently.
#pragma once

#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#if defined(__SSSE3__) && defined(__x86_64__)
#include <tmmintrin.h>
#endif

#include "voxdag/dag.hpp"
#include "voxdag/error.hpp"
#include "voxdag/node_layout.hpp"

namespace voxdag {

// The DAG variants of a scene: the plain word layout, or a PackedDag with or without mirroring.
enum class DagVariant : std::uint8_t {
  kSvdag = 0,   // the plain minimal SVDAG (Dag, 32-bit words)
  kSsvdag = 1,  // merged up to mirroring, bit-packed (PackedDag, mirrors on)
  kPsvdag = 2,  // bit-packed only (PackedDag, mirrors off): isolates the packing's share
};
// "svdag", "ssvdag" or "psvdag".
std::string_view dag_variant_name(DagVariant v);
// Parses the names above; kInvalidArgument otherwise.
Result<DagVariant> parse_dag_variant(std::string_view name);

namespace mirror {

namespace detail {
struct MaskTable {
  std::uint8_t t[8][256];
};
constexpr MaskTable make_mask_table() {
  MaskTable r{};
  for (std::uint32_t m = 0; m < 8; ++m) {
    for (std::uint32_t mask = 0; mask < 256; ++mask) {
      std::uint32_t out = 0;
      for (std::uint32_t c = 0; c < 8; ++c) out |= ((mask >> (c ^ m)) & 1) << c;
      r.t[m][mask] = static_cast<std::uint8_t>(out);
    }
  }
  return r;
}
inline constexpr MaskTable kMaskTable = make_mask_table();
}  // namespace detail

// The 8-bit child mask of mirror_m(node) given the stored node's mask: bit c is stored bit c ^ m.
// O(1) (a table), constexpr. m in [0, 8), mask in [0, 256).
constexpr std::uint32_t child_mask(std::uint32_t mask, std::uint32_t m) {
  return detail::kMaskTable.t[m][mask];
}

namespace detail {
// SSSE3 tables of mirror::brick, per m: the byte shuffle (byte s of the result is byte s ^ m;
// bytes 8..15 zero) and the in-byte permutation of kMaskTable[m] split by nibble (a bit
// permutation maps x to lo[x & 15] | hi[x >> 4]).
struct BrickShuffle {
  alignas(16) std::uint8_t perm[8][16];
  alignas(16) std::uint8_t lo[8][16];
  alignas(16) std::uint8_t hi[8][16];
};
constexpr BrickShuffle make_brick_shuffle() {
  BrickShuffle r{};
  for (std::uint32_t m = 0; m < 8; ++m) {
    for (std::uint32_t i = 0; i < 16; ++i) {
      r.perm[m][i] = static_cast<std::uint8_t>(i < 8 ? i ^ m : 0x80);
      r.lo[m][i] = kMaskTable.t[m][i];
      r.hi[m][i] = kMaskTable.t[m][i << 4];
    }
  }
  return r;
}
inline constexpr BrickShuffle kBrickShuffle = make_brick_shuffle();

// The six-swap form of mirror::brick, for constant evaluation and hosts without SSSE3.
constexpr std::uint64_t brick_by_swaps(std::uint64_t b, std::uint32_t m) {
  // Flipping index bit k swaps blocks of 2^k bits; branch-free, since m varies from node to node.
  constexpr std::uint64_t kLow[6] = {0x5555555555555555ull, 0x3333333333333333ull,
                                     0x0F0F0F0F0F0F0F0Full, 0x00FF00FF00FF00FFull,
                                     0x0000FFFF0000FFFFull, 0x00000000FFFFFFFFull};
  const std::uint32_t flip = (m & 7) | (m & 7) << 3;
  for (std::uint32_t k = 0; k < 6; ++k) {
    const std::uint32_t s = 1u << k;
    const std::uint64_t swapped = ((b >> s) & kLow[k]) | ((b & kLow[k]) << s);
    const std::uint64_t take = 0 - static_cast<std::uint64_t>((flip >> k) & 1);
    b = (swapped & take) | (b & ~take);
  }
  return b;
}
}  // namespace detail

// The 64-bit brick mask of mirror_m(brick): bit i is stored bit i ^ (m | m << 3). O(1): on
// x86-64 with SSSE3 (the library's x86-64-v2 build) three byte shuffles (the bytes are the 2x2x2
// sub-cubes, permuted by m, and each byte's bits are permuted by m), about 12 instructions;
// elsewhere and in constant evaluation six branch-free delta swaps. m in [0, 8).
constexpr std::uint64_t brick(std::uint64_t b, std::uint32_t m) {
#if defined(__SSSE3__) && defined(__x86_64__)
  if (!std::is_constant_evaluated()) {
    const detail::BrickShuffle& t = detail::kBrickShuffle;
    const __m128i nibble = _mm_set1_epi8(0x0f);
    __m128i x = _mm_shuffle_epi8(_mm_cvtsi64_si128(static_cast<long long>(b)),
                                 _mm_load_si128(reinterpret_cast<const __m128i*>(t.perm[m & 7])));
    const __m128i lo = _mm_and_si128(x, nibble);
    const __m128i hi = _mm_and_si128(_mm_srli_epi16(x, 4), nibble);
    x = _mm_or_si128(
        _mm_shuffle_epi8(_mm_load_si128(reinterpret_cast<const __m128i*>(t.lo[m & 7])), lo),
        _mm_shuffle_epi8(_mm_load_si128(reinterpret_cast<const __m128i*>(t.hi[m & 7])), hi));
    return static_cast<std::uint64_t>(_mm_cvtsi128_si64(x));
  }
#endif
  return detail::brick_by_swaps(b, m);
}

}  // namespace mirror

inline constexpr std::uint32_t kMaxPointerBits = 56;

// A reference format byte: offset width (0..kMaxPointerBits) | kRefMirror when the reference
// carries 3 mirror bits after its offset.
inline constexpr std::uint8_t kRefMirror = 0x80;
inline constexpr std::uint32_t kMaxTagBits = 2;
// Nodes of a level start at multiples of 2^a bits from its start, a <= this (DVAR v4; DVAR v3
// allowed a <= kMaxNodeAlignV3).
inline constexpr std::uint32_t kMaxNodeAlign = 5;
inline constexpr std::uint32_t kMaxNodeAlignV3 = 3;
inline constexpr std::int32_t kChooseNodeAlign = -1;  // PackedDagSettings::node_align

// Per inner level, what a traversal needs to decode its nodes (derived from PackedDagParts).
struct PackedLevelInfo {
  std::uint64_t child_start = 0;  // bit offset of the next inner level (0 for bricks)
  std::uint32_t child_shift = 0;  // a of the next inner level: child bit = offset << this
  std::uint64_t count_base = 0;
  std::uint32_t tag_bits = 0;      // tb: tag bits per child reference
  std::uint32_t count_bits = 0;    // cw
  std::uint32_t count_short = 0;   // ws (= cw without short counts)
  std::uint32_t count_flag = 0;    // 1 when the nodes carry the width flag (ws < cw), else 0
  std::uint32_t count_delta = 0;   // cw - ws
  bool count_derived = false;      // v = mips + the children bricks' slots
  std::uint32_t size[4]{};         // bits of a reference of format f
  std::uint32_t width[4]{};        // its offset bits
  std::int64_t delta[4]{};         // size[f] - size[0]
  std::uint64_t offset_mask[4]{};  // the low width[f] bits
  std::uint32_t mirror_mask[4]{};  // 7 when format f carries mirror bits, else 0
  std::uint64_t count_mask = 0;    // the low count_bits bits
  std::uint64_t short_mask = 0;    // the low count_short bits
  // Bits of the references before ref j, given the tag planes lo, hi masked to refs < j:
  // j·size[0] + popcount(lo)·skip_lo + popcount(hi)·skip_hi + popcount(lo & hi)·skip_both.
  std::int64_t skip_lo = 0, skip_hi = 0, skip_both = 0;
};

struct PackedDagSettings {
  bool mirrors = true;  // merge subtrees equal up to mirroring (ssvdag); false: psvdag
  // Frequency-ordered nodes with tagged reference widths, and stored images re-based to their
  // commonest reference; false: one reference format per level in build order (DVAR v1's layout).
  bool frequency = true;
  std::uint32_t max_tag_bits = kMaxTagBits;  // with frequency: at most 2^this formats per level
  // Counts stored as v - the level's least v; false: v itself (DVAR v1).
  bool count_base = true;
  // No counts in the last inner level (L-3): v is derived from its bricks; false: stored.
  bool derived_counts = true;
  // Per level a short count width ws with a 1-bit width flag per node, where it saves bits
  // (DVAR v4); false: one count width per level (DVAR v1-v3).
  bool short_counts = true;
  // Node alignment 2^a bits per inner level below the root (references store offsets in units
  // of 2^a): kChooseNodeAlign picks per level the a in 0..max_node_align that makes the level's
  // padding plus the references into it smallest; 0..kMaxNodeAlign fixes a for every level
  // (0: nodes back to back, DVAR v2's layout).
  std::int32_t node_align = kChooseNodeAlign;
  // The largest a kChooseNodeAlign tries (clamped to kMaxNodeAlign); kMaxNodeAlignV3 gives DVAR
  // v3's choice.
  std::uint32_t max_node_align = kMaxNodeAlign;
  // With frequency: only the nodes referenced more than once are in frequency order; those
  // referenced once follow in the order of their references from the level above, so that a
  // node's children lie side by side (the slot sum of a hit and the walk read neighbouring
  // nodes); false: every node in frequency order (the builder of DVAR v1-v4 files until geom6).
  bool sibling_order = true;
};

// Bytes of a DAG by component, for the size tables (bits are rounded up to bytes per component).
struct DagByteBreakdown {
  std::uint64_t masks = 0;     // child masks (plain: the header word shares them with counts)
  std::uint64_t counts = 0;    // per-node color counts, escapes and big counts included
  std::uint64_t pointers = 0;  // child references: offsets and tags (mirror bits excluded)
  std::uint64_t mirrors = 0;   // mirror bits of the child references
  std::uint64_t bricks = 0;    // 64-bit brick masks
  std::uint64_t total() const { return masks + counts + pointers + mirrors + bricks; }
};

// Raw arrays of a PackedDag (as a file would store them). PackedDag::from_parts validates them.
struct PackedDagParts {
  std::uint32_t levels = kMinLevels;
  bool mips = false;
  bool mirrors = false;
  std::uint64_t voxel_count = 0;
  std::uint64_t slot_count = 0;
  std::uint32_t root_mirror = 0;           // mirror bits of the root instance (0 without mirrors)
  std::vector<std::uint64_t> level_nodes;  // nodes per level, root first, levels-1 entries
  std::vector<std::uint64_t> level_start;  // bit offset of each inner level, levels-2 entries
  std::vector<std::uint8_t> count_bits;    // cw_d per inner level
  // ws_d per inner level, <= cw_d: when < cw_d the level's nodes carry a 1-bit width flag before
  // their count (0: ws_d bits, 1: cw_d bits); == cw_d: no flag (DVAR v1-v3).
  std::vector<std::uint8_t> count_short;
  std::vector<std::uint64_t> count_base;  // per inner level, added to every stored count
  std::vector<std::uint8_t> tag_bits;     // tb_d per inner level, 0..kMaxTagBits
  // Per inner level, 1 when its nodes store no count (cw_d = 0, base 0): v is derived from the
  // children, mips + the bricks' slots (only the last inner level, L-3, whose children are
  // bricks); else 0.
  std::vector<std::uint8_t> count_derived;
  // Per inner level, the 4 reference formats (width | kRefMirror); those past 2^tb_d are 0.
  std::vector<std::array<std::uint8_t, 4>> ref_formats;
  // Per inner level, a_d in 0..kMaxNodeAlign: its nodes start at level_start[d] + multiples of
  // 2^a_d bits (zero padding between them), and references into it store offset >> a_d; 0 for
  // the root level.
  std::vector<std::uint8_t> node_align;
  std::uint64_t bit_count = 0;        // bits of the node stream in use
  std::vector<std::uint64_t> bits;    // the node stream, one spare zero word at the end
  std::vector<std::uint64_t> bricks;  // brick masks
};

class PackedDag {
 public:
  PackedDag() = default;

  // The variant of `dag` (counts or prefix, leaf colors or mips): canonical mirror images
  // bottom-up when settings.mirrors, then the bit-packed layout. Cost O(nodes · 8 · children)
  // plus hashing; memory: the result plus per-level tables of the canonical nodes. Single
  // thread. Errors: kTooLarge when a level holds 2^29 nodes or more.
  static Result<PackedDag> from_dag(const Dag& dag, const PackedDagSettings& settings = {});

  // Adopts raw arrays after validate(); kCorrupt naming the level and bit offset otherwise.
  static Result<PackedDag> from_parts(PackedDagParts parts);

  // The plain Dag of the same voxels (un-mirrored, minimal), with the given index variant and
  // this DAG's color mode: byte-identical to Dag::build of the voxels. Streams the voxels chunk by
  // chunk (for_each_voxel over PackedView into a DagBuilder), so memory is the result, the
  // builder's tables and one chunk's codes. Cost about one plain build from voxels. Errors as
  // DagBuilder (kTooLarge).
  Result<Dag> to_dag(IndexVariant index = IndexVariant::kCounts) const;

  // Checks every structural invariant: widths and level spans, pointers landing on node starts
  // of the next level, non-zero masks, counts equal to the children's sum (mirror-invariant),
  // node and voxel totals. Cost O(nodes + bricks).
  Result<void> validate() const;

  std::uint32_t levels() const { return p_.levels; }
  bool mips() const { return p_.mips; }
  bool mirrors() const { return p_.mirrors; }
  bool empty() const { return p_.voxel_count == 0; }
  DagVariant variant() const { return p_.mirrors ? DagVariant::kSsvdag : DagVariant::kPsvdag; }
  std::uint64_t voxel_count() const { return p_.voxel_count; }
  std::uint64_t slot_count() const { return p_.slot_count; }
  const std::vector<std::uint64_t>& nodes_per_level() const { return p_.level_nodes; }
  std::uint64_t node_count() const;
  // Bytes of the node stream (bit_count rounded up to bytes) plus 8 per brick.
  std::uint64_t byte_size() const;
  // Bytes per level, root first (inner levels: their bits rounded up; bricks: 8 each).
  std::vector<std::uint64_t> bytes_per_level() const;
  // Bytes by component (mask, count, pointer and mirror fields; bricks).
  DagByteBreakdown breakdown() const;
  const PackedDagParts& parts() const { return p_; }
  // Decoding parameters per inner level (levels()-2 entries).
  const std::vector<PackedLevelInfo>& level_info() const { return info_; }

 private:
  explicit PackedDag(PackedDagParts p);
  PackedDagParts p_;
  std::vector<PackedLevelInfo> info_;
};

// The DAG variant section of a .vdag file (docs/format.md, "DVAR"): a versioned, self-contained
// little-endian serialization of the parts. Deterministic; allocates the section size.
inline constexpr std::uint32_t kDvarVersion = 4;
std::vector<std::uint8_t> encode_dvar(const PackedDag& dag);
// Size of the section encode_dvar writes.
std::uint64_t dvar_size(const PackedDag& dag);
// Parses and validates a DVAR section; errors name `file` and the byte offset `base` + the offset
// of the bad field inside the section: kTruncated, kUnsupported (newer section version or unknown
// variant/flags), kCorrupt (from validate, or reserved fields), kTooLarge (declared sizes beyond
// the section). Cost O(section size).
Result<PackedDag> decode_dvar(std::span<const std::uint8_t> bytes, const std::string& file = {},
                              std::int64_t base = 0);

// Component bytes of a plain Dag (header words count as 1 byte mask + 3 bytes count).
DagByteBreakdown plain_breakdown(const Dag& dag);

// Bytes of the mirror-merged DAG of `dag` in the plain 32-bit word layout (mirror bits taken
// from each pointer word): the share of mirroring alone, before packing. Cost of from_dag.
Result<DagByteBreakdown> mirrored_word_breakdown(const Dag& dag);

namespace packed_detail {

// At least `width` bits (0..64) from bit `pos` of the stream, low bit first; the bits above
// `width` are those that follow in the stream (callers mask them). O(1): one unaligned 64-bit
// load, a second only when the field straddles it (width > 57 bits).
inline std::uint64_t read_window(const std::uint64_t* s, std::uint64_t pos, std::uint32_t width) {
  const auto* bytes = reinterpret_cast<const unsigned char*>(s);
  const std::uint32_t off = pos & 7;
  std::uint64_t v;
  std::memcpy(&v, bytes + (pos >> 3), sizeof v);  // little-endian hosts (as the format)
  v >>= off;
  if (off + width > 64) [[unlikely]] {
    std::uint64_t hi;
    std::memcpy(&hi, bytes + (pos >> 3) + 8, sizeof hi);
    v |= hi << (64 - off);
  }
  return v;
}

// `width` bits (0..64) at bit `pos` of the stream (which has a spare word at its end). O(1), as
// read_window.
inline std::uint64_t read_bits(const std::uint64_t* s, std::uint64_t pos, std::uint32_t width) {
  const std::uint64_t v = read_window(s, pos, width);
  return width >= 64 ? v : v & ((std::uint64_t{1} << width) - 1);
}

struct SelectTable {
  std::uint8_t t[256][8];
};
constexpr SelectTable make_select_table() {
  SelectTable r{};
  for (std::uint32_t mask = 0; mask < 256; ++mask) {
    std::uint32_t rank = 0;
    for (std::uint32_t c = 0; c < 8; ++c) {
      if ((mask >> c) & 1) r.t[mask][rank++] = static_cast<std::uint8_t>(c);
    }
  }
  return r;
}
inline constexpr SelectTable kSelectTable = make_select_table();

// The position of the set bit of rank `rank` in an 8-bit mask (rank < popcount(mask)). O(1).
constexpr std::uint32_t select_bit(std::uint32_t mask, std::uint32_t rank) {
  return kSelectTable.t[mask][rank];
}

}  // namespace packed_detail

// Handle of a node instance in a PackedView: for an inner node the bit offset of its first child
// reference (its mask, tags and count lie just before), for a brick its index; its level, the
// mirror bits of this instance, the stored node's child mask and its reference tags (read once
// when the handle is made, so child_mask costs no memory access).
struct PackedNodeRef {
  std::uint64_t pos = 0;
  std::uint16_t depth = 0;
  std::uint16_t m = 0;
  std::uint16_t stored_mask = 0;  // 0 for bricks
  std::uint16_t tags = 0;         // tb x k tag bits (two planes of k bits)
  friend constexpr bool operator==(PackedNodeRef, PackedNodeRef) = default;
};

// DagView over a PackedDag (see the concept in dag_view.hpp): every instance appears as an
// ordinary octree node in its own Morton order. child_mask / child / brick are O(1);
// slots_before decodes the node's references once, in order, up to the last preceding sibling
// (O(rank) reads; each child's count is one read, or in a count_derived level its bricks'
// popcounts). O(1) construction, no allocation.
class PackedView {
 public:
  using Node = PackedNodeRef;
  explicit PackedView(const PackedDag& d)
      : s_(d.parts().bits.data()),
        bricks_(d.parts().bricks.data()),
        start_(d.parts().level_start.data()),
        info_(d.level_info().data()),
        levels_(d.levels()),
        root_m_(d.parts().root_mirror),
        mips_(d.mips()),
        empty_(d.empty()) {}
  std::uint32_t levels() const { return levels_; }
  bool empty() const { return empty_; }
  bool mips() const { return mips_; }
  Node root() const {
    if (levels_ == 2 || empty_) return {0, 0, static_cast<std::uint16_t>(root_m_), 0, 0};
    return make(start_[0], 0, root_m_);
  }
  std::uint32_t child_mask(Node n) const { return mirror::child_mask(n.stored_mask, n.m); }
  Node child(Node n, std::uint32_t rank) const {
    const std::uint32_t mask = mirror::child_mask(n.stored_mask, n.m);
    return child_at(n, mask, packed_detail::select_bit(mask, rank));
  }
  // The instance's child c is the stored child c ^ m: its reference is the one of that rank in
  // the stored mask (the instance mask is not needed). Inlined into the walks (always_inline:
  // left to itself the compiler calls it, which costs a fifth of its instructions).
  [[gnu::always_inline]] Node child_at(Node n, std::uint32_t, std::uint32_t c) const {
    const PackedLevelInfo& li = info_[n.depth];
    const Ref r = ref(li, n, node_layout::child_rank(n.stored_mask, c ^ n.m));
    const std::uint32_t m = r.m ^ n.m;
    const auto depth = static_cast<std::uint32_t>(n.depth) + 1;
    if (depth + 2 == levels_) {
      return {r.offset, static_cast<std::uint16_t>(depth), static_cast<std::uint16_t>(m), 0, 0};
    }
    return make(li.child_start + (r.offset << li.child_shift), depth, m);
  }
  std::uint64_t slots_before(Node n, std::uint32_t depth, std::uint32_t rank) const {
    if (rank == 0) return 0;
    const PackedLevelInfo& li = info_[depth];
    // The stored children to sum: the mirror image (stored index c ^ m) of the instance's
    // children before the one of this rank. The references are read in stored order, each
    // once, up to the last of them.
    const std::uint32_t inst = mirror::child_mask(n.stored_mask, n.m);
    std::uint32_t want =
        mirror::child_mask(inst & ((1u << packed_detail::select_bit(inst, rank)) - 1), n.m);
    std::uint32_t stored = n.stored_mask;
    const auto k = static_cast<std::uint32_t>(std::popcount(stored));
    const std::uint32_t lo = n.tags & ((1u << k) - 1), hi = n.tags >> k;
    const bool to_bricks = depth + 3 == levels_;
    std::uint64_t at = n.pos, sum = 0;
    for (std::uint32_t j = 0; want != 0; ++j) {
      const auto c = static_cast<std::uint32_t>(std::countr_zero(stored));
      stored &= stored - 1;
      const std::uint32_t f = ((lo >> j) & 1) | ((hi >> j) & 1) << 1;
      if ((want >> c) & 1) {  // c is want's lowest bit: both walk the stored children upwards
        want &= want - 1;
        const std::uint64_t off =
            packed_detail::read_window(s_, at, li.size[f]) & li.offset_mask[f];
        sum += to_bricks ? brick_slot_count(bricks_[off], mips_) : inner_slots(li, depth, off);
      }
      at += li.size[f];
    }
    return sum;
  }
  std::uint64_t brick(Node n) const { return mirror::brick(bricks_[n.pos], n.m); }

 private:
  struct Ref {
    std::uint64_t offset;  // in the next level (bit offset from its start, or brick index)
    std::uint32_t m;       // the reference's own mirror bits
  };
  [[gnu::always_inline]] Node make(std::uint64_t pos, std::uint32_t depth, std::uint32_t m) const {
    const PackedLevelInfo& li = info_[depth];
    const std::uint64_t head = packed_detail::read_window(s_, pos, 25);
    const auto mask = static_cast<std::uint32_t>(head & 0xff);
    const std::uint32_t tb = li.tag_bits * static_cast<std::uint32_t>(std::popcount(mask));
    // The count field: [wide 1] [ws or cw bits] with short counts, else [cw bits].
    const auto wide = static_cast<std::uint32_t>(head >> (8 + tb)) & li.count_flag;
    const std::uint32_t count = li.count_flag + li.count_short + wide * li.count_delta;
    return {pos + 8 + tb + count, static_cast<std::uint16_t>(depth), static_cast<std::uint16_t>(m),
            static_cast<std::uint16_t>(mask),
            static_cast<std::uint16_t>((head >> 8) & ((1u << tb) - 1))};
  }
  // Stored child reference j of n (level li): O(1), three popcounts when n has tags.
  [[gnu::always_inline]] Ref ref(const PackedLevelInfo& li, Node n, std::uint32_t j) const {
    std::uint64_t at = n.pos + std::uint64_t{j} * li.size[0];
    std::uint32_t f = 0;
    if (n.tags != 0) {  // no tags: every reference has format 0
      const auto k = static_cast<std::uint32_t>(std::popcount(std::uint32_t{n.stored_mask}));
      const std::uint32_t below = (1u << j) - 1;
      const std::uint32_t lo = n.tags & ((1u << k) - 1), hi = n.tags >> k;
      at += static_cast<std::uint64_t>(std::popcount(lo & below) * li.skip_lo +
                                       std::popcount(hi & below) * li.skip_hi +
                                       std::popcount(lo & hi & below) * li.skip_both);
      f = ((lo >> j) & 1) | ((hi >> j) & 1) << 1;
    }
    const std::uint64_t r = packed_detail::read_window(s_, at, li.size[f]);
    return {r & li.offset_mask[f],
            static_cast<std::uint32_t>(r >> li.width[f]) & li.mirror_mask[f]};
  }
  // v of the inner node at offset `off` of the level below li (= info_[depth]): its count
  // field, or in a count_derived level mips + its bricks' slots. One window read for the
  // node's head (mask, tags, count), then the references of a derived node in order.
  std::uint64_t inner_slots(const PackedLevelInfo& li, std::uint32_t depth,
                            std::uint64_t off) const {
    const PackedLevelInfo& ci = info_[depth + 1];
    const std::uint64_t p = li.child_start + (off << li.child_shift);
    const std::uint64_t head = packed_detail::read_window(s_, p, 57);
    const auto mask = static_cast<std::uint32_t>(head & 0xff);
    const auto k = static_cast<std::uint32_t>(std::popcount(mask));
    const std::uint32_t tb = ci.tag_bits * k;
    if (!ci.count_derived) {
      const auto wide = static_cast<std::uint32_t>(head >> (8 + tb)) & ci.count_flag;
      const std::uint32_t at = 8 + tb + ci.count_flag;
      const std::uint32_t width = wide ? ci.count_bits : ci.count_short;
      if (at + width <= 57)
        return ci.count_base + ((head >> at) & (wide ? ci.count_mask : ci.short_mask));
      return ci.count_base + packed_detail::read_bits(s_, p + at, width);
    }
    const std::uint32_t at = 8 + tb;
    const auto tags = static_cast<std::uint32_t>(head >> 8) & ((1u << tb) - 1);
    const std::uint32_t lo = tags & ((1u << k) - 1), hi = tags >> k;
    std::uint64_t v = mips_ ? 1 : 0, r = p + at;  // cw = 0 in a derived level
    for (std::uint32_t j = 0; j < k; ++j) {
      const std::uint32_t f = ((lo >> j) & 1) | ((hi >> j) & 1) << 1;
      v += brick_slot_count(
          bricks_[packed_detail::read_window(s_, r, ci.size[f]) & ci.offset_mask[f]], mips_);
      r += ci.size[f];
    }
    return v;
  }

  const std::uint64_t* s_;
  const std::uint64_t* bricks_;
  const std::uint64_t* start_;
  const PackedLevelInfo* info_;
  std::uint32_t levels_, root_m_;
  bool mips_, empty_;
};

}  // namespace voxdag
