// voxelize(): exact voxel sets of simple meshes, completeness against a brute-force SAT over
// every cell, colors from factors, vertex colors and textures.
#include <algorithm>
#include <array>
#include <cmath>
#include <set>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "test_util.hpp"
#include "voxdag/voxelize.hpp"
#include "voxelize/chunk_voxelizer.hpp"

namespace {

using voxdag::Mesh;
using voxdag::MeshTriangle;
using voxdag::Rgb8;
using voxdag::VoxelSet;
using V3 = std::array<double, 3>;

MeshTriangle tri(V3 a, V3 b, V3 c) {
  MeshTriangle t;
  const V3 v[3] = {a, b, c};
  for (int k = 0; k < 3; ++k)
    for (int i = 0; i < 3; ++i) t.p[k][i] = static_cast<float>(v[k][i]);
  return t;
}

Mesh one_material(std::vector<MeshTriangle> tris, std::array<float, 4> factor = {1, 1, 1, 1}) {
  Mesh m;
  m.triangles = std::move(tris);
  m.materials.push_back({"m", factor, -1});
  return m;
}

// The 12 triangles of the box [lo, hi]³.
std::vector<MeshTriangle> box(double lo, double hi) {
  std::vector<MeshTriangle> out;
  for (int axis = 0; axis < 3; ++axis) {
    for (double side : {lo, hi}) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      V3 c[4];
      const double uv[4][2] = {{lo, lo}, {hi, lo}, {hi, hi}, {lo, hi}};
      for (int k = 0; k < 4; ++k) {
        c[k][axis] = side;
        c[k][u] = uv[k][0];
        c[k][v] = uv[k][1];
      }
      out.push_back(tri(c[0], c[1], c[2]));
      out.push_back(tri(c[0], c[2], c[3]));
    }
  }
  return out;
}

voxdag::VoxelizeSettings unit_cube(std::uint32_t res) {
  voxdag::VoxelizeSettings s;
  s.resolution = res;
  s.bounds = voxdag::VoxelBounds{{0, 0, 0}, 1.0};
  return s;
}

std::set<std::uint64_t> code_set(const VoxelSet& v) {
  return {v.codes.begin(), v.codes.end()};
}

}  // namespace

TEST(Voxelize, AxisAlignedBoxShell) {
  auto r = voxdag::voxelize(one_material(box(0.1, 0.9)), unit_cube(16));
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_TRUE(r->is_normalized());
  EXPECT_EQ(r->levels, 4u);
  std::set<std::uint64_t> expected;
  for (std::uint32_t x = 1; x <= 14; ++x)
    for (std::uint32_t y = 1; y <= 14; ++y)
      for (std::uint32_t z = 1; z <= 14; ++z)
        if (x == 1 || x == 14 || y == 1 || y == 14 || z == 1 || z == 14)
          expected.insert(voxdag::morton_encode3(x, y, z));
  EXPECT_EQ(expected.size(), 1016u);
  EXPECT_EQ(code_set(*r), expected);
  for (Rgb8 c : r->colors) EXPECT_EQ(c, (Rgb8{255, 255, 255}));
}

TEST(Voxelize, FacesOnGridPlanesBelongToTheCellAbove) {
  // Faces at grid coordinates 2 and 6 exactly: cells are half-open, so one layer each.
  auto r = voxdag::voxelize(one_material(box(0.25, 0.75)), unit_cube(8));
  ASSERT_TRUE(r) << r.error().to_string();
  std::set<std::uint64_t> expected;
  for (std::uint32_t x = 2; x <= 6; ++x)
    for (std::uint32_t y = 2; y <= 6; ++y)
      for (std::uint32_t z = 2; z <= 6; ++z)
        if (x == 2 || x == 6 || y == 2 || y == 6 || z == 2 || z == 6)
          expected.insert(voxdag::morton_encode3(x, y, z));
  EXPECT_EQ(code_set(*r), expected);
}

