// DAG builder and color index against the naive references, over random and structured sets.
#include <bit>
#include <memory>
#include <random>
#include <span>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "dag/dag_validate.hpp"
#include "dag/naive_dag.hpp"
#include "random_voxels.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/dag.hpp"

namespace voxdag {
namespace {

using test::random_set;

void check_against_naive(const VoxelSet& v, IndexVariant index, bool mips) {
  DagBuildSettings s;
  s.index = index;
  s.mips = mips;
  auto dag = Dag::build(v, s);
  RC_ASSERT(dag.has_value());
  RC_ASSERT(dag->validate().has_value());
  RC_ASSERT(dag->nodes_per_level() == test::naive_nodes_per_level(v));
  const test::NaiveSlots naive = test::naive_slots(v, mips);
  RC_ASSERT(dag->slot_count() == naive.colors.size());
  RC_ASSERT(dag->voxel_count() == v.size());
  const std::uint32_t L = v.levels;
  for (const auto& [key, slot] : naive.slot) {
    const auto [level, cell] = key;
    const Coord3 c = morton_decode3(cell);
    RC_ASSERT(dag->node_index(level, c.x, c.y, c.z) == std::optional<std::uint64_t>(slot));
  }
  // Cells absent from the naive tree report empty.
  std::mt19937_64 rng(v.size());
  for (int i = 0; i < 200; ++i) {
    const std::uint32_t level = static_cast<std::uint32_t>(rng() % (L + 1));
    const std::uint32_t n = 1u << level;
    const std::uint32_t x = rng() % n, y = rng() % n, z = rng() % n;
    const bool present = naive.slot.count({level, morton_encode3(x, y, z)}) > 0;
    const bool answerable = mips || level == L;
    RC_ASSERT(dag->node_index(level, x, y, z).has_value() == (present && answerable));
  }
  // The color stream agrees with the naive pre-order colors.
  RC_ASSERT(build_color_stream(v, mips) == naive.colors);
  // Traversal visits every voxel in Morton order with its slot.
  std::size_t i = 0;
  bool ok = true;
  dag->for_each_voxel([&](std::uint64_t code, std::uint64_t slot) {
    ok = ok && i < v.size() && code == v.codes[i] && naive.slot.at({L, code}) == slot;
    ++i;
  });
  RC_ASSERT(ok);
  RC_ASSERT(i == v.size());
  // voxel_codes of any slot range (leaf colors) are the voxels' codes in that range.
  if (!mips && !v.empty()) {
    for (int t = 0; t < 20; ++t) {
      const std::uint64_t first = rng() % v.size(), len = rng() % (v.size() - first + 1);
      std::vector<std::uint64_t> codes(len, ~std::uint64_t{0});
      dag->voxel_codes(first, codes);
      RC_ASSERT(std::equal(codes.begin(), codes.end(), v.codes.begin() + first));
    }
  }
  // Raw arrays survive from_parts.
  RC_ASSERT(Dag::from_parts(dag->parts()).has_value());
}

RC_GTEST_PROP(DagProperty, MatchesNaiveReference, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 8);
  const auto count = *rc::gen::inRange<std::size_t>(0, 1500);
  const auto kind = *rc::gen::inRange(0, 3);
  const auto seed = *rc::gen::arbitrary<std::uint64_t>();
  const VoxelSet v = random_set(levels, count, kind, seed);
  for (IndexVariant index : {IndexVariant::kCounts, IndexVariant::kPrefix}) {
    for (bool mips : {false, true}) check_against_naive(v, index, mips);
  }
}

// DagBuilder over chunks of 2^bits cells per axis (in Morton order, empty ones skipped).
Result<Dag> build_chunked(const VoxelSet& v, std::uint32_t bits, const DagBuildSettings& s) {
  auto b = DagBuilder::create(v.levels, bits, s);
  if (!b) return tl::unexpected(b.error());
  const std::uint32_t shift = 3 * bits;
  std::size_t i = 0;
  while (i < v.codes.size()) {
    const std::uint64_t chunk = shift < 64 ? v.codes[i] >> shift : 0;
    std::size_t j = i;
    while (j < v.codes.size() && (shift < 64 ? v.codes[j] >> shift : 0) == chunk) ++j;
    if (auto r = b->add_chunk(chunk, std::span(v.codes).subspan(i, j - i)); !r) {
      return tl::unexpected(r.error());
    }
    i = j;
  }
  return b->finish();
}

bool same_parts(const DagParts& a, const DagParts& b) {
  return a.levels == b.levels && a.index == b.index && a.mips == b.mips &&
         a.voxel_count == b.voxel_count && a.slot_count == b.slot_count &&
         a.level_nodes == b.level_nodes && a.level_starts == b.level_starts && a.words == b.words &&
         a.bricks == b.bricks && a.big_counts == b.big_counts;
}

RC_GTEST_PROP(DagProperty, ChunkedBuildEqualsOnePass, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 9);
  const auto count = *rc::gen::inRange<std::size_t>(0, 3000);
  const auto kind = *rc::gen::inRange(0, 3);
  const auto bits = *rc::gen::inRange<std::uint32_t>(2, levels + 1);
  const VoxelSet v = random_set(levels, count, kind, *rc::gen::arbitrary<std::uint64_t>());
  for (IndexVariant index : {IndexVariant::kCounts, IndexVariant::kPrefix}) {
    for (bool mips : {false, true}) {
      DagBuildSettings s;
      s.index = index;
      s.mips = mips;
      auto one = Dag::build(v, s);
      auto chunked = build_chunked(v, bits, s);
      RC_ASSERT(one.has_value() && chunked.has_value());
      RC_ASSERT(same_parts(one->parts(), chunked->parts()));
      RC_ASSERT(chunked->validate().has_value());
    }
  }
}

