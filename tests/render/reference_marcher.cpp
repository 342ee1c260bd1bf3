#include "render/reference_marcher.hpp"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

namespace voxdag::test {
namespace {

struct Setup {
  double o[3], inv[3], d[3];
};

Setup setup(const Ray& ray) {
  Setup s{};
  for (int a = 0; a < 3; ++a) {
    double d = ray.dir[a];
    if (!(std::abs(d) >= 1e-30)) d = std::signbit(d) && d != 0 ? -1e-30 : 1e-30;
    s.o[a] = ray.origin[a];
    s.d[a] = d;
    s.inv[a] = 1.0 / d;
  }
  return s;
}

// max(tnear, 0) and tfar of the box [lo, lo + size]^3.
void box(const Setup& s, const double lo[3], double size, double& tn, double& tf) {
  tn = -INFINITY;
  tf = INFINITY;
  for (int a = 0; a < 3; ++a) {
    const double t0 = (lo[a] - s.o[a]) * s.inv[a];
    const double t1 = (lo[a] + size - s.o[a]) * s.inv[a];
    tn = std::max(tn, std::min(t0, t1));
    tf = std::min(tf, std::max(t0, t1));
  }
  tn = std::max(tn, 0.0);
}

}  // namespace

double reference_cell_t(const Ray& ray, std::uint32_t x, std::uint32_t y, std::uint32_t z) {
  const Setup s = setup(ray);
  const double lo[3] = {double(x), double(y), double(z)};
  double tn, tf;
  box(s, lo, 1, tn, tf);
  return tn < tf ? tn : INFINITY;
}

RefHit reference_march(const Dag& dag, const Ray& ray) {
  RefHit out;
  if (dag.empty()) return out;
  const Setup s = setup(ray);
  const auto n = static_cast<std::int64_t>(dag.resolution());
  const double zero[3] = {0, 0, 0};
  double t0, t1;
  box(s, zero, static_cast<double>(n), t0, t1);
  if (!(t0 < t1)) return out;
  std::int64_t cell[3], step[3];
  for (int a = 0; a < 3; ++a) {
    const double p = s.o[a] + s.d[a] * t0;
    cell[a] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(p)), 0, n - 1);
    step[a] = s.d[a] < 0 ? -1 : 1;
  }
  for (std::int64_t guard = 0; guard < 3 * n + 8; ++guard) {
    const auto x = static_cast<std::uint32_t>(cell[0]), y = static_cast<std::uint32_t>(cell[1]),
               z = static_cast<std::uint32_t>(cell[2]);
    if (auto slot = dag.voxel_index(x, y, z)) {
      const double lo[3] = {double(x), double(y), double(z)};
      double tn, tf;
      box(s, lo, 1, tn, tf);
      // A cell only touched (zero-length piece, or reached through rounding of the entry point) is
      // not met: skip it.
      if (tn < tf) {
        out = {true, x, y, z, tn, *slot};
        return out;
      }
    }
    // Next cell: the axis whose boundary plane comes first (computed from the integer plane).
    int axis = 0;
    double best = INFINITY;
    for (int a = 0; a < 3; ++a) {
      const double plane = static_cast<double>(cell[a] + (step[a] > 0 ? 1 : 0));
      const double t = (plane - s.o[a]) * s.inv[a];
      if (t < best) {
        best = t;
        axis = a;
      }
    }
    cell[axis] += step[axis];
    if (cell[axis] < 0 || cell[axis] >= n) return out;
  }
  ADD_FAILURE() << "reference_march did not terminate";
  return out;
}

TestScene make_scene(VoxelSet voxels, IndexVariant index, bool mips) {
  TestScene sc;
  EXPECT_TRUE(voxels.normalize(DuplicateRule::kLast).has_value());
  DagBuildSettings s;
  s.index = index;
  s.mips = mips;
  s.threads = 1;
  auto dag = Dag::build(voxels, s);
  EXPECT_TRUE(dag.has_value()) << (dag ? "" : dag.error().to_string());
  if (dag) sc.dag = std::move(*dag);
  sc.colors = std::make_unique<VectorDecoder>(build_color_stream(voxels, mips));
  sc.voxels = std::move(voxels);
  return sc;
}

std::vector<Ray> axis_parallel_rays(double n) {
  std::vector<Ray> out;
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {-1.0, 1.0}) {
      for (double u = -0.5; u <= n + 0.5; u += 0.5) {
        for (double v = -0.5; v <= n + 0.5; v += 0.5) {
          for (double start : {-3.0, 7.25, 8.0}) {
            Ray r;
            r.dir = {0, 0, 0};
            r.dir[axis] = sign;
            r.origin[axis] = sign > 0 ? start : n - start;
            r.origin[(axis + 1) % 3] = u;
            r.origin[(axis + 2) % 3] = v;
            out.push_back(r);
          }
        }
      }
    }
  }
  return out;
}

}  // namespace voxdag::test