TEST(Voxelize, DefaultBoundsKeepTheUpperFaces) {
  // Bounding cube = the box itself: faces at 0 and at the grid's upper end.
  auto s = unit_cube(8);
  s.bounds.reset();
  auto r = voxdag::voxelize(one_material(box(-3, 5)), s);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->size(), 8u * 8 * 8 - 6 * 6 * 6);
}

TEST(Voxelize, SingleTriangle) {
  // Triangle (0,0) (1,0) (0,1) in the plane z = 0.5 of the unit cube at 16³: plane 8.0 is a
  // grid plane, so layer 8; cell (x, y) is touched when its lower corner is in the triangle.
  Mesh m = one_material({tri({0, 0, 0.5}, {1, 0, 0.5}, {0, 1, 0.5})}, {0.5f, 0.25f, 1.0f, 1});
  auto r = voxdag::voxelize(m, unit_cube(16));
  ASSERT_TRUE(r) << r.error().to_string();
  std::set<std::uint64_t> expected;
  for (std::uint32_t x = 0; x < 16; ++x)
    for (std::uint32_t y = 0; y < 16; ++y)
      if (x + y <= 16) expected.insert(voxdag::morton_encode3(x, y, 8));
  EXPECT_EQ(expected.size(), 151u);
  EXPECT_EQ(code_set(*r), expected);
  const Rgb8 want{voxdag::linear_to_srgb(0.5f), voxdag::linear_to_srgb(0.25f), 255};
  for (Rgb8 c : r->colors) EXPECT_EQ(c, want);
}

TEST(Voxelize, SphereWithinOneVoxelShell) {
  // UV sphere of radius 0.4 around (0.5, 0.5, 0.5): its surface lies between the radius of the
  // inscribed facets and 0.4. Every output cell must reach that band; every cell that has points
  // inside the inner radius and outside 0.4 must be output (a closed surface crosses it).
  const int slices = 64, stacks = 32;
  const double R = 0.4, C = 0.5;
  auto at = [&](int i, int j) {
    const double th = M_PI * j / stacks, ph = 2 * M_PI * i / slices;
    return V3{C + R * std::sin(th) * std::cos(ph), C + R * std::sin(th) * std::sin(ph),
              C + R * std::cos(th)};
  };
  std::vector<MeshTriangle> tris;
  for (int j = 0; j < stacks; ++j) {
    for (int i = 0; i < slices; ++i) {
      const V3 a = at(i, j), b = at(i + 1, j), c = at(i + 1, j + 1), d = at(i, j + 1);
      if (j > 0) tris.push_back(tri(a, b, c));
      if (j < stacks - 1) tris.push_back(tri(a, c, d));
    }
  }
  const double r_in = R * std::cos(M_PI / stacks) * std::cos(M_PI / slices);
  const std::uint32_t n = 64;
  auto r = voxdag::voxelize(one_material(tris), unit_cube(n));
  ASSERT_TRUE(r) << r.error().to_string();
  const auto got = code_set(*r);
  const double h = 1.0 / n, tol = 1e-6;
  std::size_t required = 0;
  for (std::uint32_t x = 0; x < n; ++x) {
    for (std::uint32_t y = 0; y < n; ++y) {
      for (std::uint32_t z = 0; z < n; ++z) {
        double dmin2 = 0, dmax2 = 0;
        const double lo[3] = {x * h, y * h, z * h};
        for (double l : lo) {
          const double a = l - C, b = l + h - C;
          const double nearest = (a > 0) ? a : (b < 0 ? -b : 0);
          dmin2 += nearest * nearest;
          dmax2 += std::max(a * a, b * b);
        }
        const double dmin = std::sqrt(dmin2), dmax = std::sqrt(dmax2);
        const bool in = got.count(voxdag::morton_encode3(x, y, z)) > 0;
        if (in) {
          EXPECT_LE(dmin, R + tol) << x << " " << y << " " << z;
          EXPECT_GE(dmax, r_in - tol) << x << " " << y << " " << z;
        }
        if (dmin < r_in - tol && dmax > R + tol) {
          ++required;
          EXPECT_TRUE(in) << x << " " << y << " " << z;
        }
      }
    }
  }
  EXPECT_GT(required, 10000u);
  EXPECT_LT(r->size(), 2 * required);
}

