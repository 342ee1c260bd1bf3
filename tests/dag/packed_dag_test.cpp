// The packed DAG variants (ssvdag: merged up to mirroring; psvdag: bit-packed only) against the
// plain DAG and the naive references: node counts per level equal the naive mirror-class count
// (minimal within the variant), and every query (for_each_voxel, for_each_voxel_from,
// voxel_index, node_index) gives exactly the plain DAG's answers, leaf colors and mips, both
// index variants of the source. The rapidcheck seed is fixed unless RC_PARAMS is set.
#include <cstdlib>
#include <filesystem>
#include <map>
#include <random>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "dag/naive_dag.hpp"
#include "format/format_fixtures.hpp"
#include "random_voxels.hpp"
#include "voxdag/dag_view.hpp"
#include "voxdag/import.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/packed_dag.hpp"

namespace voxdag {
namespace {

const bool kFixedSeed = [] {
  if (!std::getenv("RC_PARAMS")) setenv("RC_PARAMS", "seed=20261218", 0);
  return true;
}();

// A set and its mirror images in the other octants of a twice larger grid (plus some noise), so
// that mirroring has classes to merge.
VoxelSet mirrored_set(std::uint32_t levels, std::size_t count, std::uint64_t seed) {
  const VoxelSet base = test::random_set(levels, count, static_cast<int>(seed % 3), seed);
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ull);
  VoxelSet v;
  v.levels = levels + 1;
  const std::uint32_t n = 1u << levels;
  for (std::size_t i = 0; i < base.size(); ++i) {
    const Coord3 c = morton_decode3(base.codes[i]);
    for (std::uint32_t m = 0; m < 8; ++m) {
      if (rng() % 4 == 0) continue;  // leave some images out
      const std::uint32_t x = m & 1 ? 2 * n - 1 - c.x : c.x;
      const std::uint32_t y = m & 2 ? 2 * n - 1 - c.y : c.y;
      const std::uint32_t z = m & 4 ? 2 * n - 1 - c.z : c.z;
      v.add(x, y, z, base.colors[i]);
    }
  }
  EXPECT_TRUE(v.normalize(DuplicateRule::kLast).has_value());
  return v;
}

// Every query of the packed view equals the plain view's answer.
template <DagView P, DagView V>
void check_same(const P& packed, const V& plain, std::uint64_t seed) {
  const std::uint32_t L = plain.levels();
  RC_ASSERT(packed.levels() == L);
  RC_ASSERT(packed.mips() == plain.mips());
  RC_ASSERT(packed.empty() == plain.empty());
  std::vector<std::pair<std::uint64_t, std::uint64_t>> a, b;
  for_each_voxel(plain,
                 [&](std::uint64_t code, std::uint64_t slot) { a.emplace_back(code, slot); });
  for_each_voxel(packed,
                 [&](std::uint64_t code, std::uint64_t slot) { b.emplace_back(code, slot); });
  RC_ASSERT(a == b);
  std::mt19937_64 rng(seed);
  // Every voxel's and, with mips, every ancestor's slot; then random cells, mostly empty.
  for (std::size_t i = 0; i < a.size(); i += 1 + a.size() / 200) {
    const Coord3 c = morton_decode3(a[i].first);
    for (std::uint32_t level = 0; level <= L; ++level) {
      const std::uint32_t up = L - level;
      RC_ASSERT(node_index(packed, level, c.x >> up, c.y >> up, c.z >> up) ==
                node_index(plain, level, c.x >> up, c.y >> up, c.z >> up));
    }
    RC_ASSERT(voxel_index(packed, c.x, c.y, c.z) == std::optional<std::uint64_t>(a[i].second));
  }
  for (int i = 0; i < 200; ++i) {
    const auto level = static_cast<std::uint32_t>(rng() % (L + 1));
    const std::uint32_t n = 1u << level;
    const auto x = static_cast<std::uint32_t>(rng() % (n + 1)),
               y = static_cast<std::uint32_t>(rng() % n), z = static_cast<std::uint32_t>(rng() % n);
    RC_ASSERT(node_index(packed, level, x, y, z) == node_index(plain, level, x, y, z));
  }
  // Walks that start inside the stream.
  if (!a.empty()) {
    for (int i = 0; i < 4; ++i) {
      const std::uint64_t first = rng() % (a.back().second + 2);
      std::vector<std::pair<std::uint64_t, std::uint64_t>> c, d;
      auto take = [](auto& out) {
        return [&out](std::uint64_t code, std::uint64_t slot) {
          out.emplace_back(code, slot);
          return out.size() < 50;
        };
      };
      for_each_voxel_from(plain, first, take(c));
      for_each_voxel_from(packed, first, take(d));
      RC_ASSERT(c == d);
    }
  }
}

bool same_parts(const DagParts& a, const DagParts& b) {
  return a.levels == b.levels && a.index == b.index && a.mips == b.mips &&
         a.voxel_count == b.voxel_count && a.slot_count == b.slot_count &&
         a.level_nodes == b.level_nodes && a.level_starts == b.level_starts && a.words == b.words &&
         a.bricks == b.bricks && a.big_counts == b.big_counts;
}

// Builds every variant of `v` and checks node counts and answers.
void check_set(const VoxelSet& v, std::uint64_t seed) {
  const std::vector<std::uint64_t> naive_plain = test::naive_nodes_per_level(v);
  const std::vector<std::uint64_t> naive_mirror = test::naive_mirror_nodes_per_level(v);
  for (bool mips : {false, true}) {
    for (IndexVariant index : {IndexVariant::kCounts, IndexVariant::kPrefix}) {
      DagBuildSettings s;
      s.index = index;
      s.mips = mips;
      auto dag = Dag::build(v, s);
      RC_ASSERT(dag.has_value());
      for (int layout = 0; layout < 8; ++layout) {
        // ssvdag / psvdag, each in the frequency layout with chosen node alignments (DVAR v4),
        // in DVAR v1's layout, in DVAR v2's (nodes back to back) and with every level aligned
        // to 8 bits (psvdag) or 32 bits (ssvdag: DVAR v4's largest; padding everywhere).
        const bool mirrors = layout & 1;
        const bool frequency = layout < 2 || layout >= 4;
        // Layouts 4 and 5 keep every node in frequency order (no sibling order).
        const PackedDagSettings ps{.mirrors = mirrors,
                                   .frequency = frequency,
                                   .count_base = frequency,
                                   .derived_counts = frequency,
                                   .short_counts = frequency,
                                   .node_align = layout < 2    ? kChooseNodeAlign
                                                 : layout >= 6 ? (mirrors ? 5 : 3)
                                                               : 0,
                                   .sibling_order = layout < 4 || layout >= 6};
        auto packed = PackedDag::from_dag(*dag, ps);
        RC_ASSERT(packed.has_value());
        RC_ASSERT(packed->validate().has_value());
        RC_ASSERT(packed->voxel_count() == dag->voxel_count());
        RC_ASSERT(packed->slot_count() == dag->slot_count());
        if (!v.codes.empty()) {
          RC_ASSERT(packed->nodes_per_level() == (mirrors ? naive_mirror : naive_plain));
        }
        // Four bit-field components, each rounded up to whole bytes: at most 3 bytes more.
        // Offsets and tags share the pointer component.
        const std::uint64_t parts = packed->breakdown().total();
        RC_ASSERT(parts >= packed->byte_size() && parts <= packed->byte_size() + 3);
        visit_view(*dag, [&](const auto& plain) { check_same(PackedView(*packed), plain, seed); });
        // The DVAR section round-trips, and the expansion gives back the plain DAG exactly.
        auto back = decode_dvar(encode_dvar(*packed));
        RC_ASSERT(back.has_value());
        RC_ASSERT(encode_dvar(*back) == encode_dvar(*packed));
        RC_ASSERT(dvar_size(*packed) == encode_dvar(*packed).size());
        auto plain = back->to_dag(index);
        RC_ASSERT(plain.has_value());
        RC_ASSERT(same_parts(plain->parts(), dag->parts()));
      }
    }
  }
}

// Whether, in every inner level below the root, the children that only one reference reaches
// lie side by side in their parent's stored child order: with the stored nodes of the level
// ranked by bit position, each parent's once-referenced children (in stored order) have
// consecutive ranks. Read through PackedView only (handles of the stored children).
bool once_referenced_children_adjacent(const PackedDag& p) {
  const PackedView v(p);
  const std::uint32_t L = p.levels();
  if (L < 4 || p.empty()) return true;
  std::vector<PackedNodeRef> level{v.root()};
  for (std::uint32_t d = 0; d + 3 < L; ++d) {
    // The stored children of each stored parent of level d (one handle per stored node).
    std::map<std::uint64_t, std::vector<PackedNodeRef>> children;
    std::map<std::uint64_t, PackedNodeRef> below;
    std::map<std::uint64_t, int> refs;
    for (const PackedNodeRef& n : level) {
      auto& list = children[n.pos];
      if (!list.empty()) continue;
      for (std::uint32_t sc = 0; sc < 8; ++sc) {
        if (!((n.stored_mask >> sc) & 1)) continue;
        const PackedNodeRef c = v.child_at(n, v.child_mask(n), sc ^ n.m);
        list.push_back(c);
        below.emplace(c.pos, c);
      }
    }
    for (const auto& [pos, list] : children) {
      for (const PackedNodeRef& c : list) ++refs[c.pos];
    }
    std::map<std::uint64_t, std::size_t> rank;
    for (const auto& [pos, c] : below) rank.emplace(pos, rank.size());
    for (const auto& [pos, list] : children) {
      std::size_t last = 0;
      bool first = true;
      for (const PackedNodeRef& c : list) {
        if (refs[c.pos] != 1) continue;
        if (!first && rank[c.pos] != last + 1) return false;
        last = rank[c.pos];
        first = false;
      }
    }
    level.clear();
    for (const auto& [pos, c] : below) level.push_back(c);
  }
  return true;
}

// The builder's sibling order (PackedDagSettings::sibling_order) puts the once-referenced
// children of a node next to each other in the level below; the frequency order alone (sorted by
// references per bit, so by size among them) does not. Both give the same DAG and answers.
RC_GTEST_PROP(PackedDag, SiblingOrderKeepsOnceReferencedChildrenTogether, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(4, 8);
  const auto count = *rc::gen::inRange<std::size_t>(1, 1500);
  const auto seed = *rc::gen::arbitrary<std::uint64_t>();
  const VoxelSet set = test::random_set(levels, count, 0, seed);
  auto dag = Dag::build(set, {});
  RC_ASSERT(dag.has_value());
  for (bool mirrors : {false, true}) {
    auto sib = PackedDag::from_dag(*dag, {.mirrors = mirrors});
    auto freq = PackedDag::from_dag(*dag, {.mirrors = mirrors, .sibling_order = false});
    RC_ASSERT(sib.has_value() && freq.has_value());
    RC_ASSERT(sib->validate().has_value());
    RC_ASSERT(once_referenced_children_adjacent(*sib));
    RC_ASSERT(sib->nodes_per_level() == freq->nodes_per_level());
    check_same(PackedView(*sib), CountsView(*dag), seed);
  }
}

TEST(PackedDag, FrequencyOrderAloneScattersSiblings) {
  // A fixed set where the size-sorted frequency order separates some parent's once-referenced
  // children (so the check above can fail), and the sibling order does not.
  const VoxelSet set = test::random_set(7, 3000, 0, 12345);
  auto dag = Dag::build(set, {});
  ASSERT_TRUE(dag.has_value());
  auto sib = PackedDag::from_dag(*dag, {.mirrors = true});
  auto freq = PackedDag::from_dag(*dag, {.mirrors = true, .sibling_order = false});
  ASSERT_TRUE(sib.has_value() && freq.has_value());
  EXPECT_TRUE(once_referenced_children_adjacent(*sib));
  EXPECT_FALSE(once_referenced_children_adjacent(*freq));
}

RC_GTEST_PROP(PackedDag, VariantsMatchPlainAndNaiveCounts, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 7);
  const auto count = *rc::gen::inRange<std::size_t>(0, 600);
  const auto kind = *rc::gen::inRange<int>(0, 3);
  const auto seed = *rc::gen::arbitrary<std::uint64_t>();
  check_set(test::random_set(levels, count, kind, seed), seed);
}

