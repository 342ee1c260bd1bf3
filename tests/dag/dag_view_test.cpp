// The DagViews (CountsView, PrefixView) and the query templates over them (voxel_index,
// node_index, for_each_voxel) against the naive reference DAG, on random sets, both index
// variants, leaf colors and mips. The rapidcheck seed is fixed (unless RC_PARAMS is set) so a
// failure reproduces from the test name alone.
#include <bit>
#include <cstdlib>
#include <random>
#include <type_traits>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "dag/naive_dag.hpp"
#include "voxdag/dag_view.hpp"
#include "voxdag/morton.hpp"

namespace voxdag {
namespace {

// Runs before rapidcheck reads its configuration (on the first property).
const bool kFixedSeed = [] {
  if (!std::getenv("RC_PARAMS")) setenv("RC_PARAMS", "seed=20261217", 0);
  return true;
}();

VoxelSet random_set(std::uint32_t levels, std::size_t count, bool clustered, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  VoxelSet v;
  v.levels = levels;
  const std::uint32_t n = 1u << levels;
  for (std::size_t i = 0; i < count; ++i) {
    std::uint32_t x = rng() % n, y = rng() % n, z = rng() % n;
    if (clustered) x = (x / 4 + n / 3) % n, y = (y / 4 + n / 3) % n, z = (z / 4 + n / 3) % n;
    v.add(x, y, z, Rgb8{static_cast<std::uint8_t>(rng()), 0, 0});
  }
  EXPECT_TRUE(v.normalize(DuplicateRule::kLast).has_value());
  return v;
}

// Every query of `view` agrees with the naive slots of `v`.
template <DagView V>
void check_view(const V& view, const VoxelSet& v, const test::NaiveSlots& naive, bool mips) {
  const std::uint32_t L = v.levels;
  RC_ASSERT(view.levels() == L);
  RC_ASSERT(view.mips() == mips);
  RC_ASSERT(view.empty() == v.codes.empty());
  // Every node of the tree (every voxel without mips) at its naive slot.
  for (const auto& [key, slot] : naive.slot) {
    const auto [level, cell] = key;
    const Coord3 c = morton_decode3(cell);
    RC_ASSERT(node_index(view, level, c.x, c.y, c.z) == std::optional<std::uint64_t>(slot));
    if (level == L)
      RC_ASSERT(voxel_index(view, c.x, c.y, c.z) == std::optional<std::uint64_t>(slot));
  }
  // Cells present or not, inside and just outside the grid: all of them (and one row past the
  // last) for grids up to 16^3, else random ones.
  auto check_cell = [&](std::uint32_t level, std::uint32_t x, std::uint32_t y, std::uint32_t z) {
    const std::uint32_t n = 1u << level;
    const auto it = naive.slot.find({level, morton_encode3(x, y, z)});
    const bool present = x < n && y < n && z < n && it != naive.slot.end();
    const auto got = node_index(view, level, x, y, z);
    if (present && (mips || level == L)) {
      RC_ASSERT(got == std::optional<std::uint64_t>(it->second));
    } else {
      RC_ASSERT(!got.has_value());
    }
    if (level == L) RC_ASSERT(voxel_index(view, x, y, z) == got);
  };
  if (L <= 4) {
    for (std::uint32_t level = 0; level <= L; ++level) {
      const std::uint32_t n = 1u << level;
      for (std::uint32_t z = 0; z < n; ++z)
        for (std::uint32_t y = 0; y < n; ++y)
          for (std::uint32_t x = 0; x <= n; ++x) check_cell(level, x, y, z);
    }
  } else {
    std::mt19937_64 rng(v.size() * 31 + L);
    for (int i = 0; i < 300; ++i) {
      const auto level = static_cast<std::uint32_t>(rng() % (L + 1));
      const std::uint32_t n = 1u << level;
      check_cell(level, rng() % (n + 1), rng() % n, rng() % n);  // x may be n: outside
    }
  }
  RC_ASSERT(!node_index(view, L + 1, 0, 0, 0).has_value());
  // for_each_voxel: every voxel once, in Morton order, with its naive slot.
  std::size_t i = 0;
  bool ok = true;
  for_each_voxel(view, [&](std::uint64_t code, std::uint64_t slot) {
    ok = ok && i < v.size() && code == v.codes[i] && naive.slot.at({L, code}) == slot;
    ++i;
  });
  RC_ASSERT(ok);
  RC_ASSERT(i == v.size());
}

void check_set(const VoxelSet& v) {
  for (bool mips : {false, true}) {
    const test::NaiveSlots naive = test::naive_slots(v, mips);
    for (IndexVariant index : {IndexVariant::kCounts, IndexVariant::kPrefix}) {
      DagBuildSettings s;
      s.index = index;
      s.mips = mips;
      auto dag = Dag::build(v, s);
      RC_ASSERT(dag.has_value());
      if (index == IndexVariant::kCounts) {
        check_view(CountsView(*dag), v, naive, mips);
      } else {
        check_view(PrefixView(*dag), v, naive, mips);
      }
      // visit_view picks the view of the dag's variant.
      const bool prefix = visit_view(*dag, [](const auto& view) {
        return std::is_same_v<std::decay_t<decltype(view)>, PrefixView>;
      });
      RC_ASSERT(prefix == (index == IndexVariant::kPrefix));
    }
  }
}

RC_GTEST_PROP(DagView, ViewsMatchNaiveReference, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 8);
  const auto count = *rc::gen::inRange<std::size_t>(0, 1200);
  const auto clustered = *rc::gen::arbitrary<bool>();
  check_set(random_set(levels, count, clustered, *rc::gen::arbitrary<std::uint64_t>()));
}

// Small grids (4^3 to 16^3), where check_view tries every cell of every level.
RC_GTEST_PROP(DagView, ViewsMatchNaiveReferenceOnSmallGrids, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 5);
  const auto count = *rc::gen::inRange<std::size_t>(1, 64);
  check_set(random_set(levels, count, false, *rc::gen::arbitrary<std::uint64_t>()));
}