// Completeness and soundness against a brute-force SAT over all cells of a 16³ grid.
// Corners of a random triangle, each coordinate in [lo, hi) in steps of 0.001 (inside a
// rapidcheck property).
static std::array<V3, 3> random_corners(int lo, int hi) {
  std::array<V3, 3> v;
  for (auto& p : v)
    for (auto& x : p) x = *rc::gen::inRange(lo * 1000, hi * 1000) / 1000.0;
  return v;
}

RC_GTEST_PROP(Voxelize, MatchesBruteForceOverAllCells, ()) {
  std::vector<MeshTriangle> tris;
  const int count = *rc::gen::inRange(1, 4);
  for (int i = 0; i < count; ++i) {
    const auto v = random_corners(-2, 18);
    tris.push_back(tri(v[0], v[1], v[2]));
  }
  voxdag::VoxelizeSettings s;
  s.resolution = 16;
  s.bounds = voxdag::VoxelBounds{{0, 0, 0}, 16.0};
  auto r = voxdag::voxelize(one_material(tris), s);
  std::set<std::uint64_t> got;
  if (r) {
    RC_ASSERT(r->is_normalized());
    got = code_set(*r);
  } else {
    RC_ASSERT(r.error().code == voxdag::ErrorCode::kEmpty);
  }
  for (std::uint32_t x = 0; x < 16; ++x) {
    for (std::uint32_t y = 0; y < 16; ++y) {
      for (std::uint32_t z = 0; z < 16; ++z) {
        const V3 c{x + 0.5, y + 0.5, z + 0.5};
        bool inner = false, outer = false;
        for (const MeshTriangle& t : tris) {
          std::array<V3, 3> v;
          for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 3; ++i) v[k][i] = t.p[k][i];
          const V3 e1{v[1][0] - v[0][0], v[1][1] - v[0][1], v[1][2] - v[0][2]};
          const V3 e2{v[2][0] - v[0][0], v[2][1] - v[0][1], v[2][2] - v[0][2]};
          const V3 n{e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                     e1[0] * e2[1] - e1[1] * e2[0]};
          if (n[0] * n[0] + n[1] * n[1] + n[2] * n[2] < 1e-20) continue;  // zero area
          inner |= voxdag::triangle_box_overlap(c, V3{0.4999, 0.4999, 0.4999}, v);
          outer |= voxdag::triangle_box_overlap(c, V3{0.5001, 0.5001, 0.5001}, v);
        }
        const bool in = got.count(voxdag::morton_encode3(x, y, z)) > 0;
        if (inner) RC_ASSERT(in);
        if (in) RC_ASSERT(outer);
      }
    }
  }
}

TEST(Voxelize, VertexColorsTimesFactorAreaWeighted) {
  // Two triangles sharing the unit square z = 0.25: the left one red, the right one green
  // (vertex colors), factor 0.5 gray. Interior voxels get one color, voxels on the diagonal the
  // area-weighted mix.
  MeshTriangle a = tri({0, 0, 0.25}, {1, 0, 0.25}, {0, 1, 0.25});
  MeshTriangle b = tri({1, 0, 0.25}, {1, 1, 0.25}, {0, 1, 0.25});
  for (auto& c : a.color) c = {1, 0, 0, 1};
  for (auto& c : b.color) c = {0, 1, 0, 1};
  auto r = voxdag::voxelize(one_material({a, b}, {0.5f, 0.5f, 0.5f, 1}), unit_cube(8));
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->size(), 64u);
  const std::uint8_t half = voxdag::linear_to_srgb(0.5f);
  for (std::size_t i = 0; i < r->size(); ++i) {
    const auto c = voxdag::morton_decode3(r->codes[i]);
    EXPECT_EQ(c.z, 2u);
    const Rgb8 col = r->colors[i];
    EXPECT_EQ(col.b, 0);
    if (c.x + c.y < 7) {
      EXPECT_EQ(col, (Rgb8{half, 0, 0}));
    } else if (c.x + c.y > 7) {
      EXPECT_EQ(col, (Rgb8{0, half, 0}));
    } else {
      // Diagonal cell: exactly half of its area each side.
      const std::uint8_t quarter = voxdag::linear_to_srgb(0.25f);
      EXPECT_EQ(col, (Rgb8{quarter, quarter, 0})) << c.x << " " << c.y;
    }
  }
}