// Sets built from mirror images, where the ssvdag must merge (fewer nodes than the plain DAG).
RC_GTEST_PROP(PackedDag, MirroredSetsMergeAndMatch, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 6);
  const auto count = *rc::gen::inRange<std::size_t>(1, 200);
  const auto seed = *rc::gen::arbitrary<std::uint64_t>();
  check_set(mirrored_set(levels, count, seed), seed);
}

TEST(PackedDag, MirrorImagesShareOneNode) {
  // An asymmetric 8^3 shape and its x-mirror side by side: one class at level 1.
  VoxelSet v;
  v.levels = 4;
  const std::uint32_t pts[][3] = {{0, 0, 0}, {1, 0, 0}, {2, 1, 0}, {5, 6, 7}, {3, 3, 1}, {7, 2, 4}};
  for (const auto& p : pts) {
    v.add(p[0], p[1], p[2], Rgb8{1, 2, 3});
    v.add(15 - p[0], p[1], p[2], Rgb8{4, 5, 6});
  }
  ASSERT_TRUE(v.normalize(DuplicateRule::kLast));
  auto dag = Dag::build(v, {});
  ASSERT_TRUE(dag);
  auto packed = PackedDag::from_dag(*dag);
  ASSERT_TRUE(packed);
  EXPECT_EQ(dag->nodes_per_level()[1], 2u);
  EXPECT_EQ(packed->nodes_per_level()[1], 1u);
  EXPECT_EQ(packed->nodes_per_level(), test::naive_mirror_nodes_per_level(v));
  std::vector<std::pair<std::uint64_t, std::uint64_t>> a, b;
  dag->for_each_voxel([&](std::uint64_t c, std::uint64_t s) { a.emplace_back(c, s); });
  for_each_voxel(PackedView(*packed),
                 [&](std::uint64_t c, std::uint64_t s) { b.emplace_back(c, s); });
  EXPECT_EQ(a, b);
}