TEST(DagBuilder, RejectsBadChunks) {
  EXPECT_FALSE(DagBuilder::create(1, 1, {}));
  EXPECT_FALSE(DagBuilder::create(6, 1, {}));
  EXPECT_FALSE(DagBuilder::create(6, 7, {}));
  auto b = DagBuilder::create(6, 3, {});  // 8 chunks per axis of 8 cells
  ASSERT_TRUE(b);
  const std::uint64_t in5[] = {5ull << 9 | 1, 5ull << 9 | 7};
  EXPECT_TRUE(b->add_chunk(5, in5));
  EXPECT_EQ(b->add_chunk(5, in5).error().code, ErrorCode::kInvalidArgument);  // not increasing
  const std::uint64_t unsorted[] = {9ull << 9 | 7, 9ull << 9 | 1};
  EXPECT_EQ(b->add_chunk(9, unsorted).error().code, ErrorCode::kInvalidArgument);
  const std::uint64_t elsewhere[] = {11ull << 9 | 1};
  EXPECT_EQ(b->add_chunk(10, elsewhere).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(b->add_chunk(512, {}).error().code, ErrorCode::kInvalidArgument);  // outside grid
  EXPECT_TRUE(b->add_chunk(12, {}));                                           // empty: ignored
  EXPECT_EQ(b->voxel_count(), 2u);
  auto dag = b->finish();
  ASSERT_TRUE(dag);
  EXPECT_EQ(dag->voxel_count(), 2u);
  EXPECT_TRUE(dag->validate());
}

TEST(Dag, EmptySetGivesEmptyDag) {
  VoxelSet v;
  v.levels = 5;
  auto dag = Dag::build(v, {});
  ASSERT_TRUE(dag);
  EXPECT_TRUE(dag->empty());
  EXPECT_EQ(dag->node_count(), 0u);
  EXPECT_EQ(dag->nodes_per_level().size(), 4u);
  EXPECT_FALSE(dag->voxel_index(0, 0, 0).has_value());
  EXPECT_TRUE(dag->validate());
}

TEST(Dag, RejectsUnnormalizedInput) {
  VoxelSet v;
  v.levels = 3;
  v.add(1, 1, 1, {});
  v.add(0, 0, 0, {});
  auto dag = Dag::build(v, {});
  ASSERT_FALSE(dag);
  EXPECT_EQ(dag.error().code, ErrorCode::kInvalidArgument);
}

TEST(Dag, IdenticalOctantsMergeToOneNodePerLevel) {
  // The same 2-voxel pattern in every 4^3 brick of a 32^3 grid: one distinct node per level.
  VoxelSet v;
  v.levels = 5;
  for (std::uint32_t bx = 0; bx < 32; bx += 4)
    for (std::uint32_t by = 0; by < 32; by += 4)
      for (std::uint32_t bz = 0; bz < 32; bz += 4) {
        v.add(bx, by, bz, {1, 2, 3});
        v.add(bx + 3, by + 3, bz + 3, {4, 5, 6});
      }
  ASSERT_TRUE(v.normalize(DuplicateRule::kLast));
  auto dag = Dag::build(v, {});
  ASSERT_TRUE(dag);
  EXPECT_EQ(dag->nodes_per_level(), (std::vector<std::uint64_t>{1, 1, 1, 1}));
  EXPECT_EQ(dag->bricks()[0], (1ull << 0) | (1ull << 63));
  // Root, 2 inner levels with 8 pointers each, and one brick.
  EXPECT_EQ(dag->byte_size(), 4u * 3 * 9 + 8);
  EXPECT_EQ(dag->voxel_index(31, 31, 31), std::optional<std::uint64_t>(v.size() - 1));
}

// A hand-made DAG of a completely full 2^L grid: one node per level, every mask full.
DagParts full_grid(std::uint32_t L, IndexVariant index, bool mips) {
  DagParts p;
  p.levels = L;
  p.index = index;
  p.mips = mips;
  p.voxel_count = 1ull << (3 * L);
  std::vector<std::uint64_t> v(L - 1);  // slots per level's node
  v[L - 2] = 64 + (mips ? 9 : 0);
  for (int d = static_cast<int>(L) - 3; d >= 0; --d) v[d] = 8 * v[d + 1] + (mips ? 1 : 0);
  p.slot_count = v[0];
  p.level_nodes.assign(L - 1, 1);
  p.bricks = {~0ull};
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    p.level_starts.push_back(p.words.size());
    const bool last = d + 3 == L;
    const auto next = [&]() -> std::uint32_t {
      if (last) return 0;
      const std::size_t here = p.words.size();
      return static_cast<std::uint32_t>(here + (index == IndexVariant::kPrefix
                                                    ? 1 + 8 * (v[d] > 0xFFFFFFFFull ? 3 : 2)
                                                    : 1 + (v[d] >= kCountEscape ? 1 : 0) + 8));
    }();
    if (index == IndexVariant::kCounts) {
      if (v[d] >= kCountEscape) {
        p.words.push_back(0xff | kCountEscape << 8);
        p.words.push_back(static_cast<std::uint32_t>(p.big_counts.size()));
        p.big_counts.push_back(v[d]);
      } else {
        p.words.push_back(0xff | static_cast<std::uint32_t>(v[d]) << 8);
      }
      for (int c = 0; c < 8; ++c) p.words.push_back(next);
    } else {
      const bool wide = v[d] > 0xFFFFFFFFull;
      p.words.push_back(0xff | (wide ? 1u << 8 : 0));
      for (std::uint64_t c = 0; c < 8; ++c) {
        const std::uint64_t pre = c * v[d + 1];
        p.words.push_back(next);
        p.words.push_back(static_cast<std::uint32_t>(pre));
        if (wide) p.words.push_back(static_cast<std::uint32_t>(pre >> 32));
      }
    }
  }
  return p;
}