// Area and area-integrated linear color of the triangles' parts inside the closed box [lo, hi],
// by Sutherland-Hodgman clipping in double and fan triangulation.
struct CellPieces {
  double area = 0;
  std::array<double, 3> color{0, 0, 0};
};
static CellPieces clip_to_box(const std::vector<MeshTriangle>& tris, const V3& lo, const V3& hi) {
  CellPieces out;
  for (const MeshTriangle& t : tris) {
    V3 p[3];
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) p[k][a] = t.p[k][a];
    const V3 e1{p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]};
    const V3 e2{p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]};
    auto dot = [](const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
    const double g11 = dot(e1, e1), g12 = dot(e1, e2), g22 = dot(e2, e2);
    const double det = g11 * g22 - g12 * g12;
    if (!(det > 0)) continue;  // degenerate: no area
    std::vector<V3> poly(p, p + 3);
    for (int a = 0; a < 3 && !poly.empty(); ++a) {
      for (int side = 0; side < 2 && !poly.empty(); ++side) {
        const double b = side == 0 ? lo[a] : hi[a];
        auto inside = [&](const V3& q) { return side == 0 ? q[a] >= b : q[a] <= b; };
        std::vector<V3> next;
        for (std::size_t k = 0; k < poly.size(); ++k) {
          const V3& u = poly[k];
          const V3& v = poly[(k + 1) % poly.size()];
          if (inside(u)) next.push_back(u);
          if (inside(u) != inside(v)) {
            const double f = (b - u[a]) / (v[a] - u[a]);
            V3 x;
            for (int i = 0; i < 3; ++i) x[i] = u[i] + f * (v[i] - u[i]);
            x[a] = b;
            next.push_back(x);
          }
        }
        poly = std::move(next);
      }
    }
    for (std::size_t k = 1; k + 1 < poly.size(); ++k) {
      const V3 &q0 = poly[0], &q1 = poly[k], &q2 = poly[k + 1];
      const V3 a{q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]};
      const V3 b{q2[0] - q0[0], q2[1] - q0[1], q2[2] - q0[2]};
      const V3 x{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
      const double area = 0.5 * std::sqrt(dot(x, x));
      // Barycentric coordinates of the fan triangle's centroid in the input triangle.
      V3 d;
      for (int i = 0; i < 3; ++i) d[i] = (q0[i] + q1[i] + q2[i]) / 3 - p[0][i];
      const double r1 = dot(d, e1), r2 = dot(d, e2);
      const double b1 = (g22 * r1 - g12 * r2) / det, b2 = (g11 * r2 - g12 * r1) / det;
      const double b0 = 1 - b1 - b2;
      out.area += area;
      for (int i = 0; i < 3; ++i)
        out.color[i] += area * (b0 * t.color[0][i] + b1 * t.color[1][i] + b2 * t.color[2][i]);
    }
  }
  return out;
}

// The sRGB transfer function of a linear value, clamped to [0, 1], without rounding.
static double srgb_exact(double lin) {
  const double c = std::clamp(lin, 0.0, 1.0);
  return c <= 0.0031308 ? c * 12.92 : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
}