TEST(PackedDag, MirrorFunctionsMatchTheirDefinition) {
  std::mt19937_64 rng(5);
  for (int t = 0; t < 200; ++t) {
    const std::uint64_t b = rng() & rng();
    const auto mask = static_cast<std::uint32_t>(rng() & 0xff);
    for (std::uint32_t m = 0; m < 8; ++m) {
      std::uint64_t want = 0;
      for (std::uint32_t i = 0; i < 64; ++i) want |= ((b >> (i ^ (m | m << 3))) & 1) << i;
      EXPECT_EQ(mirror::brick(b, m), want);
      EXPECT_EQ(mirror::detail::brick_by_swaps(b, m), want);  // the portable form
      EXPECT_EQ(mirror::brick(mirror::brick(b, m), m), b);
      std::uint32_t cm = 0;
      for (std::uint32_t c = 0; c < 8; ++c) cm |= ((mask >> (c ^ m)) & 1) << c;
      EXPECT_EQ(mirror::child_mask(mask, m), cm);
    }
  }
  // Brick voxel (x, y, z) mirrored along x lands on (3 - x, y, z).
  const std::uint64_t one = 1ull << morton_encode3(1, 2, 3);
  EXPECT_EQ(mirror::brick(one, 1), 1ull << morton_encode3(2, 2, 3));
  EXPECT_EQ(mirror::brick(one, 6), 1ull << morton_encode3(1, 1, 0));
  static_assert(mirror::brick(1ull << 0, 7) == 1ull << 63);  // constant evaluation
}

