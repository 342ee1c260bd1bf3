// lookup_colors and VoxelCursor (voxdag/batch.hpp) against the one-point queries and
// Dag::for_each_voxel, on random scenes of every index variant, color mode and a lossy codec.
#include <random>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "random_voxels.hpp"
#include "voxdag/batch.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {
namespace {

using test::random_set;

Scene make_scene(const VoxelSet& v, IndexVariant index, bool mips, const std::string& codec) {
  BuildSettings s;
  s.index = index;
  s.mips = mips;
  s.codec = codec;
  auto contents = build_contents(v, s, "test");
  EXPECT_TRUE(contents) << contents.error().to_string();
  auto scene = Scene::from_contents(std::move(*contents));
  EXPECT_TRUE(scene) << scene.error().to_string();
  return std::move(*scene);
}

// Every voxel as for_each_voxel gives it: coordinates and decoded color.
struct Expected {
  std::vector<std::uint32_t> xyz;
  std::vector<Rgb8> colors;
};
Expected oracle(const Scene& scene) {
  Expected e;
  scene.dag().for_each_voxel([&](std::uint64_t code, std::uint64_t slot) {
    const Coord3 c = morton_decode3(code);
    e.xyz.insert(e.xyz.end(), {c.x, c.y, c.z});
    e.colors.push_back(scene.colors().at(slot));
  });
  return e;
}

RC_GTEST_PROP(VoxelCursor, PiecesConcatenateToForEachVoxel, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 9);
  const auto count = *rc::gen::inRange<std::size_t>(0, 3000);
  const int kind = *rc::gen::inRange(0, 3);
  const auto index = *rc::gen::element(IndexVariant::kCounts, IndexVariant::kPrefix);
  const bool mips = *rc::gen::arbitrary<bool>();
  const auto codec = *rc::gen::element<std::string>("raw", "vbr:threshold=0.05", "bc1");
  const VoxelSet v = random_set(levels, count, kind, *rc::gen::arbitrary<std::uint64_t>());
  const Scene scene = make_scene(v, index, mips, codec);
  const Expected want = oracle(scene);
  RC_ASSERT(want.colors.size() == v.size());

  // Pieces of random sizes; some ask for coordinates only or colors only.
  const auto seed = *rc::gen::arbitrary<std::uint64_t>();
  std::mt19937_64 rng(seed);
  VoxelCursor cursor(scene);
  std::vector<std::uint32_t> xyz;
  std::vector<Rgb8> colors;
  std::size_t at = 0;
  while (true) {
    const std::size_t max = std::uniform_int_distribution<std::size_t>(1, 700)(rng);
    const int what = std::uniform_int_distribution<int>(0, 2)(rng);  // both, xyz, colors
    std::vector<std::uint32_t> px(what != 2 ? 3 * max : 0);
    std::vector<Rgb8> pc(what != 1 ? max : 0);
    RC_ASSERT(cursor.remaining() == v.size() - at);
    const std::size_t n = cursor.next(max, px, pc);
    RC_ASSERT(n == std::min<std::size_t>(max, v.size() - at));
    if (n == 0) break;
    for (std::size_t i = 0; i < n; ++i) {
      if (what != 2) {
        for (int a = 0; a < 3; ++a) RC_ASSERT(px[3 * i + a] == want.xyz[3 * (at + i) + a]);
      }
      if (what != 1) RC_ASSERT(pc[i] == want.colors[at + i]);
    }
    at += n;
    RC_ASSERT(cursor.position() == at);
  }
  RC_ASSERT(at == v.size());
  RC_ASSERT(cursor.next(10, xyz, colors) == 0u);
}

