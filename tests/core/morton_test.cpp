#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "voxdag/srgb.hpp"
#include "voxdag/morton.hpp"

namespace voxdag {
namespace {

// Bit-by-bit reference interleaving.
std::uint64_t naive_encode3(std::uint32_t x, std::uint32_t y, std::uint32_t z) {
  std::uint64_t code = 0;
  for (int i = 0; i < 21; ++i) {
    code |= static_cast<std::uint64_t>((x >> i) & 1) << (3 * i);
    code |= static_cast<std::uint64_t>((y >> i) & 1) << (3 * i + 1);
    code |= static_cast<std::uint64_t>((z >> i) & 1) << (3 * i + 2);
  }
  return code;
}

std::uint64_t naive_encode2(std::uint32_t x, std::uint32_t y) {
  std::uint64_t code = 0;
  for (int i = 0; i < 32; ++i) {
    code |= static_cast<std::uint64_t>((x >> i) & 1) << (2 * i);
    code |= static_cast<std::uint64_t>((y >> i) & 1) << (2 * i + 1);
  }
  return code;
}

RC_GTEST_PROP(Morton, Encode3MatchesBitLoop, ()) {
  const auto x = *rc::gen::inRange<std::uint32_t>(0, 1u << 21);
  const auto y = *rc::gen::inRange<std::uint32_t>(0, 1u << 21);
  const auto z = *rc::gen::inRange<std::uint32_t>(0, 1u << 21);
  RC_ASSERT(morton_encode3(x, y, z) == naive_encode3(x, y, z));
  RC_ASSERT(morton_decode3(morton_encode3(x, y, z)) == (Coord3{x, y, z}));
}

RC_GTEST_PROP(Morton, Encode2MatchesBitLoop, (std::uint32_t x, std::uint32_t y)) {
  RC_ASSERT(morton_encode2(x, y) == naive_encode2(x, y));
  RC_ASSERT(morton_decode2(morton_encode2(x, y)) == (Coord2{x, y}));
}

TEST(Morton, ChildIndexConvention) {
  // c = x | y<<1 | z<<2 at the lowest level.
  EXPECT_EQ(morton_encode3(1, 0, 0), 1u);
  EXPECT_EQ(morton_encode3(0, 1, 0), 2u);
  EXPECT_EQ(morton_encode3(0, 0, 1), 4u);
  EXPECT_EQ(morton_encode3(2, 0, 0), 8u);
}

TEST(Color, SrgbRoundTripsEveryValue) {
  for (int i = 0; i < 256; ++i) {
    EXPECT_EQ(linear_to_srgb(srgb_to_linear(static_cast<std::uint8_t>(i))), i);
  }
  EXPECT_NEAR(srgb_to_linear(128), 0.2158605, 1e-6);
}

// The table-driven encoder against the formula, on random floats and on every float near the
// 255 decision points.
std::uint8_t encode_by_formula(float v) {
  const double c = std::clamp(static_cast<double>(v), 0.0, 1.0);
  const double s = c <= 0.0031308 ? c * 12.92 : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
  return static_cast<std::uint8_t>(std::lround(std::clamp(s, 0.0, 1.0) * 255.0));
}

RC_GTEST_PROP(Color, LinearToSrgbMatchesTheFormula, ()) {
  const float v = *rc::gen::map(rc::gen::inRange(-100000, 1200000),
                                [](int i) { return static_cast<float>(i) / 1e6f; });
  RC_ASSERT(linear_to_srgb(v) == encode_by_formula(v));
}

TEST(Color, LinearToSrgbAtEveryDecisionPoint) {
  for (int k = 0; k < 255; ++k) {
    // Linear value of the midpoint between codes k and k + 1, and its float neighbours.
    const double s = (k + 0.5) / 255.0;
    const double lin = s <= 0.04045 ? s / 12.92 : std::pow((s + 0.055) / 1.055, 2.4);
    float v = static_cast<float>(lin);
    for (int step = 0; step < 8; ++step) v = std::nextafter(v, 0.0f);
    for (int step = 0; step < 16; ++step, v = std::nextafter(v, 1.0f)) {
      ASSERT_EQ(linear_to_srgb(v), encode_by_formula(v)) << "v=" << v;
    }
  }
  EXPECT_EQ(linear_to_srgb(std::nanf("")), 0);
  EXPECT_EQ(linear_to_srgb(-1.0f), 0);
  EXPECT_EQ(linear_to_srgb(2.0f), 255);
}

// The bucket table takes one branch-free step per bucket; around every bucket edge the result
// is still the formula's.
TEST(Color, LinearToSrgbAtEveryBucketEdge) {
  const SrgbEncodeTable& t = srgb_encode_table();
  EXPECT_EQ(t.steps, 1);
  for (int i = 1; i <= SrgbEncodeTable::kBuckets; ++i) {
    float v = static_cast<float>(i) / SrgbEncodeTable::kBuckets;
    for (int step = 0; step < 3; ++step) v = std::nextafter(v, 0.0f);
    for (int step = 0; step < 6; ++step, v = std::nextafter(v, 2.0f)) {
      ASSERT_EQ(linear_to_srgb(t, v), encode_by_formula(v)) << "v=" << v;
    }
  }
}

TEST(Color, AveragesInLinearLight) {
  LinearAccumulator acc;
  acc.add(Rgb8{0, 0, 0});
  acc.add(Rgb8{255, 255, 255});
  // Linear mean 0.5 is sRGB 188, not 128.
  EXPECT_EQ(acc.mean(), (Rgb8{188, 188, 188}));
  EXPECT_EQ(LinearAccumulator{}.mean(), (Rgb8{0, 0, 0}));
}

}  // namespace
}  // namespace voxdag