// The color oracle: a voxel's color is the area-weighted mean, over the pieces of all
// triangles inside it, of the (linear) vertex colors. The reference clips every triangle to
// the cell exactly (clip_to_box); the tolerance follows from the math, nothing is tuned: the
// cell's kShift ambiguity (outer minus inner area), the float accumulation, half an sRGB code.
RC_GTEST_PROP(Voxelize, ColorsAreAreaWeightedMeansOverExactPieces, ()) {
  constexpr std::uint32_t kRes = 8;
  std::vector<MeshTriangle> tris;
  const int count = *rc::gen::inRange(1, 4);
  for (int i = 0; i < count; ++i) {
    const auto v = random_corners(0, kRes);
    MeshTriangle t = tri(v[0], v[1], v[2]);
    for (auto& c : t.color)
      for (int k = 0; k < 3; ++k) c[k] = *rc::gen::inRange(0, 1001) / 1000.0f;
    tris.push_back(t);
  }
  voxdag::VoxelizeSettings s;
  s.resolution = kRes;
  s.bounds = voxdag::VoxelBounds{{0, 0, 0}, double{kRes}};
  auto r = voxdag::voxelize(one_material(tris), s);
  if (!r) {
    RC_ASSERT(r.error().code == voxdag::ErrorCode::kEmpty);
    return;
  }
  // Oracle: per cell, the triangles clipped exactly (Sutherland-Hodgman, double) to two boxes,
  // the cell shrunk and grown by the voxelizer's kShift: the voxelizer's half-open cell
  // [i - kShift, i + 1 - kShift) lies between them, so its pieces hold the inner pieces and lie
  // in the outer ones. Colors are linear over a triangle, so a piece's mean color is its color
  // at the centroid (fan triangles, area-weighted).
  const double shift = voxdag::voxelizer::kShift;
  std::size_t compared = 0;
  for (std::size_t i = 0; i < r->size(); ++i) {
    const auto c = voxdag::morton_decode3(r->codes[i]);
    const std::uint32_t cell[3] = {c.x, c.y, c.z};
    V3 in_lo, in_hi, out_lo, out_hi;
    for (int a = 0; a < 3; ++a) {
      in_lo[a] = cell[a];
      in_hi[a] = cell[a] + 1 - shift;
      out_lo[a] = cell[a] - shift;
      out_hi[a] = cell[a] + 1 + (cell[a] + 1 == kRes ? shift : 0);  // the last cell owns the top face
    }
    const CellPieces in = clip_to_box(tris, in_lo, in_hi);
    const CellPieces out = clip_to_box(tris, out_lo, out_hi);
    if (!(in.area > 1e-9)) continue;  // only touched, or only inside the kShift shell
    ++compared;
    // The voxelizer's set S of pieces: inner <= S <= outer, colors in [0, 1], so its mean is
    // within (outer - inner area) / inner area of the inner mean (|mu_S - mu_in| <= |S\in|/|S|).
    // Its float accumulation (<= 3 pieces, float color_at and sums) adds < 16 ulp of 1.
    const double eps = (out.area - in.area) / in.area + 16 * 0x1p-24;
    const Rgb8 got = r->colors[i];
    const std::uint8_t g[3] = {got.r, got.g, got.b};
    for (int k = 0; k < 3; ++k) {
      const double want = in.color[k] / in.area;
      // Rounding to the nearest 8-bit sRGB code adds half a code, no more.
      const double lo = 255 * srgb_exact(want - eps) - 0.5, hi = 255 * srgb_exact(want + eps) + 0.5;
      RC_ASSERT(g[k] >= lo);
      RC_ASSERT(g[k] <= hi);
    }
  }
  RC_TAG(compared > 0 ? "compared" : "nothing large enough");
}

TEST(Voxelize, UniformTextureGivesItsColorExactly) {
  Mesh m = one_material({tri({0, 0, 0}, {1, 0, 0}, {0, 1, 0.5})});
  voxdag::Image img;
  img.width = 5;
  img.height = 3;
  for (int i = 0; i < 15; ++i) img.rgba.insert(img.rgba.end(), {200, 100, 50, 255});
  m.images.push_back(img);
  m.materials[0].texture = 0;
  m.triangles[0].uv = {{{0, 0}, {3, 0}, {0, 7}}};
  auto r = voxdag::voxelize(m, unit_cube(32));
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_GT(r->size(), 300u);
  for (Rgb8 c : r->colors) EXPECT_EQ(c, (Rgb8{200, 100, 50}));
}

