// voxdag/camera.hpp — pinhole cameras, primary rays and automatic framing of a DAG.
//
// World space is voxel space: voxel (x, y, z) fills the unit cube [x, x+1) x [y, y+1) x [z, z+1),
// the whole grid is [0, N]^3 with N = Dag::resolution(). The scenes voxdag builds are z-up; other
// up axes (up_axis.hpp) rotate the automatic views (auto_camera, from_z_up).
//
// Thread safety: every function here is reentrant. Errors: only validate_camera and
// parse_view_name fail, with kInvalidArgument.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "voxdag/dag.hpp"
#include "voxdag/error.hpp"

namespace voxdag {

using Vec3 = std::array<double, 3>;

struct Ray {
  Vec3 origin{0, 0, 0};
  Vec3 dir{0, 0, 1};  // need not be unit length; t is measured in multiples of it
};

// A direction given for z up, rotated so that z goes to `up_axis` (0 x, 1 y, 2 z): for y up
// (a, b, c) becomes (a, c, -b), for x up (c, a, b). O(1).
inline Vec3 from_z_up(const Vec3& v, std::uint32_t up_axis) {
  if (up_axis == 1) return {v[0], v[2], -v[1]};
  if (up_axis == 0) return {v[2], v[0], v[1]};
  return v;
}

struct Camera {
  Vec3 eye{0, 0, 0}, target{0, 0, 1}, up{0, 0, 1};
  double fov_deg = 50;  // vertical field of view in degrees, (0, 180)
};

enum class ViewName : std::uint8_t { kFront, kIso, kTop };

// Parses "front", "iso", "top"; kInvalidArgument otherwise.
Result<ViewName> parse_view_name(std::string_view name);

// Occupied bounds of a DAG in voxel units: [lo, hi) per axis. Exact for grids up to 2^9
// (it descends to bricks), else the bounds of the occupied nodes of level min(L - 2, 7).
// Cost at most 8^7 node visits. An empty DAG gives empty = true and the whole grid.
struct Bounds {
  std::array<std::uint32_t, 3> lo{0, 0, 0}, hi{0, 0, 0};
  bool empty = true;
};
Bounds occupied_bounds(const Dag& dag);

// The occupied cells of a DAG at depth min(levels - 2, max_depth) below the root (cubes of
// 2^(levels - depth) voxels), in Morton order: a coarse outline of the scene for framing.
// Cost O(cells · depth) node visits; at most 8^max_depth cells (max_depth <= 7).
struct CellBox {
  std::array<std::uint32_t, 3> lo{0, 0, 0};
  std::uint32_t size = 0;
};
std::vector<CellBox> occupied_cells(const Dag& dag, std::uint32_t max_depth = 5);

// The camera from the named direction (as auto_camera) nearest to the scene whose frustum holds
// every corner of `cells` (the whole grid when empty), shifted sideways so that the projected
// extent is centered: the eye is moved back by 5% of its distance. Exact for the corner set: the
// smallest distance over all sideways shifts is found in closed form per image axis. O(cells).
Camera fit_camera(std::span<const CellBox> cells, std::uint32_t resolution, ViewName view,
                  double fov_deg, double aspect, std::uint32_t up_axis = 2);

// A camera framing `bounds` (whole grid when empty) from the named direction. For z up: front
// looks along +y (the eye on the -y side), iso from the (+x, -y, +z) corner, both with z up, top
// down -z with y up. For another up axis the same views are rotated so that z goes to the up
// axis: for y up a direction (a, b, c) becomes (a, c, -b) (front looks along -z from the +z
// side, iso from the (+x, +y, +z) corner, top down -y with -z up), for x up (c, a, b). The eye is
// the nearest one (plus 5%) whose frustum holds all 8 corners of the bounds. O(1).
Camera auto_camera(const Bounds& bounds, std::uint32_t resolution, ViewName view, double fov_deg,
                   double aspect, std::uint32_t up_axis = 2);

// Checks a camera: finite values, fov in (0, 180), eye != target, up not parallel to the view
// direction. kInvalidArgument naming the problem.
Result<void> validate_camera(const Camera& camera);

// The primary ray through the center of pixel (px, py) of a width x height image (row 0 at the
// top), with a unit direction. Precondition: validate_camera(camera). O(1).
Ray camera_ray(const Camera& camera, std::uint32_t width, std::uint32_t height, std::uint32_t px,
               std::uint32_t py);

// The per-image part of camera_ray (unit basis, tan of the half field of view, aspect), so that
// a renderer computes it once per image. Precondition: validate_camera(camera). O(1).
struct CameraFrame {
  Vec3 eye, fwd, right, up;
  double th = 0, aspect = 1;
};
CameraFrame camera_frame(const Camera& camera, std::uint32_t width, std::uint32_t height);

// camera_ray through a precomputed frame: the same ray, bit for bit. O(1).
Ray frame_ray(const CameraFrame& frame, std::uint32_t width, std::uint32_t height, std::uint32_t px,
              std::uint32_t py);

// The ray through image point (fx, fy) in pixel units (pixel (px, py) spans [px, px + 1) x
// [py, py + 1); frame_ray is frame_ray_at(px + 0.5, py + 0.5), bit for bit). Antialiasing
// samples use it. O(1).
Ray frame_ray_at(const CameraFrame& frame, std::uint32_t width, std::uint32_t height, double fx,
                 double fy);

}  // namespace voxdag