TEST(PackedDag, EmptyAndSingleBrick) {
  for (std::uint32_t levels : {2u, 5u}) {
    VoxelSet v;
    v.levels = levels;
    auto empty = Dag::build(v, {});
    ASSERT_TRUE(empty);
    auto pe = PackedDag::from_dag(*empty);
    ASSERT_TRUE(pe);
    EXPECT_TRUE(pe->validate());
    EXPECT_FALSE(voxel_index(PackedView(*pe), 0, 0, 0).has_value());
    v.add(3, 0, 1, Rgb8{});
    v.add(1, 2, 0, Rgb8{});
    ASSERT_TRUE(v.normalize(DuplicateRule::kLast));
    auto dag = Dag::build(v, {});
    ASSERT_TRUE(dag);
    auto p = PackedDag::from_dag(*dag);
    ASSERT_TRUE(p);
    EXPECT_EQ(voxel_index(PackedView(*p), 3, 0, 1), dag->voxel_index(3, 0, 1));
    EXPECT_EQ(voxel_index(PackedView(*p), 1, 2, 0), dag->voxel_index(1, 2, 0));
    EXPECT_FALSE(voxel_index(PackedView(*p), 0, 0, 0).has_value());
  }
}

TEST(PackedDag, ValidateRejectsCorruption) {
  const VoxelSet v = test::random_set(6, 500, 0, 3);
  auto dag = Dag::build(v, {});
  ASSERT_TRUE(dag);
  auto packed = PackedDag::from_dag(*dag);
  ASSERT_TRUE(packed);
  const PackedDagParts good = packed->parts();
  auto expect_corrupt = [](PackedDagParts p, const char* what) {
    auto r = PackedDag::from_parts(std::move(p));
    ASSERT_FALSE(r) << what;
    EXPECT_EQ(r.error().code, ErrorCode::kCorrupt) << what;
    EXPECT_NE(r.error().message.find("packed dag"), std::string::npos) << r.error().message;
  };
  {  // the root's count (its level's base: the root level's count field has 0 bits)
    PackedDagParts p = good;
    p.count_base[0] ^= 1;
    expect_corrupt(p, "root count");
  }
  {  // a reference format the tags name but the level does not have
    PackedDagParts p = good;
    p.tag_bits[0] = 3;
    expect_corrupt(p, "tag bits");
  }
  {  // a pointer of the root beyond the next level
    PackedDagParts p = good;
    p.tag_bits[0] = 0;
    p.ref_formats[0] = {static_cast<std::uint8_t>(1 | kRefMirror), 0, 0, 0};
    expect_corrupt(p, "pointer width");
  }
  {
    PackedDagParts p = good;
    p.level_nodes[1] += 1;
    expect_corrupt(p, "node count");
  }
  {
    PackedDagParts p = good;
    p.bricks[0] = 0;
    expect_corrupt(p, "empty brick");
  }
  {
    PackedDagParts p = good;
    p.bits.pop_back();
    expect_corrupt(p, "stream size");
  }
  {
    PackedDagParts p = good;
    p.count_bits[2] = 65;
    expect_corrupt(p, "width");
  }
  {
    PackedDagParts p = good;
    p.level_start[1] += 1;
    expect_corrupt(p, "level start");
  }
  {
    PackedDagParts p = good;
    p.node_align[1] = kMaxNodeAlign + 1;
    expect_corrupt(p, "node alignment too large");
  }
  {
    PackedDagParts p = good;
    p.count_short[1] = static_cast<std::uint8_t>(p.count_bits[1] + 1);
    expect_corrupt(p, "short count width above the count width");
  }
  {
    PackedDagParts p = good;
    p.node_align[0] = 1;
    expect_corrupt(p, "root level aligned");
  }
  {  // every level aligned to 8 bits: a set padding bit, and an offset off the alignment
    auto aligned = PackedDag::from_dag(*dag, {.node_align = 3});
    ASSERT_TRUE(aligned);
    const PackedDagParts a = aligned->parts();
    const std::uint64_t pad_bit = test::first_padding_bit(a);
    ASSERT_NE(pad_bit, ~std::uint64_t{0}) << "no padding in an 8-bit aligned layout";
    PackedDagParts p = a;
    p.bits[pad_bit / 64] ^= 1ull << (pad_bit % 64);
    expect_corrupt(p, "padding bit");
    p = a;
    p.node_align[1] = 2;  // the references now land between the level's nodes
    expect_corrupt(p, "alignment of the references");
  }
  // Any single bit flip of the node stream is caught or leaves a DAG that validates and answers
  // without reading out of bounds.
  for (std::uint64_t bit = 0; bit < good.bit_count; bit += 7) {
    PackedDagParts p = good;
    p.bits[bit / 64] ^= 1ull << (bit % 64);
    auto r = PackedDag::from_parts(std::move(p));
    if (r) for_each_voxel(PackedView(*r), [](std::uint64_t, std::uint64_t) {});
  }
  EXPECT_TRUE(PackedDag::from_parts(good));
}