TEST(Voxelize, TrianglesOutsideTheBoundsAreDropped) {
  voxdag::VoxelizeSettings s = unit_cube(8);
  Mesh m = one_material({tri({2, 2, 2}, {3, 2, 2}, {2, 3, 2})});
  auto r = voxdag::voxelize(m, s);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, voxdag::ErrorCode::kEmpty);
  // A huge triangle crossing the cube: clipped, one layer.
  m = one_material({tri({-1000, -1000, 0.5}, {1000, -1000, 0.5}, {0, 1000, 0.5})});
  r = voxdag::voxelize(m, s);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->size(), 64u);
  // A huge triangle in the plane x + z = 0.01, crossing only an edge region of a 2048³ grid:
  // its projection covers the whole y-z face, but the plane is inside the grid only for
  // z < 0.01, and only that part is visited and sampled (not 2048² columns, 16 M samples).
  s = unit_cube(2048);
  m = one_material({tri({0.01, -1000, 0}, {0.01, 1000, 0}, {-999.99, 0, 1000})});
  r = voxdag::voxelize(m, s);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_GT(r->size(), 2048u * 20);
  EXPECT_LT(r->size(), 2048u * 21 * 3);
  for (std::size_t i = 0; i < r->size(); i += 97) {
    const auto c = voxdag::morton_decode3(r->codes[i]);
    const double x = (c.x + 0.5) / 2048, z = (c.z + 0.5) / 2048;
    ASSERT_NEAR(x + z, 0.01, 1.0 / 2048) << c.x << " " << c.z;
  }
}

TEST(Voxelize, RejectsBadSettingsAndMeshes) {
  Mesh m = one_material({tri({0, 0, 0}, {1, 0, 0}, {0, 1, 0})});
  for (std::uint32_t res : {0u, 2u, 6u, 100u, 131072u}) {
    auto s = unit_cube(res);
    auto r = voxdag::voxelize(m, s);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, voxdag::ErrorCode::kInvalidArgument);
  }
  auto s = unit_cube(8);
  s.bounds->size = 0;
  EXPECT_EQ(voxdag::voxelize(m, s).error().code, voxdag::ErrorCode::kInvalidArgument);
  Mesh bad = m;
  bad.triangles[0].p[1][0] = NAN;
  EXPECT_EQ(voxdag::voxelize(bad, unit_cube(8)).error().code, voxdag::ErrorCode::kCorrupt);
  bad = m;
  bad.triangles[0].material = 3;
  EXPECT_EQ(voxdag::voxelize(bad, unit_cube(8)).error().code, voxdag::ErrorCode::kCorrupt);
  EXPECT_EQ(voxdag::voxelize(Mesh{}, unit_cube(8)).error().code, voxdag::ErrorCode::kEmpty);
  // One triangle across a 1024² plane: a million voxels, refused past max_voxels before the
  // memory is spent.
  auto big = unit_cube(1024);
  big.max_voxels = 1000;
  EXPECT_EQ(voxdag::voxelize(m, big).error().code, voxdag::ErrorCode::kTooLarge);
}

TEST(Voxelize, ProgressAndInterruption) {
  Mesh m = one_material(box(0.1, 0.9));
  auto s = unit_cube(16);
  std::uint64_t calls = 0, voxels = 0;
  s.progress = [&](std::string_view stage, std::uint64_t done, std::uint64_t total) {
    if (total == 0) {  // a count report: voxels made so far
      EXPECT_EQ(stage, "voxels");
      EXPECT_GE(done, voxels);
      voxels = done;
    } else {
      EXPECT_LE(done, total);
    }
    ++calls;
    return true;
  };
  auto r = voxdag::voxelize(m, s);
  ASSERT_TRUE(r);
  EXPECT_GE(calls, 3u);
  EXPECT_EQ(voxels, r->size());  // the last count report comes after the last chunk
  s.progress = [](std::string_view, std::uint64_t, std::uint64_t) { return false; };
  EXPECT_EQ(voxdag::voxelize(m, s).error().code, voxdag::ErrorCode::kInterrupted);
}

