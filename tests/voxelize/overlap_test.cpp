// triangle_box_overlap against a brute-force reference: dense points of the triangle tested
// against the box, with an epsilon band in each direction.
#include <array>
#include <cmath>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "voxdag/voxelize.hpp"

namespace {

using V3 = std::array<double, 3>;
using Tri = std::array<V3, 3>;

// Smallest distance (max norm) between a dense point set of the triangle and the box, i.e. how
// far outside the box the closest sampled triangle point is (negative inside). Also returns the
// spacing bound: every triangle point is within `spacing` of a sample.
double sampled_box_distance(const Tri& t, const V3& c, const V3& h, double& spacing) {
  const int n = 96;
  double best = 1e300;
  for (int i = 0; i <= n; ++i) {
    for (int j = 0; i + j <= n; ++j) {
      const double a = double(i) / n, b = double(j) / n;
      double d = -1e300;
      for (int k = 0; k < 3; ++k) {
        const double p = t[0][k] + a * (t[1][k] - t[0][k]) + b * (t[2][k] - t[0][k]);
        d = std::max(d, std::abs(p - c[k]) - h[k]);
      }
      best = std::min(best, d);
    }
  }
  double longest = 0;
  for (int e = 0; e < 3; ++e) {
    double l = 0;
    for (int k = 0; k < 3; ++k) l += std::pow(t[(e + 1) % 3][k] - t[e][k], 2);
    longest = std::max(longest, std::sqrt(l));
  }
  spacing = longest / n;
  return best;
}

rc::Gen<double> coord(double lo, double hi) {
  return rc::gen::map(rc::gen::inRange(0, 1 << 20),
                      [=](int v) { return lo + (hi - lo) * v / double(1 << 20); });
}

}  // namespace

RC_GTEST_PROP(TriangleBoxOverlap, AgreesWithDenseSampling, ()) {
  const double span = *rc::gen::element(0.3, 1.5, 4.0);
  Tri t;
  for (auto& v : t)
    for (auto& x : v) x = *coord(0.5 - span, 0.5 + span);
  const V3 c{0.5, 0.5, 0.5}, h{0.5, 0.5, 0.5};
  double spacing = 0;
  const double d = sampled_box_distance(t, c, h, spacing);
  const bool sat = voxdag::triangle_box_overlap(c, h, t);
  // A sampled point clearly inside the box: the SAT must see the overlap.
  if (d < -1e-9) RC_ASSERT(sat);
  // The SAT says overlap: some triangle point lies in the box, so a sample lies within spacing.
  if (sat) RC_ASSERT(d <= spacing + 1e-9);
}

TEST(TriangleBoxOverlap, HandPickedCases) {
  const V3 c{0, 0, 0}, h{1, 1, 1};
  // Touching a face from outside counts (closed boxes).
  EXPECT_TRUE(voxdag::triangle_box_overlap(c, h, Tri{V3{1, -5, -5}, V3{1, 5, -5}, V3{1, 0, 5}}));
  EXPECT_FALSE(
      voxdag::triangle_box_overlap(c, h, Tri{V3{1.01, -5, -5}, V3{1.01, 5, -5}, V3{1.01, 0, 5}}));
  // Large triangle cutting through the box, all vertices outside.
  EXPECT_TRUE(voxdag::triangle_box_overlap(c, h, Tri{V3{-9, -9, 0}, V3{9, -9, 0}, V3{0, 9, 0}}));
  // Bounding boxes and plane overlap but an edge × z axis separates: the triangle lies in z = 0
  // beyond the box's edge x = y = 1 (x + y >= 2.5 on the triangle, <= 2 on the box).
  EXPECT_FALSE(voxdag::triangle_box_overlap(c, h, Tri{V3{2, 0.5, 0}, V3{0.5, 2, 0}, V3{2, 2, 0}}));
  EXPECT_TRUE(
      voxdag::triangle_box_overlap(c, h, Tri{V3{1.2, 0.5, 0}, V3{0.5, 1.2, 0}, V3{2, 2, 0}}));
  // Inside entirely.
  EXPECT_TRUE(voxdag::triangle_box_overlap(
      c, h, Tri{V3{0.1, 0.1, 0.1}, V3{0.2, 0.1, 0.1}, V3{0.1, 0.3, 0.2}}));
  // Degenerate (a segment) through the box still overlaps.
  EXPECT_TRUE(voxdag::triangle_box_overlap(c, h, Tri{V3{-3, 0, 0}, V3{3, 0, 0}, V3{0, 0, 0}}));
}