// The checker itself: a view whose slots_before is one too high past the first child must fail
// it (node_index) and so must one that skips a child (for_each_voxel, voxel_index).
struct OffByOneView : CountsView {
  using CountsView::CountsView;
  std::uint64_t slots_before(Node n, std::uint32_t depth, std::uint32_t rank) const {
    return CountsView::slots_before(n, depth, rank) + (rank > 0 ? 1 : 0);
  }
};
struct NoLastChildView : PrefixView {
  using PrefixView::PrefixView;
  std::uint32_t child_mask(Node n) const {
    const std::uint32_t m = PrefixView::child_mask(n);
    return std::popcount(m) > 1 ? m & ~(1u << (31 - std::countl_zero(m))) : m;
  }
};

TEST(DagView, CheckerCatchesBrokenViews) {
  const VoxelSet v = random_set(5, 400, false, 11);
  const test::NaiveSlots naive = test::naive_slots(v, false);
  DagBuildSettings s;
  auto counts = Dag::build(v, s);
  ASSERT_TRUE(counts);
  EXPECT_NO_THROW(check_view(CountsView(*counts), v, naive, false));
  EXPECT_ANY_THROW(check_view(OffByOneView(*counts), v, naive, false));
  s.index = IndexVariant::kPrefix;
  auto prefix = Dag::build(v, s);
  ASSERT_TRUE(prefix);
  EXPECT_NO_THROW(check_view(PrefixView(*prefix), v, naive, false));
  EXPECT_ANY_THROW(check_view(NoLastChildView(*prefix), v, naive, false));
}

TEST(DagView, EmptyDagAnswersNothing) {
  for (IndexVariant index : {IndexVariant::kCounts, IndexVariant::kPrefix}) {
    VoxelSet v;
    v.levels = 5;
    DagBuildSettings s;
    s.index = index;
    s.mips = true;
    auto dag = Dag::build(v, s);
    ASSERT_TRUE(dag);
    visit_view(*dag, [](const auto& view) {
      EXPECT_TRUE(view.empty());
      EXPECT_FALSE(voxel_index(view, 0, 0, 0).has_value());
      EXPECT_FALSE(node_index(view, 0, 0, 0, 0).has_value());
      int calls = 0;
      for_each_voxel(view, [&](std::uint64_t, std::uint64_t) { ++calls; });
      EXPECT_EQ(calls, 0);
    });
  }
}

}  // namespace
}  // namespace voxdag