TEST(Dag, HugeCountsEscapeAndWidePrefixes) {
  // 2^13 per axis: 2^39 voxels, so counts pass 2^24 (escape) and 2^32 (wide prefixes).
  const std::uint32_t L = 13;
  std::mt19937_64 rng(7);
  for (IndexVariant index : {IndexVariant::kCounts, IndexVariant::kPrefix}) {
    auto dag = Dag::from_parts(full_grid(L, index, false));
    ASSERT_TRUE(dag) << dag.error().to_string();
    if (index == IndexVariant::kCounts) {
      ASSERT_GE(dag->big_counts().size(), 2u);
      // Escaped counts must be used in word order: swapping two indices is rejected.
      DagParts swapped = dag->parts();
      std::swap(swapped.words[1], swapped.words[11]);  // escape words of levels 0 and 1
      std::swap(swapped.big_counts[0], swapped.big_counts[1]);
      auto r = Dag::from_parts(std::move(swapped));
      ASSERT_FALSE(r);
      EXPECT_NE(r.error().message.find("word order"), std::string::npos) << r.error().message;
    }
    for (int i = 0; i < 1000; ++i) {
      const std::uint32_t x = rng() % (1u << L), y = rng() % (1u << L), z = rng() % (1u << L);
      // In a full grid the leaf slot is the Morton code itself.
      ASSERT_EQ(dag->voxel_index(x, y, z), std::optional<std::uint64_t>(morton_encode3(x, y, z)));
    }
    auto mips = Dag::from_parts(full_grid(L, index, true));
    ASSERT_TRUE(mips) << mips.error().to_string();
    std::uint64_t nodes = 0;
    for (std::uint32_t d = 0; d <= L; ++d) nodes += 1ull << (3 * d);
    EXPECT_EQ(mips->slot_count(), nodes);
    // The last voxel is the last slot; the root's first child is slot 1.
    const std::uint32_t m = (1u << L) - 1;
    EXPECT_EQ(mips->voxel_index(m, m, m), std::optional<std::uint64_t>(nodes - 1));
    EXPECT_EQ(mips->node_index(1, 0, 0, 0), std::optional<std::uint64_t>(1));
  }
}

