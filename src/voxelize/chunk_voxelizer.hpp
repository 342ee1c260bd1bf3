// The chunk voxelizer (private to the voxelize module): one cubic sub-volume of the grid,
// voxelized from its triangles into dense per-cell accumulators. voxelize.cpp bins the
// triangles, runs chunks in parallel and hands them out in Morton order (see voxelize.hpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "voxdag/color.hpp"
#include "voxdag/mesh.hpp"
#include "voxdag/morton.hpp"
#include "voxelize/texture.hpp"
#include "voxelize/vec3.hpp"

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
// Spacing of the sample grid, in cells (below the voxel size even on a 45° slope).
constexpr double kSpacing = 0.5;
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

// Voxelizes chunks, one at a time, on the thread that owns it. Per cell of the chunk (local
// Morton index): the summed sample weight and weighted linear color, a mark saying which
// triangle last enumerated (even) or sampled (odd) it, and an occupancy bit.
class ChunkVoxelizer {
 public:
  explicit ChunkVoxelizer(const Context& ctx)
      : ctx_(ctx),
        acc_(std::size_t{1} << 3 * ctx.chunk_bits),
        mark_(acc_.size(), 0),
        occ_((acc_.size() + 63) / 64, 0) {}

  // Voxelizes the chunk `out.chunk_code` from the triangles of `keys` (low 32 bits) into
  // out.codes / out.colors. Deterministic: triangles in key order, samples in grid order.
  void run(std::span<const std::uint64_t> keys, ChunkOutput& out);

 private:
  struct Acc {
    float w = 0, r = 0, g = 0, b = 0;
  };

  bool setup(std::uint32_t tri);
  void color_at(double b1, double b2, float out[3]) const;
  void enumerate();
  template <class F>
  std::uint64_t for_each_sample(const double lo[3], const double hi[3], F&& f) const;
  void sample();
  std::uint32_t local_index(const std::int64_t cell[3]) const {
    return static_cast<std::uint32_t>(
        morton_encode3(static_cast<std::uint32_t>(cell[0] - base_[0]),
                       static_cast<std::uint32_t>(cell[1] - base_[1]),
                       static_cast<std::uint32_t>(cell[2] - base_[2])));
  }
  void next_stamp() {
    if (stamp_ >= 0x7FFFFFFEu) {  // marks would wrap: start over
      std::fill(mark_.begin(), mark_.end(), 0u);
      stamp_ = 0;
    }
    ++stamp_;
  }

  const Context& ctx_;
  std::vector<Acc> acc_;
  std::vector<std::uint32_t> mark_;
  std::vector<std::uint64_t> occ_;
  std::vector<std::uint32_t> cells_;  // cells the current triangle covers (local indices)
  std::vector<std::pair<std::uint32_t, std::uint32_t>> missing_;  // (cell, triangle) unsampled
  std::uint32_t stamp_ = 0;            // marks 2·stamp (enumerated) and 2·stamp + 1 (sampled)
  std::int64_t base_[3]{}, top_[3]{};  // the chunk's cells: base_ .. top_ inclusive

  // The current triangle.
  std::uint32_t tri_ = 0;
  const MeshTriangle* t_ = nullptr;
  const Material* mat_ = nullptr;
  const texture::MipChain* chain_ = nullptr;
  V3 q_[3]{};
  float lod_ = 0;
};

}  // namespace voxdag::voxelizer
