// Scene::lookup (what `voxdag query` prints) against the DAG's slots and the decoded colors;
// Scene::recode's returned quality against a compare of the decoded colors.
#include <cmath>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "voxdag/metrics.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {
namespace {

Scene demo_scene(bool mips, const char* codec) {
  BuildSettings s;
  s.mips = mips;
  s.codec = codec;
  auto c = build_contents(demo_voxels(5), s, "demo");
  EXPECT_TRUE(c) << c.error().to_string();
  auto scene = Scene::from_contents(std::move(*c));
  EXPECT_TRUE(scene) << scene.error().to_string();
  return std::move(*scene);
}

// Every cell of every level: the slot node_index gives and that slot's decoded color.
TEST(SceneLookup, EveryCellMatchesTheSlotsAndTheDecodedColors) {
  const Scene scene = demo_scene(true, "bc1");
  const std::vector<Rgb8> colors = scene.decoded_colors();
  const Dag& dag = scene.dag();
  std::uint64_t hits = 0;
  for (std::uint32_t level = 0; level <= 4; ++level) {  // 16^3 cells at most: every cell
    const std::uint32_t cells = 1u << level;
    for (std::uint32_t z = 0; z < cells; ++z)
      for (std::uint32_t y = 0; y < cells; ++y)
        for (std::uint32_t x = 0; x < cells; ++x) {
          const auto hit = scene.lookup(level, x, y, z);
          ASSERT_TRUE(hit) << hit.error().to_string();
          const auto slot = dag.node_index(level, x, y, z);
          ASSERT_EQ(hit->has_value(), slot.has_value());
          if (!slot) continue;
          EXPECT_EQ((*hit)->slot, *slot);
          EXPECT_EQ((*hit)->color, colors[*slot]);
          EXPECT_EQ(scene.node_color(level, x, y, z), colors[*slot]);
          ++hits;
        }
  }
  EXPECT_GT(hits, 100u);
  // The voxel level agrees with Scene::color.
  dag.for_each_voxel([&](std::uint64_t code, std::uint64_t slot) {
    const auto [x, y, z] = morton_decode3(code);
    const auto hit = scene.lookup(dag.levels(), x, y, z);
    ASSERT_TRUE(hit && *hit);
    EXPECT_EQ((*hit)->slot, slot);
    EXPECT_EQ(scene.color(x, y, z), (*hit)->color);
  });
}

TEST(SceneLookup, RefusesLevelsAndCellsItCannotAnswer) {
  const Scene leaf = demo_scene(false, "raw");
  const std::uint32_t levels = leaf.dag().levels();
  const auto past = leaf.lookup(levels + 1, 0, 0, 0);
  ASSERT_FALSE(past);
  EXPECT_EQ(past.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(past.error().message.find("is past the voxel level"), std::string::npos);
  const auto inner = leaf.lookup(2, 0, 0, 0);
  ASSERT_FALSE(inner);
  EXPECT_NE(inner.error().message.find("--mips"), std::string::npos);
  EXPECT_FALSE(leaf.node_color(2, 0, 0, 0));
  const auto outside = leaf.lookup(levels, 1u << levels, 0, 0);
  ASSERT_FALSE(outside);
  EXPECT_EQ(outside.error().message,
            fmt::format("({}, 0, 0) is outside the grid: level {} has {}^3 cells, coordinates 0-{}",
                        1u << levels, levels, 1u << levels, (1u << levels) - 1));
  EXPECT_FALSE(leaf.color(1u << levels, 0, 0));
}

// The quality recode returns is what its META records and what a whole-stream compare of the
// decoded colors gives (up to the summation order of the block-by-block figures).
TEST(SceneRecode, ReturnsTheQualityItRecords) {
  const Scene raw = demo_scene(false, "raw");
  auto recoded = raw.recode("bc1");
  ASSERT_TRUE(recoded) << recoded.error().to_string();
  const VdagMetadata meta = metadata_from_json(recoded->contents.metadata_json);
  ASSERT_TRUE(meta.color_quality && meta.color_quality->error);
  ASSERT_TRUE(recoded->quality.error);
  EXPECT_EQ(recoded->quality.reference, "exact");
  EXPECT_EQ(meta.color_quality->error->mse, recoded->quality.error->mse);
  auto after = Scene::from_contents(std::move(recoded->contents));
  ASSERT_TRUE(after);
  const auto whole = compare_colors(raw.decoded_colors(), after->decoded_colors());
  ASSERT_TRUE(whole);
  const ColorErrorStats& q = *recoded->quality.error;
  EXPECT_NEAR(q.mse, whole->mse, 1e-9 * whole->mse);
  EXPECT_NEAR(q.rgb_psnr, whole->rgb_psnr, 1e-9);
  EXPECT_NEAR(q.y_psnr, whole->y_psnr, 1e-6);
  EXPECT_EQ(q.max_abs_error, whole->max_abs_error);
  EXPECT_EQ(q.max_euclidean_error, whole->max_euclidean_error);
}

}  // namespace
}  // namespace voxdag