TEST(Dag, ValidateRejectsDamage) {
  VoxelSet v = random_set(6, 400, 0, 3);
  for (IndexVariant index : {IndexVariant::kCounts, IndexVariant::kPrefix}) {
    DagBuildSettings s;
    s.index = index;
    auto dag = Dag::build(v, s);
    ASSERT_TRUE(dag);
    const DagParts good = dag->parts();
    ASSERT_TRUE(Dag::from_parts(good));
    auto expect_corrupt = [](DagParts p, const char* what) {
      auto r = Dag::from_parts(std::move(p));
      ASSERT_FALSE(r) << what;
      EXPECT_EQ(r.error().code, ErrorCode::kCorrupt) << what;
    };
    DagParts p = good;
    p.words[1] += 1;  // root's first pointer off a node start
    expect_corrupt(p, "pointer");
    p = good;
    p.words[0] &= ~0xffu;  // root without children
    expect_corrupt(p, "mask");
    p = good;
    p.bricks.back() = 0;
    expect_corrupt(p, "empty brick");
    p = good;
    p.slot_count += 1;
    expect_corrupt(p, "slot count");
    p = good;
    p.level_nodes[1] += 1;
    expect_corrupt(p, "level nodes");
    p = good;
    p.level_starts[1] = p.words.size() + 5;
    expect_corrupt(p, "level start");
    p = good;
    p.words.pop_back();
    expect_corrupt(p, "truncated words");
    p = good;
    p.bricks.push_back(1);
    expect_corrupt(p, "extra brick");
    if (index == IndexVariant::kCounts) {
      p = good;
      p.words[0] += 1u << 8;  // root count off by one
      expect_corrupt(p, "count");
    } else {
      p = good;
      p.words[4] += 1;  // second child's prefix
      expect_corrupt(p, "prefix");
    }
  }
}