TEST(PackedDag, DvarDecoderRejectsBadSections) {
  const VoxelSet v = test::random_set(6, 400, 1, 9);
  DagBuildSettings s;
  s.mips = true;
  auto dag = Dag::build(v, s);
  ASSERT_TRUE(dag);
  auto packed = PackedDag::from_dag(*dag);
  ASSERT_TRUE(packed);
  const std::vector<std::uint8_t> good = encode_dvar(*packed);
  ASSERT_TRUE(decode_dvar(good, "f.vdag", 100));
  // Every truncation fails with an error naming the file, never a crash.
  for (std::size_t n = 0; n < good.size(); n += 3) {
    auto r = decode_dvar(std::span(good.data(), n), "f.vdag", 100);
    ASSERT_FALSE(r) << n;
    EXPECT_EQ(r.error().file, "f.vdag");
    EXPECT_GE(r.error().offset, 100);
  }
  auto with = [&](std::size_t at, std::uint8_t value) {
    std::vector<std::uint8_t> b = good;
    b[at] = value;
    return decode_dvar(b, "f.vdag", 0);
  };
  EXPECT_EQ(with(0, 5).error().code, ErrorCode::kUnsupported);  // section version
  EXPECT_FALSE(with(0, 1));  // version 4 bytes read as version 1: rejected
  EXPECT_FALSE(with(0, 2));  // or as version 2 (one small field fewer per level)
  EXPECT_EQ(with(4, 7).error().code, ErrorCode::kUnsupported);   // variant
  EXPECT_EQ(with(8, 40).error().code, ErrorCode::kCorrupt);      // levels
  EXPECT_EQ(with(12, 3).error().code, ErrorCode::kUnsupported);  // flags
  EXPECT_EQ(with(36, 1).error().code, ErrorCode::kCorrupt);      // reserved
  EXPECT_EQ(with(32, 9).error().code, ErrorCode::kCorrupt);      // root mirror bits
  EXPECT_EQ(with(47, 0x40).error().code, ErrorCode::kTooLarge);  // bit_count
  auto msg = with(24, good[24] ^ 1);                             // slot count
  ASSERT_FALSE(msg);
  EXPECT_NE(msg.error().message.find("DVAR"), std::string::npos) << msg.error().message;
  // Every single byte flip is caught or leaves a valid DAG.
  for (std::size_t i = 0; i < good.size(); ++i) {
    auto r = with(i, static_cast<std::uint8_t>(good[i] ^ 0x5a));
    if (r) for_each_voxel(PackedView(*r), [](std::uint64_t, std::uint64_t) {});
  }
}