TEST(Voxelize, ThreadCountDoesNotChangeTheResult) {
  Mesh m = one_material(box(0.1, 0.9));
  for (auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) t.color[k] = {t.p[k][0], t.p[k][1], t.p[k][2], 1};
  auto s = unit_cube(64);
  s.threads = 1;
  auto a = voxdag::voxelize(m, s);
  s.threads = 2;
  auto b = voxdag::voxelize(m, s);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->codes, b->codes);
  EXPECT_TRUE(a->colors == b->colors);
}

// Random triangles with random vertex colors (some large, some tiny, some crossing the grid's
// faces): every chunk size gives the very same voxels and colors as one chunk over the grid.
RC_GTEST_PROP(Voxelize, ChunkSizeDoesNotChangeTheResult, ()) {
  std::vector<MeshTriangle> tris;
  const int count = *rc::gen::inRange(1, 12);
  for (int i = 0; i < count; ++i) {
    auto v = random_corners(-3, 35);
    if (*rc::gen::inRange(0, 3) == 0) {  // a small triangle near the first corner
      for (int k = 1; k < 3; ++k)
        for (int a = 0; a < 3; ++a) v[k][a] = v[0][a] + (v[k][a] - v[0][a]) * 0.03;
    }
    MeshTriangle t = tri(v[0], v[1], v[2]);
    for (auto& c : t.color)
      for (int a = 0; a < 3; ++a) c[a] = static_cast<float>(*rc::gen::inRange(0, 1001)) / 1000;
    tris.push_back(t);
  }
  const Mesh m = one_material(tris);
  voxdag::VoxelizeSettings s;
  s.resolution = 32;
  s.bounds = voxdag::VoxelBounds{{0, 0, 0}, 32.0};
  s.chunk_size = 32;
  const auto whole = voxdag::voxelize(m, s);
  for (std::uint32_t chunk : {4u, 8u, 16u}) {
    s.chunk_size = chunk;
    s.threads = chunk == 8 ? 1 : 0;
    const auto r = voxdag::voxelize(m, s);
    RC_ASSERT(r.has_value() == whole.has_value());
    if (!r) continue;
    RC_ASSERT(r->codes == whole->codes);
    RC_ASSERT(r->colors == whole->colors);
  }
}

TEST(Voxelize, StreamHandsOverChunksInMortonOrder) {
  Mesh m = one_material(box(0.1, 0.9));
  auto s = unit_cube(64);
  s.chunk_size = 8;
  std::uint64_t last = 0, voxels = 0;
  bool first = true, ordered = true, inside = true;
  auto stats =
      voxdag::voxelize_stream(m, s, [&](const voxdag::VoxelChunk& c) -> voxdag::Result<void> {
        ordered = ordered && (first || c.chunk_code > last) && c.chunk_size == 8;
        for (std::uint64_t code : c.codes) inside = inside && (code >> 9) == c.chunk_code;
        first = false;
        last = c.chunk_code;
        voxels += c.codes.size();
        return {};
      });
  ASSERT_TRUE(stats);
  EXPECT_TRUE(ordered);
  EXPECT_TRUE(inside);
  EXPECT_EQ(stats->voxels, voxels);
  EXPECT_EQ(voxels, voxdag::voxelize(m, unit_cube(64))->size());
  EXPECT_GT(stats->chunks, 1u);
  // The sink's error stops the stream and comes back.
  auto failed =
      voxdag::voxelize_stream(m, s, [](const voxdag::VoxelChunk&) -> voxdag::Result<void> {
        return voxdag::fail(voxdag::ErrorCode::kIo, "disk full");
      });
  ASSERT_FALSE(failed);
  EXPECT_EQ(failed.error().code, voxdag::ErrorCode::kIo);
  // Chunk sizes outside [4, min(resolution, 128)] or not powers of two are refused.
  for (std::uint32_t bad : {2u, 12u, 128u}) {
    s.chunk_size = bad;
    EXPECT_EQ(voxdag::voxelize(m, s).error().code, voxdag::ErrorCode::kInvalidArgument) << bad;
  }
}