RC_GTEST_PROP(LookupColors, AgreesWithPointQueries, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 8);
  const auto count = *rc::gen::inRange<std::size_t>(1, 2000);
  const auto index = *rc::gen::element(IndexVariant::kCounts, IndexVariant::kPrefix);
  const bool mips = *rc::gen::arbitrary<bool>();
  const VoxelSet v = random_set(levels, count, 1, *rc::gen::arbitrary<std::uint64_t>());
  const Scene scene = make_scene(v, index, mips, "raw");
  const std::uint32_t level = mips ? *rc::gen::inRange<std::uint32_t>(0, levels + 1) : levels;
  const std::int64_t n = std::int64_t{1} << level;
  // Cells inside the grid, the grid's voxels and cells outside (negative, >= 2^level).
  std::mt19937_64 rng(*rc::gen::arbitrary<std::uint64_t>());
  std::uniform_int_distribution<std::int64_t> coord(-3, n + 2);
  std::vector<std::int64_t> xyz;
  for (int i = 0; i < 500; ++i) xyz.push_back(coord(rng));
  for (std::size_t i = 0; i < v.size(); i += 7) {
    const Coord3 c = morton_decode3(v.codes[i]);
    const std::uint32_t shift = levels - level;
    xyz.insert(xyz.end(), {c.x >> shift, c.y >> shift, c.z >> shift});
  }
  while (xyz.size() % 3) xyz.push_back(0);
  const std::size_t cells = xyz.size() / 3;
  std::vector<Rgb8> colors(cells, Rgb8{1, 2, 3});
  std::vector<std::uint8_t> occupied(cells, 7), occupied_only(cells, 7);
  auto found = lookup_colors(scene, std::span<const std::int64_t>(xyz), level, colors, occupied);
  RC_ASSERT(found.has_value());
  auto found2 = lookup_colors(scene, std::span<const std::int64_t>(xyz), level, {}, occupied_only);
  RC_ASSERT(found2.has_value());
  RC_ASSERT(occupied_only == occupied);
  std::vector<std::int32_t> xyz32(xyz.begin(), xyz.end());
  std::vector<Rgb8> colors32(cells);
  std::vector<std::uint8_t> occupied32(cells);
  auto found3 =
      lookup_colors(scene, std::span<const std::int32_t>(xyz32), level, colors32, occupied32);
  RC_ASSERT(found3.has_value());
  RC_ASSERT(colors32 == colors);
  RC_ASSERT(occupied32 == occupied);
  std::uint64_t expect_found = 0;
  for (std::size_t i = 0; i < cells; ++i) {
    const std::int64_t x = xyz[3 * i], y = xyz[3 * i + 1], z = xyz[3 * i + 2];
    std::optional<Rgb8> want;
    if (x >= 0 && y >= 0 && z >= 0 && x < n && y < n && z < n) {
      const auto ux = static_cast<std::uint32_t>(x), uy = static_cast<std::uint32_t>(y),
                 uz = static_cast<std::uint32_t>(z);
      want = level == levels ? scene.color(ux, uy, uz) : scene.node_color(level, ux, uy, uz);
    }
    RC_ASSERT(occupied[i] == (want ? 1 : 0));
    RC_ASSERT(colors[i] == want.value_or(Rgb8{0, 0, 0}));
    expect_found += want.has_value();
  }
  RC_ASSERT(*found == expect_found);
  RC_ASSERT(*found2 == expect_found);
}

TEST(LookupColors, RejectsBadSizesAndLevels) {
  const VoxelSet v = random_set(4, 50, 0, 1);
  const Scene leaf = make_scene(v, IndexVariant::kCounts, false, "raw");
  std::vector<std::int64_t> xyz(6, 1);
  std::vector<Rgb8> colors(2);
  std::vector<std::uint8_t> occupied(2);
  std::span<const std::int64_t> c(xyz);
  EXPECT_TRUE(lookup_colors(leaf, c, std::nullopt, colors, occupied));
  EXPECT_TRUE(lookup_colors(leaf, c, 4u, colors, occupied));
  std::vector<std::uint8_t> wrong(3);
  EXPECT_EQ(lookup_colors(leaf, c, std::nullopt, colors, wrong).error().code,
            ErrorCode::kInvalidArgument);
  std::vector<Rgb8> few(1);
  EXPECT_EQ(lookup_colors(leaf, c, std::nullopt, few, occupied).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(lookup_colors(leaf, c, 5u, colors, occupied).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(lookup_colors(leaf, c, 3u, colors, occupied).error().code,
            ErrorCode::kInvalidArgument);  // inner level without mips
  const Scene mips = make_scene(v, IndexVariant::kCounts, true, "raw");
  EXPECT_TRUE(lookup_colors(mips, c, 0u, colors, occupied));
  EXPECT_EQ(occupied[0], 0);  // (1, 1, 1) is outside the 1-cell root grid
}

TEST(VoxelCursor, EmptyScene) {
  VoxelSet v;
  v.levels = 5;
  const Scene scene = make_scene(v, IndexVariant::kPrefix, true, "raw");
  VoxelCursor cursor(scene);
  std::vector<std::uint32_t> xyz(30);
  std::vector<Rgb8> colors(10);
  EXPECT_EQ(cursor.remaining(), 0u);
  EXPECT_EQ(cursor.next(10, xyz, colors), 0u);
}

}  // namespace
}  // namespace voxdag
