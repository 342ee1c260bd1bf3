#include <gtest/gtest.h>

#include "voxdag/codec.hpp"

namespace voxdag {
namespace {

TEST(ColorStream, MipsArePreOrderMeans) {
  // 4^3 grid (one brick): voxels 0 and 1 share sub-cube 0; voxel 8 is in sub-cube 1.
  VoxelSet v;
  v.levels = 2;
  v.codes = {0, 1, 8};
  v.colors = {{255, 0, 0}, {0, 0, 255}, {0, 255, 0}};
  const auto s = build_color_stream(v, true);
  // root, sub-cube 0, voxel 0, voxel 1, sub-cube 1, voxel 8.
  ASSERT_EQ(s.size(), 6u);
  EXPECT_EQ(s[2], v.colors[0]);
  EXPECT_EQ(s[3], v.colors[1]);
  EXPECT_EQ(s[5], v.colors[2]);
  EXPECT_EQ(s[4], v.colors[2]);
  EXPECT_EQ(s[1], (Rgb8{188, 0, 188}));
  EXPECT_EQ(s[0], (Rgb8{156, 156, 156}));
  EXPECT_EQ(build_color_stream(v, false), v.colors);
}

}  // namespace
}  // namespace voxdag
