#include "voxdag/metrics.hpp"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace voxdag {
namespace {

TEST(Metrics, HandComputedTwoColors) {
  const std::vector<Rgb8> ref{{0, 0, 0}, {10, 20, 30}};
  const std::vector<Rgb8> dec{{1, 0, 0}, {10, 20, 27}};
  auto s = compare_colors(ref, dec);
  ASSERT_TRUE(s) << s.error().to_string();
  EXPECT_EQ(s->count, 2u);
  // Squared errors 1 and 9 over 6 channels.
  EXPECT_DOUBLE_EQ(s->mse, 10.0 / 6.0);
  EXPECT_NEAR(s->rgb_psnr, 45.912316, 1e-5);
  // Luma differences .2126·1 and .0722·3.
  EXPECT_NEAR(s->y_psnr, 61.497832, 1e-5);
  EXPECT_EQ(s->max_abs_error, 3);
  EXPECT_NEAR(s->max_euclidean_error, 3.0 / 255.0, 1e-12);
}

TEST(Metrics, EuclideanCombinesChannels) {
  const std::vector<Rgb8> ref{{100, 100, 100}, {0, 0, 0}};
  const std::vector<Rgb8> dec{{103, 104, 100}, {255, 255, 255}};
  auto s = compare_colors(ref, dec);
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->max_euclidean_error, std::sqrt(3.0), 1e-12);  // black vs white
  EXPECT_EQ(s->max_abs_error, 255);
  auto t = compare_colors(std::vector<Rgb8>{ref[0]}, std::vector<Rgb8>{dec[0]});
  ASSERT_TRUE(t);
  EXPECT_NEAR(t->max_euclidean_error, 5.0 / 255.0, 1e-12);  // 3-4-5
  EXPECT_DOUBLE_EQ(t->mse, 25.0 / 3.0);
}

TEST(Metrics, UniformErrorOfOneGives48dB) {
  std::vector<Rgb8> ref(100, Rgb8{50, 60, 70}), dec(100, Rgb8{51, 59, 71});
  auto s = compare_colors(ref, dec);
  ASSERT_TRUE(s);
  EXPECT_DOUBLE_EQ(s->mse, 1.0);
  EXPECT_NEAR(s->rgb_psnr, 48.130804, 1e-5);
}

TEST(Metrics, IdenticalStreamsAreInfinite) {
  const std::vector<Rgb8> ref{{1, 2, 3}, {200, 100, 0}};
  auto s = compare_colors(ref, ref);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->mse, 0);
  EXPECT_TRUE(std::isinf(s->rgb_psnr));
  EXPECT_TRUE(std::isinf(s->y_psnr));
  EXPECT_EQ(s->max_abs_error, 0);
  EXPECT_EQ(s->max_euclidean_error, 0);
}

TEST(Metrics, LengthMismatchAndEmpty) {
  const std::vector<Rgb8> a(3), b(2);
  auto s = compare_colors(a, b);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, ErrorCode::kInvalidArgument);
  auto e = compare_colors({}, {});
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().code, ErrorCode::kEmpty);
}

TEST(Metrics, LumaAndBitsPerColor) {
  EXPECT_DOUBLE_EQ(luma709(Rgb8{255, 255, 255}), 255.0);
  EXPECT_DOUBLE_EQ(luma709(Rgb8{100, 0, 0}), 21.26);
  EXPECT_DOUBLE_EQ(bits_per_color(12, 32), 3.0);
  EXPECT_DOUBLE_EQ(bits_per_color(3 * 1000, 1000), 24.0);
  EXPECT_EQ(bits_per_color(10, 0), 0.0);
  EXPECT_TRUE(std::isinf(psnr_from_mse(0)));
  EXPECT_NEAR(psnr_from_mse(65025.0), 0.0, 1e-12);
}

}  // namespace
}  // namespace voxdag
