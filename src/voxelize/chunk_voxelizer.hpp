// The chunk voxelizer (private to the voxelize module): one cubic sub-volume of the grid,
// voxelized from its triangles into dense per-cell accumulators. voxelize.cpp bins the
// triangles, runs chunks in parallel and hands them out in Morton order (see voxelize.hpp).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "voxdag/srgb.hpp"
#include "voxdag/mesh.hpp"
#include "voxdag/morton.hpp"
#include "voxelize/texture.hpp"
#include "core/vec3.hpp"

namespace voxdag::voxelizer {

using vec3::cross;
using vec3::length;
using vec3::sub;
using vec3::V3;

// Cells are half-open [i, i + 1): the test box of cell i is shifted down by kShift so that a
// triangle lying exactly on a grid plane belongs to the cell above it only. The last cell of
// each axis also owns the grid's upper face.
constexpr double kShift = 1e-7;
// Slack added to candidate cell ranges so that rounding never drops a cell the SAT would accept.
constexpr double kMargin = 1e-6;
// Index of the largest component of |n|.
int dominant_axis(const V3& n);

// Cells whose (shifted) box can meet the coordinate range [mn, mx], with a margin for rounding;
// the SAT decides.
inline std::int64_t cell_lo(double mn, double nmax) {
  return static_cast<std::int64_t>(
      std::ceil(std::clamp(mn, -2.0, nmax + 2) + kShift - 1 - kMargin));
}
inline std::int64_t cell_hi(double mx, double nmax) {
  return static_cast<std::int64_t>(std::floor(std::clamp(mx, -2.0, nmax + 2) + kShift + kMargin));
}

// Shared, read-only state of one voxelization.
struct Context {
  const Mesh* mesh = nullptr;
  std::vector<texture::MipChain> mips;
  std::uint32_t n = 0;  // resolution
  V3 origin{};
  double scale = 1;         // grid cells per world unit
  std::uint32_t chunk = 0;  // chunk edge in cells
  std::uint32_t chunk_bits = 0;
  float blend_cutoff = 0.5f;  // VoxelizeSettings::blend_cutoff

  // Grid-space corners of triangle i; false when it has zero area (NaN-safe) or lies outside
  // the grid.
  bool grid_triangle(std::uint32_t i, V3 q[3]) const {
    const MeshTriangle& t = mesh->triangles[i];
    for (int c = 0; c < 3; ++c)
      for (int a = 0; a < 3; ++a) q[c][a] = (static_cast<double>(t.p[c][a]) - origin[a]) * scale;
    const double area = 0.5 * length(cross(sub(q[1], q[0]), sub(q[2], q[0])));
    if (!(area > 1e-14)) return false;
    const double nmax = static_cast<double>(n);
    for (int a = 0; a < 3; ++a) {
      const double mn = std::min({q[0][a], q[1][a], q[2][a]});
      const double mx = std::max({q[0][a], q[1][a], q[2][a]});
      if (mx < -kShift || mn > nmax + kShift) return false;
    }
    return true;
  }
};

// The voxels of one chunk, in Morton order.
struct ChunkOutput {
  std::uint64_t chunk_code = 0;
  std::size_t first_key = 0, last_key = 0;  // its range of bin keys
  std::vector<std::uint64_t> codes;
  std::vector<Rgb8> colors;
};

// A polygon in the plane, clipped from a projected triangle: at most 3 + 6 corners.
struct Polygon2 {
  int n = 0;
  double u[12], v[12];
};

// The part of `in` where a·u + b·v + c >= 0 (Sutherland-Hodgman against one half-plane).
inline void clip_half_plane(const Polygon2& in, double a, double b, double c, Polygon2& out) {
  out.n = 0;
  for (int i = 0; i < in.n; ++i) {
    const int j = i + 1 == in.n ? 0 : i + 1;
    const double di = a * in.u[i] + b * in.v[i] + c, dj = a * in.u[j] + b * in.v[j] + c;
    if (di >= 0) {
      out.u[out.n] = in.u[i];
      out.v[out.n] = in.v[i];
      ++out.n;
    }
    if ((di >= 0) != (dj >= 0)) {
      const double t = di / (di - dj);
      out.u[out.n] = in.u[i] + t * (in.u[j] - in.u[i]);
      out.v[out.n] = in.v[i] + t * (in.v[j] - in.v[i]);
      ++out.n;
    }
  }
}

// Area and centroid of a simple polygon (shoelace); for a sliver (area below 1e-12) whose
// centroid is unstable, the mean of its corners.
inline double polygon_area_centroid(const Polygon2& p, double& cu, double& cv) {
  double a2 = 0, su = 0, sv = 0;
  for (int i = 0; i < p.n; ++i) {
    const int j = i + 1 == p.n ? 0 : i + 1;
    const double x = p.u[i] * p.v[j] - p.u[j] * p.v[i];
    a2 += x;
    su += (p.u[i] + p.u[j]) * x;
    sv += (p.v[i] + p.v[j]) * x;
  }
  if (std::abs(a2) > 1e-12) {
    cu = su / (3 * a2);
    cv = sv / (3 * a2);
  } else {  // a sliver: its corners' mean is a point of it, the centroid formula is not stable
    cu = cv = 0;
    for (int i = 0; i < p.n; ++i) {
      cu += p.u[i];
      cv += p.v[i];
    }
    if (p.n > 0) {
      cu /= p.n;
      cv /= p.n;
    }
  }
  return 0.5 * std::abs(a2);
}

// Voxelizes chunks, one at a time, on the thread that owns it. Per cell of the chunk (local
// Morton index): the summed piece area and area-weighted linear color, and an occupancy bit.
class ChunkVoxelizer {
 public:
  explicit ChunkVoxelizer(const Context& ctx)
      : ctx_(ctx), acc_(std::size_t{1} << 3 * ctx.chunk_bits), occ_((acc_.size() + 63) / 64, 0) {}

