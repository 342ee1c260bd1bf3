// Automatic framing: occupied cells against the voxels, and fit_camera against a brute-force
// search over sideways shifts (every corner in the frustum, no shift gives a nearer eye).
#include <algorithm>
#include <cmath>
#include <set>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "random_voxels.hpp"
#include "voxdag/camera.hpp"
#include "voxdag/morton.hpp"

namespace voxdag {
namespace {

Dag build_dag(const VoxelSet& v) {
  auto dag = Dag::build(v, {});
  RC_ASSERT(dag.has_value());
  return std::move(*dag);
}

// A corner's position in the camera's image: x and y in [-1, 1] inside the frustum, and its
// depth along the view direction.
struct Projected {
  double x, y, depth;
};
Projected project(const CameraFrame& f, const Vec3& p) {
  const Vec3 v{p[0] - f.eye[0], p[1] - f.eye[1], p[2] - f.eye[2]};
  auto dot = [](const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
  const double z = dot(v, f.fwd);
  return {dot(v, f.right) / (z * f.th * f.aspect), dot(v, f.up) / (z * f.th), z};
}

std::vector<Vec3> corners(std::span<const CellBox> cells) {
  std::vector<Vec3> out;
  for (const CellBox& c : cells) {
    for (int k = 0; k < 8; ++k) {
      out.push_back({double(c.lo[0]) + (k & 1 ? c.size : 0), double(c.lo[1]) + (k & 2 ? c.size : 0),
                     double(c.lo[2]) + (k & 4 ? c.size : 0)});
    }
  }
  return out;
}

RC_GTEST_PROP(CameraFit, OccupiedCellsAreTheVoxelsAncestors, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 9);
  const VoxelSet v =
      test::random_set(levels, *rc::gen::inRange<std::size_t>(1, 800), *rc::gen::inRange(0, 3),
                       *rc::gen::arbitrary<std::uint64_t>());
  const Dag dag = build_dag(v);
  const auto max_depth = *rc::gen::inRange<std::uint32_t>(0, 8);
  const std::uint32_t depth = std::min({levels - 2, max_depth, 7u});
  std::set<std::uint64_t> expected;
  for (auto code : v.codes) expected.insert(code >> (3 * (levels - depth)));
  const std::vector<CellBox> cells = occupied_cells(dag, max_depth);
  std::vector<std::uint64_t> got;
  for (const CellBox& c : cells) {
    RC_ASSERT(c.size == 1u << (levels - depth));
    got.push_back(morton_encode3(c.lo[0] / c.size, c.lo[1] / c.size, c.lo[2] / c.size));
  }
  RC_ASSERT(got == std::vector<std::uint64_t>(expected.begin(), expected.end()));  // Morton order
}

RC_GTEST_PROP(CameraFit, EveryCornerInsideAndNoShiftIsNearer, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(3, 8);
  const VoxelSet v =
      test::random_set(levels, *rc::gen::inRange<std::size_t>(1, 400), *rc::gen::inRange(0, 3),
                       *rc::gen::arbitrary<std::uint64_t>());
  const Dag dag = build_dag(v);
  const std::vector<CellBox> cells = occupied_cells(dag, 4);
  const ViewName view = *rc::gen::element(ViewName::kFront, ViewName::kIso, ViewName::kTop);
  const double fov = *rc::gen::inRange(20, 90);
  const double aspect = *rc::gen::element(0.5, 1.0, 16.0 / 9.0);
  const std::uint32_t up = *rc::gen::inRange<std::uint32_t>(0, 3);
  const Camera cam = fit_camera(cells, dag.resolution(), view, fov, aspect, up);
  RC_ASSERT(validate_camera(cam).has_value());
  const std::uint32_t h = 100, w = static_cast<std::uint32_t>(std::lround(100 * aspect));
  const CameraFrame f = camera_frame(cam, w, h);
  const std::vector<Vec3> pts = corners(cells);
  for (const Vec3& p : pts) {
    const Projected q = project(f, p);
    RC_ASSERT(q.depth > 0);
    RC_ASSERT(std::abs(q.x) <= 1 + 1e-9);
    RC_ASSERT(std::abs(q.y) <= 1 + 1e-9);
  }
  // Brute force: for eyes on the same view line shifted sideways by (a, b), the nearest distance
  // holding every corner; none may beat the fit's (its eye is 5% further than its tight one).
  const double tan_v = std::tan(0.5 * fov * std::acos(-1.0) / 180.0), tan_h = tan_v * aspect;
  const Vec3 d{-f.fwd[0], -f.fwd[1], -f.fwd[2]};
  const double R = dag.resolution();
  const Vec3 c{R / 2, R / 2, R / 2};
  auto coord = [](const Vec3& p, const Vec3& axis) {
    return p[0] * axis[0] + p[1] * axis[1] + p[2] * axis[2];
  };
  const Vec3 back{cam.eye[0] - cam.target[0], cam.eye[1] - cam.target[1],
                  cam.eye[2] - cam.target[2]};
  const double s_fit = std::sqrt(coord(back, back)) / 1.05;
  double best = HUGE_VAL;
  for (int i = 0; i <= 40; ++i) {
    for (int j = 0; j <= 40; ++j) {
      const double a = R * (i / 20.0 - 1), b = R * (j / 20.0 - 1);
      double s = 0;
      for (const Vec3& p : pts) {
        const Vec3 o{p[0] - c[0], p[1] - c[1], p[2] - c[2]};
        const double x = coord(o, f.right), y = coord(o, f.up), z = coord(o, d);
        s = std::max({s, z + std::abs(x - a) / tan_h, z + std::abs(y - b) / tan_v});
      }
      best = std::min(best, s);
    }
  }
  if (s_fit >= 1.0) RC_ASSERT(s_fit <= best + 1e-9 * R);
}

}  // namespace
}  // namespace voxdag
