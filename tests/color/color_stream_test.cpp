// The color stream: pre-order mip means, and the piecewise builder against one pass.
#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "voxdag/color_stream.hpp"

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

namespace voxdag {
namespace {

// Fed in random pieces, the builder gives exactly build_color_stream's stream.
RC_GTEST_PROP(ColorStream, BuilderInPiecesEqualsOnePass, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 7);
  const auto count = *rc::gen::inRange<std::size_t>(0, 2000);
  const std::uint32_t n = 1u << levels;
  VoxelSet v;
  v.levels = levels;
  for (std::size_t i = 0; i < count; ++i) {
    const auto c =
        *rc::gen::container<std::vector<std::uint8_t>>(3, rc::gen::arbitrary<std::uint8_t>());
    v.add(*rc::gen::inRange<std::uint32_t>(0, n), *rc::gen::inRange<std::uint32_t>(0, n),
          *rc::gen::inRange<std::uint32_t>(0, n), Rgb8{c[0], c[1], c[2]});
  }
  RC_ASSERT(v.normalize(DuplicateRule::kLast).has_value());
  for (bool mips : {false, true}) {
    ColorStreamBuilder b(levels, mips);
    std::size_t i = 0;
    while (i < v.size()) {
      const std::size_t piece = *rc::gen::inRange<std::size_t>(1, v.size() - i + 1);
      b.add(std::span(v.codes).subspan(i, piece), std::span(v.colors).subspan(i, piece));
      i += piece;
    }
    RC_ASSERT(b.finish() == build_color_stream(v, mips));
  }
}

}  // namespace
}  // namespace voxdag