  // Voxelizes the chunk `out.chunk_code` from the triangles of `keys` (low 32 bits) into
  // out.codes / out.colors. Deterministic: each cell sums its pieces in triangle key order.
  void run(std::span<const std::uint64_t> keys, ChunkOutput& out);

 private:
  struct Acc {
    float w = 0, r = 0, g = 0, b = 0;
  };

  // cover()'s constants for the current triangle: its candidate cells in the chunk, its plane
  // nrm · p = d, the plane's k as a function of (u, v) (k = w00 + gu·u + gv·v), and the edge
  // functions of its projection along k (a·u + b·v + c, positive inside, with a tolerance).
  struct CoverFrame {
    std::int64_t lo[3], hi[3];
    double d = 0, sign = 1, inv_nk = 0, gu = 0, gv = 0;
    double ea[3], eb[3], ec[3], etol[3];
    std::array<std::array<double, 3>, 3> tri;
  };
  // The projected triangle inside one column's unit square (column coordinates), with its area,
  // centroid and range along k.
  struct ColumnPiece {
    Polygon2 poly;
    double area = 0, cu = 0, cv = 0, kmin = 0, kmax = 0;
  };

  bool setup(std::uint32_t tri);
  void color_at(double b1, double b2, float out[4]) const;
  void cover();
  // The frame; false when the triangle's box misses the chunk.
  bool cover_setup(CoverFrame& f) const;
  // The cells v_lo..v_hi of the strip iu that the projected triangle covers where its plane is
  // inside the chunk along k (one cell of slack); false when none.
  bool strip_range(const CoverFrame& f, std::int64_t iu, std::int64_t& v_lo,
                   std::int64_t& v_hi) const;
  // The triangle's pieces in the cells of column (iu, iv) that it overlaps (SAT).
  void cover_column(const CoverFrame& f, std::int64_t iu, std::int64_t iv, std::int64_t v_hi);
  // Prefetches the accumulators of column (iu, iv), whose plane height at its corner is w00.
  void prefetch_column(const CoverFrame& f, std::int64_t iu, std::int64_t iv, double w00);
  // The column's piece: the whole square when `interior`, else the triangle clipped to it.
  void column_piece(bool interior, double fu, double fv, double w00, double wmin, double wmax,
                    const CoverFrame& f, ColumnPiece& out) const;
  void add_piece(std::uint32_t idx, double projected, double cu, double cv, double iu, double iv);
  std::uint32_t local_index(const std::int64_t cell[3]) const {
    return static_cast<std::uint32_t>(
        morton_encode3(static_cast<std::uint32_t>(cell[0] - base_[0]),
                       static_cast<std::uint32_t>(cell[1] - base_[1]),
                       static_cast<std::uint32_t>(cell[2] - base_[2])));
  }

  const Context& ctx_;
  std::vector<Acc> acc_;
  std::vector<std::uint64_t> occ_;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> missing_;  // (cell, triangle): no area
  std::int64_t base_[3]{}, top_[3]{};  // the chunk's cells: base_ .. top_ inclusive

  // The current triangle.
  std::uint32_t tri_ = 0;
  const MeshTriangle* t_ = nullptr;
  const Material* mat_ = nullptr;
  const texture::MipChain* chain_ = nullptr;
  V3 q_[3]{};
  float lod_ = 0;
  float alpha_cut_ = -1;  // pieces with alpha below this are dropped; < 0: opaque material
  // Its edges from corner 0 and normal (e1 × e2), the projection along the normal's dominant
  // axis k, for barycentric coordinates, and the factor from projected to true area.
  int k_ = 0, u_ = 1, v_ = 2;
  double det_ = 1, area_scale_ = 1;
  V3 e1_{}, e2_{}, nrm_{};
};

}  // namespace voxdag::voxelizer
