// voxdag/beam.hpp — the beam pre-pass of primary rays: one safe start distance per pixel block.
//
// Primary rays of a pinhole camera share their origin (the eye), and the rays of a small pixel
// block (8x8) lie inside a narrow cone around their mean direction. One coarse walk of that cone
// through the DAG finds a distance before which none of them can enter an occupied voxel: the
// least distance from the eye to an occupied node that meets the cone, the nodes taken down to
// about the cone's width (Laine & Karras 2010, section 6, "beam optimization", here made
// conservative by testing a cone that holds every ray instead of sampling corner rays). Each ray
// then starts its walk there (TraceOptions::t_start), skipping the empty space in front of the
// block, and its hit is unchanged in every field.
//
// The bound is exact arithmetic up to rounding, and the start is taken a relative 1e-9 before
// it, far more than the rounding of the walk's plane parameters (a few 1e-16 relative), so a
// ray never starts past the voxel it hits. Blocks whose cone meets no occupied node get an
// infinite start: their rays miss at once.
//
// Thread safety: every function here is reentrant; views are immutable.
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>

#include "voxdag/camera.hpp"
#include "voxdag/dag_view.hpp"
#include "voxdag/render.hpp"

namespace voxdag {

// A cone from `origin` around the unit `axis` with half angle theta < 60 degrees.
struct Beam {
  Vec3 origin{}, axis{};
  double cos_half = 1, sin_half = 0, tan_half = 0;
};

// The cone from `origin` around the normalized mean of `dirs` that holds every direction in
// `dirs` (each need not be unit length) and so every ray from `origin` whose direction is a
// positive combination of them; its half angle is padded by 1e-7 radians against rounding.
// nullopt when dirs is empty, a direction is zero or not finite, or the half angle is 60 degrees
// or more (the pre-pass would not pay). O(dirs.size()), no allocation.
std::optional<Beam> make_beam(const Vec3& origin, std::span<const Vec3> dirs);

// The beam of the pixel block [x0, x1) x [y0, y1) of a width x height image seen through
// `frame` (camera.hpp): the cone holding the rays through the block's four corners, which holds
// every ray through a point of the block (frame_ray_at, pixel centers and antialiasing samples
// alike). Precondition: x0 < x1 <= width, y0 < y1 <= height. O(1).
std::optional<Beam> block_beam(const CameraFrame& frame, std::uint32_t width, std::uint32_t height,
                               std::uint32_t x0, std::uint32_t y0, std::uint32_t x1,
                               std::uint32_t y1);

// How finely the pre-pass looks. A node is taken as solid (its distance is the bound) when its
// size is at most max(min_cell, width_factor x the cone's diameter at the node's distance), or,
// with LOD, when a ray from the origin could stop at it: its size is below lod_per_distance x
// the distance of its farthest corner. The defaults look down to voxels where the cone is
// narrower than 4 voxels: a finer walk costs more per block but gives a bound nearer the
// surface and a deeper start node, which pays most on close views (docs/render.md, "Beam
// settings"); 4 and 1 (bricks, the cone's width) were the earlier defaults.
struct BeamSettings {
  std::uint32_t min_cell = 1;  // voxels: 1, 2 (brick sub-cubes), 4 (bricks) or more
  double width_factor = 0.25;
  // The LOD threshold per unit distance of the rays that will start at the bound: for rays of
  // unit direction TraceOptions::lod_per_t (the ray parameter is the distance). 0: no LOD.
  double lod_per_distance = 0;
};

// The ray parameter where a ray of direction `dir` from the beam's origin starts for a beam
// distance `distance` (beam_distance): distance / |dir|, less a relative 1e-9. O(1).
inline double beam_t_start(double distance, const Vec3& dir) {
  if (!(distance > 0)) return 0;
  if (std::isinf(distance)) return distance;
  const double len = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
  return distance / len * (1 - 1e-9);
}

namespace beam_detail {

// Squared distance from the point p to the box of center p + v and half size `half` (all
// three axes). O(1).
inline double center_box_distance2(const Vec3& v, double half) {
  double d2 = 0;
  for (int a = 0; a < 3; ++a) {
    const double d = std::max(std::abs(v[a]) - half, 0.0);
    d2 += d * d;
  }
  return d2;
}

// Squared distance from p to the farthest point of the box [lo, lo + size]^3. O(1).
inline double box_far_distance2(const Vec3& p, const std::uint32_t (&lo)[3], std::uint32_t size) {
  double d2 = 0;
  for (int a = 0; a < 3; ++a) {
    const double d = std::max(std::abs(lo[a] - p[a]), std::abs(lo[a] + double(size) - p[a]));
    d2 += d * d;
  }
  return d2;
}

// The ball around a box of one level, for meets_cone: half the box's size, the radius (half the
// diagonal, padded against rounding), its square, r / sin(theta) and its square.
struct LevelBall {
  double half = 0, r = 0, r2 = 0, back = 0, back2 = 0;
};

// The LevelBall of boxes of size 2^scale (scale <= 20) for the cone `b`. O(1).
inline LevelBall level_ball(const Beam& b, std::uint32_t scale) {
  LevelBall l;
  l.half = 0.5 * static_cast<double>(1u << scale);
  l.r = l.half * 1.7320508075688774 * (1 + 1e-9) + 1e-9;
  l.r2 = l.r * l.r;
  l.back = l.r / b.sin_half;
  l.back2 = l.back * l.back;
  return l;
}

// Whether the ball `l` around the box of center b.origin + v meets the cone: the exact
// sphere-cone test (Eberly, "Intersection of a Sphere and a Cone"): the center lies in the cone
// moved back by r / sin(theta) along its axis, and, when it lies behind the apex's normal cone,
// within r of the apex. Conservative for the box. O(1), no square root.
inline bool meets_cone(const Beam& b, const Vec3& v, const LevelBall& l) {
  const double len2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
  if (len2 <= l.r2) return true;  // the apex is inside the ball
  const double along = v[0] * b.axis[0] + v[1] * b.axis[1] + v[2] * b.axis[2];
  // Center relative to the moved apex origin - (r / sin) axis.
  const double along_u = along + l.back;
  if (along_u <= 0) return false;
  const double len2_u = len2 + 2 * l.back * along + l.back2;
  if (along_u * along_u < len2_u * b.cos_half * b.cos_half) return false;
  // Inside the moved cone; behind the apex (-along >= |v| sin(theta)) the ball must hold the
  // apex, tested above.
  if (along <= 0 && along * along >= len2 * b.sin_half * b.sin_half) return false;
  return true;
}

}  // namespace beam_detail

// The beam distance of `beam` through `v`: a distance d from the beam's origin such that no ray
// from the origin inside the cone meets an occupied voxel closer than d (so each such ray may
// start at beam_t_start(d, dir)); INFINITY when the cone meets no occupied node. A best-first
// walk from the root over the occupied nodes that meet the cone, nearest first, pruned by the
// best distance so far, that stops at nodes as small as `settings` says (bricks are split into
// sub-cubes and voxels from their mask, without memory reads). Cost: the nodes near the first
// occupied ones in the cone, typically tens to a few hundred node visits; a fixed stack of 8
// entries per level, no allocation.
template <DagView V>
double beam_distance(const V& v, const Beam& beam, const BeamSettings& settings = {}) {
  using Node = typename V::Node;
  if (v.empty()) return INFINITY;
  const std::uint32_t levels = v.levels();
  struct Item {
    Node node;            // inner node or brick (unused below the brick)
    std::uint64_t brick;  // the brick mask on the path (levels - depth <= 2)
    std::uint32_t lo[3];  // corner, voxels
    std::uint32_t depth;  // 0 = root; the cell's size is 2^(levels - depth)
    std::uint32_t bits;   // sub-cube bits below the brick (depth == levels - 1)
    double d2;            // squared distance from the origin
  };
  Item stack[8 * (kMaxLevels + 1)];
  std::uint32_t top = 0;
  double best2 = INFINITY;
  // The balls of the boxes of each depth (size 2^(levels - depth)).
  beam_detail::LevelBall ball[kMaxLevels + 1];
  for (std::uint32_t d = 0; d <= levels; ++d) ball[d] = beam_detail::level_ball(beam, levels - d);
  // Center of the box of corner lo at `depth`, relative to the apex.
  const auto center = [&](const std::uint32_t(&lo)[3], std::uint32_t depth) {
    return Vec3{(static_cast<double>(lo[0]) + ball[depth].half) - beam.origin[0],
                (static_cast<double>(lo[1]) + ball[depth].half) - beam.origin[1],
                (static_cast<double>(lo[2]) + ball[depth].half) - beam.origin[2]};
  };
  const std::uint32_t root_lo[3] = {0, 0, 0};
  const Vec3 root_v = center(root_lo, 0);
  if (!beam_detail::meets_cone(beam, root_v, ball[0])) return INFINITY;
  {
    Item root{.node = v.root(),
              .brick = 0,
              .lo = {0, 0, 0},
              .depth = 0,
              .bits = 0,
              .d2 = beam_detail::center_box_distance2(root_v, ball[0].half)};
    if (levels == 2) root.brick = v.brick(root.node);
    stack[top++] = root;
  }
  const double width_per_distance = 2 * beam.tan_half * settings.width_factor;
  while (top > 0) {
    const Item it = stack[--top];
    if (it.d2 >= best2) continue;
    const std::uint32_t size = 1u << (levels - it.depth);
    const double stop =
        std::max(static_cast<double>(settings.min_cell), width_per_distance * std::sqrt(it.d2));
    // With LOD: a ray may stop at the node when size < lod x its entry t, and that t (its
    // distance, for unit directions) is at most the farthest corner's; padded for rounding.
    const bool lod_stop =
        settings.lod_per_distance > 0 &&
        size < settings.lod_per_distance * (1 + 1e-6) *
                   std::sqrt(beam_detail::box_far_distance2(beam.origin, it.lo, size));
    if (size <= stop || size == 1 || lod_stop) {
      best2 = it.d2;
      continue;
    }
    // The occupied children: mask and handles per kind of node.
    const std::uint32_t half = size >> 1;
    std::uint32_t mask;
    const std::uint32_t brick_depth = levels - 2;
    if (it.depth < brick_depth) {
      mask = v.child_mask(it.node);
    } else if (it.depth == brick_depth) {
      mask = render_detail::brick_sub_cube_mask(it.brick);
    } else {
      mask = it.bits;
    }
    Item kids[8];
    std::uint32_t nk = 0;
    const beam_detail::LevelBall& kb = ball[it.depth + 1];
    for (std::uint32_t rest = mask, r = 0; rest != 0; rest &= rest - 1, ++r) {
      const auto c = static_cast<std::uint32_t>(std::countr_zero(rest));
      const std::uint32_t lo[3] = {it.lo[0] + (c & 1 ? half : 0), it.lo[1] + (c & 2 ? half : 0),
                                   it.lo[2] + (c & 4 ? half : 0)};
      const Vec3 kv = center(lo, it.depth + 1);
      const double d2 = beam_detail::center_box_distance2(kv, kb.half);
      if (d2 >= best2 || !beam_detail::meets_cone(beam, kv, kb)) continue;
      Item k{.node = it.node,
             .brick = it.brick,
             .lo = {lo[0], lo[1], lo[2]},
             .depth = it.depth + 1,
             .bits = 0,
             .d2 = d2};
      if (it.depth < brick_depth) {
        k.node = v.child(it.node, r);
        if (it.depth + 1 == brick_depth) k.brick = v.brick(k.node);
      } else if (it.depth == brick_depth) {
        k.bits = static_cast<std::uint32_t>(it.brick >> (8 * c)) & 0xff;
      }
      kids[nk++] = k;
    }
    // Nearest on top of the stack: insert each child below the nearer ones pushed before it.
    const std::uint32_t base = top;
    for (std::uint32_t j = 0; j < nk; ++j) {
      std::uint32_t at = top++;
      while (at > base && stack[at - 1].d2 < kids[j].d2) {
        stack[at] = stack[at - 1];
        --at;
      }
      stack[at] = kids[j];
    }
  }
  return std::sqrt(best2);
}

// The start node of the rays of `beam` that start at beam_t_start(distance, dir) (StartNode in
// render.hpp): the path from the root towards the point at that distance on the cone's axis,
// down to the deepest occupied node holding it (at most the brick). Each ray then begins in the
// deepest node of the path that holds its own start point (render.hpp checks it exactly), so
// the path only decides how much descent the rays skip. The root (depth 0) when distance is 0 or
// infinite or the point is outside the grid. O(levels) child fetches, no allocation.
template <DagView V>
StartNode<typename V::Node> beam_start_node(const V& v, const Beam& beam, double distance) {
  StartNode<typename V::Node> out;
  if (v.empty() || !(distance > 0) || std::isinf(distance)) return out;
  const std::uint32_t levels = v.levels();
  const double n = std::ldexp(1.0, static_cast<int>(levels));
  std::uint32_t point[3];
  for (int a = 0; a < 3; ++a) {
    const double p = beam.origin[a] + distance * (1 - 1e-9) * beam.axis[a];
    if (!(p >= 0 && p < n)) return out;
    point[a] = static_cast<std::uint32_t>(p);
  }
  auto node = v.root();
  std::uint64_t brick = levels == 2 ? v.brick(node) : 0;
  std::uint32_t mask = levels == 2 ? render_detail::brick_sub_cube_mask(brick) : v.child_mask(node);
  out.node[0] = node;
  out.mask[0] = mask;
  for (std::uint32_t depth = 0; depth + 2 < levels; ++depth) {
    const std::uint32_t bit = levels - 1 - depth;
    const std::uint32_t c =
        ((point[0] >> bit) & 1) | ((point[1] >> bit) & 1) << 1 | ((point[2] >> bit) & 1) << 2;
    if (!((mask >> c) & 1)) break;  // the point is in an empty child
    node = v.child_at(node, mask, c);
    if (depth + 1 == levels - 2) {
      brick = v.brick(node);
      mask = render_detail::brick_sub_cube_mask(brick);
    } else {
      mask = v.child_mask(node);
    }
    out.depth = depth + 1;
    out.node[depth + 1] = node;
    out.mask[depth + 1] = mask;
    out.brick = brick;
    for (int a = 0; a < 3; ++a) out.lo[a] = point[a] >> bit << bit;
  }
  return out;
}

// What the rays of one pixel block start from: the beam distance of the block's cone and the
// start node for it. Each ray of the block then runs trace_ray(v, ray, opt, &node) with
// opt.t_start = beam_t_start(distance, ray.dir).
template <class Node>
struct BlockStart {
  double distance = 0;  // 0: start at the root entry; INFINITY: every ray of the block misses
  StartNode<Node> node;
};

// The BlockStart of the pixel block [x0, x1) x [y0, y1) (block_beam, beam_distance,
// beam_start_node); distance 0 and the root when the block has no beam. Same preconditions as
// block_beam. Cost: one beam_distance and O(levels) child fetches; no allocation.
template <DagView V>
BlockStart<typename V::Node> block_start(const V& v, const CameraFrame& frame, std::uint32_t width,
                                         std::uint32_t height, std::uint32_t x0, std::uint32_t y0,
                                         std::uint32_t x1, std::uint32_t y1,
                                         const BeamSettings& settings = {}) {
  BlockStart<typename V::Node> b;
  if (const auto beam = block_beam(frame, width, height, x0, y0, x1, y1)) {
    b.distance = beam_distance(v, *beam, settings);
    b.node = beam_start_node(v, *beam, b.distance);
  }
  return b;
}

}  // namespace voxdag