// The fast structural check (parallel, O(1) per pointer) gives the reference's verdict on every
// DAG, intact or damaged: random sets, every variant, 1 to 3 random edits of the raw arrays.
// Grids up to 2^13 per axis, so that some levels keep 64-bit sums (narrow_level: levels with
// more than 10 levels below them).
RC_GTEST_PROP(DagProperty, FastValidationAgreesWithReference, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 14);
  const auto count = *rc::gen::inRange<std::size_t>(1, levels > 8 ? 300 : 1500);
  const VoxelSet v =
      random_set(levels, count, *rc::gen::inRange(0, 3), *rc::gen::arbitrary<std::uint64_t>());
  DagBuildSettings s;
  s.index = *rc::gen::element(IndexVariant::kCounts, IndexVariant::kPrefix);
  s.mips = *rc::gen::arbitrary<bool>();
  auto dag = Dag::build(v, s);
  RC_ASSERT(dag.has_value());
  DagParts p = dag->parts();
  RC_ASSERT(dag_structure_holds(p));
  const int edits = *rc::gen::inRange(0, 4);
  for (int e = 0; e < edits; ++e) {
    const auto bit = *rc::gen::inRange(0, 32);
    const auto small = *rc::gen::inRange<std::uint64_t>(0, 16);
    switch (*rc::gen::inRange(0, 6)) {
      case 0:  // a word: flip one bit, or set it to a small value (a pointer near the start)
        if (!p.words.empty()) {
          auto& w = p.words[*rc::gen::inRange<std::size_t>(0, p.words.size())];
          w = *rc::gen::arbitrary<bool>() ? w ^ (1u << bit) : static_cast<std::uint32_t>(small);
        }
        break;
      case 1:
        if (!p.bricks.empty()) {
          p.bricks[*rc::gen::inRange<std::size_t>(0, p.bricks.size())] ^= 1ull << (2 * bit);
        }
        break;
      case 2:
        if (!p.big_counts.empty()) p.big_counts[0] += small;
        break;
      case 3:
        p.level_nodes[*rc::gen::inRange<std::size_t>(0, p.level_nodes.size())] += small % 3;
        break;
      case 4:
        if (!p.level_starts.empty()) {
          p.level_starts[*rc::gen::inRange<std::size_t>(0, p.level_starts.size())] ^= small;
        }
        break;
      default:
        p.slot_count += small % 2;
        break;
    }
  }
  const bool holds = dag_structure_holds(p);
  RC_TAG(holds ? "valid" : "damaged");
  RC_ASSERT(holds == dag_structure_reference(p).has_value());
}

// DagArray (dag_array.hpp): a borrowed array reads the owner's memory and keeps the owner alive
// through every copy; mutation makes a copy of its own and leaves the owner's elements alone.
TEST(DagArray, BorrowsSharesAndCopiesOnWrite) {
  auto memory = std::make_shared<std::vector<std::uint32_t>>(std::vector<std::uint32_t>{1, 2, 3});
  std::weak_ptr<const void> watch = memory;
  auto a = DagArray<std::uint32_t>::borrow(*memory, memory);
  memory.reset();  // the array keeps it alive
  EXPECT_FALSE(watch.expired());
  EXPECT_TRUE(a.borrowed());
  ASSERT_EQ(a.size(), 3u);
  EXPECT_EQ(std::as_const(a)[2], 3u);  // a const read: the non-const operator[] would copy
  EXPECT_TRUE(a.borrowed());
  const std::uint32_t* viewed = a.data();
  DagArray<std::uint32_t> b = a;  // a copy of the view, not of the elements
  EXPECT_TRUE(b.borrowed());
  EXPECT_EQ(b.data(), viewed);
  EXPECT_TRUE(a == b);
  b[0] = 7;  // copy on write
  EXPECT_FALSE(b.borrowed());
  EXPECT_NE(b.data(), viewed);
  EXPECT_EQ(std::as_const(a)[0], 1u);
  EXPECT_EQ(std::as_const(b)[0], 7u);
  EXPECT_FALSE(a == b);
  EXPECT_TRUE(b == DagArray<std::uint32_t>({7, 2, 3}));
  a = {};
  EXPECT_TRUE(watch.expired());  // the last view is gone: so is the owner
  DagArray<std::uint32_t> owned = std::vector<std::uint32_t>{4, 5};
  EXPECT_FALSE(owned.borrowed());
  owned.push_back(6);
  EXPECT_EQ(owned.back(), 6u);
  EXPECT_EQ(std::span<const std::uint32_t>(owned).size(), 3u);
}

TEST(Dag, PrefixVariantIsAboutTwiceTheSize) {
  VoxelSet v = random_set(7, 3000, 1, 11);
  DagBuildSettings counts, prefix;
  prefix.index = IndexVariant::kPrefix;
  auto a = Dag::build(v, counts), b = Dag::build(v, prefix);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->nodes_per_level(), b->nodes_per_level());
  EXPECT_GT(b->words().size(), a->words().size());
  EXPECT_LT(b->words().size(), 2 * a->words().size());
}

}  // namespace
}  // namespace voxdag
