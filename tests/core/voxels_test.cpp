#include <gtest/gtest.h>

#include "voxdag/voxels.hpp"

namespace voxdag {
namespace {

TEST(VoxelSet, NormalizeSortsAndKeepsLastDuplicate) {
  VoxelSet v;
  v.levels = 3;
  v.add(1, 0, 0, {1, 1, 1});
  v.add(0, 0, 0, {2, 2, 2});
  v.add(1, 0, 0, {3, 3, 3});
  ASSERT_TRUE(v.normalize(DuplicateRule::kLast));
  EXPECT_EQ(v.codes, (std::vector<std::uint64_t>{0, 1}));
  EXPECT_EQ(v.colors[1], (Rgb8{3, 3, 3}));
  EXPECT_TRUE(v.is_normalized());
}

TEST(VoxelSet, NormalizeAveragesDuplicates) {
  VoxelSet v;
  v.levels = 2;
  v.add(3, 3, 3, {0, 0, 0});
  v.add(3, 3, 3, {255, 255, 255});
  ASSERT_TRUE(v.normalize(DuplicateRule::kAverage));
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v.colors[0], (Rgb8{188, 188, 188}));
}

TEST(VoxelSet, NormalizeRejectsOutOfGrid) {
  VoxelSet v;
  v.levels = 2;
  v.add(4, 0, 0, {});
  auto r = v.normalize(DuplicateRule::kLast);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kCorrupt);
  EXPECT_NE(r.error().message.find("(4, 0, 0)"), std::string::npos);
}

TEST(VoxelSet, LevelsForExtent) {
  EXPECT_EQ(*levels_for_extent(1), 2u);
  EXPECT_EQ(*levels_for_extent(4), 2u);
  EXPECT_EQ(*levels_for_extent(5), 3u);
  EXPECT_EQ(*levels_for_extent(1u << 20), 20u);
  EXPECT_EQ(levels_for_extent((1u << 20) + 1).error().code, ErrorCode::kTooLarge);
}

TEST(Error, ToStringNamesFileOffsetAndCode) {
  Error e{ErrorCode::kTruncated, "chunk XYZI runs past the end", "a.vox", 120};
  EXPECT_EQ(e.to_string(), "a.vox: at byte 120: chunk XYZI runs past the end [truncated]");
}

}  // namespace
}  // namespace voxdag