// A real scene, leaf colors and mips: same voxels and color indices as the plain DAG.
TEST(PackedDag, RealSceneMatchesPlain) {
  const std::filesystem::path file =
      std::filesystem::path(VOXDAG_SHARED_DATA) / "vox/mmmm/obj_house3.vox";
  if (!std::filesystem::exists(file)) GTEST_SKIP() << "no " << file;
  auto v = import_file(file, {});
  ASSERT_TRUE(v);
  for (bool mips : {false, true}) {
    DagBuildSettings s;
    s.mips = mips;
    auto dag = Dag::build(*v, s);
    ASSERT_TRUE(dag);
    auto packed = PackedDag::from_dag(*dag);
    ASSERT_TRUE(packed);
    ASSERT_TRUE(packed->validate());
    EXPECT_LT(packed->node_count(), dag->node_count());
    EXPECT_LT(packed->byte_size(), dag->byte_size());
    EXPECT_NO_THROW(check_same(PackedView(*packed), CountsView(*dag), 1)) << "mips " << mips;
    // The frequency layout is smaller than DVAR v1's one-format layout of the same nodes.
    auto v1 = PackedDag::from_dag(*dag, {.mirrors = true,
                                         .frequency = false,
                                         .count_base = false,
                                         .derived_counts = false,
                                         .node_align = 0});
    ASSERT_TRUE(v1);
    EXPECT_EQ(v1->nodes_per_level(), packed->nodes_per_level());
    EXPECT_LT(packed->byte_size(), v1->byte_size());
    // Short counts (DVAR v4): some level takes a short width, and its counts get smaller than
    // with one width per level (the same nodes, alignment fixed so only the counts differ).
    auto one = PackedDag::from_dag(*dag, {.short_counts = false, .node_align = 0});
    auto two = PackedDag::from_dag(*dag, {.node_align = 0});
    ASSERT_TRUE(one && two);
    const auto& tp = two->parts();
    bool any_short = false;
    for (std::size_t d = 0; d < tp.count_bits.size(); ++d)
      any_short |= tp.count_short[d] < tp.count_bits[d];
    EXPECT_TRUE(any_short);
    EXPECT_LT(two->breakdown().counts, one->breakdown().counts);
    EXPECT_NO_THROW(check_same(PackedView(*two), CountsView(*dag), 1)) << "mips " << mips;
  }
}

}  // namespace
}  // namespace voxdag
