// Cameras: view names, automatic framing of the occupied bounds, validation, primary rays.
#include "voxdag/camera.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "voxdag/dag_view.hpp"
#include "voxdag/morton.hpp"
#include "core/vec3.hpp"

namespace voxdag {
namespace {

using vec3::add;
using vec3::cross;
using vec3::dot;
using vec3::normalize;
using vec3::sub;
constexpr auto scale = vec3::mul;

constexpr double kPi = std::numbers::pi;

// Bounds of the occupied cells, descending to `max_depth` (bricks give exact voxel bounds).
template <DagView V>
void collect_bounds(const V& v, typename V::Node node, std::uint32_t depth, std::uint32_t x,
                    std::uint32_t y, std::uint32_t z, std::uint32_t max_depth, Bounds& b) {
  const std::uint32_t L = v.levels();
  auto extend = [&b](std::uint32_t x0, std::uint32_t y0, std::uint32_t z0, std::uint32_t size) {
    const std::uint32_t lo[3] = {x0, y0, z0};
    for (int a = 0; a < 3; ++a) {
      if (b.empty || lo[a] < b.lo[a]) b.lo[a] = lo[a];
      if (b.empty || lo[a] + size > b.hi[a]) b.hi[a] = lo[a] + size;
    }
    b.empty = false;
  };
  if (depth + 2 == L) {
    std::uint64_t m = v.brick(node);
    while (m) {
      const auto bit = static_cast<std::uint32_t>(std::countr_zero(m));
      m &= m - 1;
      const Coord3 c = morton_decode3(bit);
      extend(x + c.x, y + c.y, z + c.z, 1);
    }
    return;
  }
  const std::uint32_t half = 1u << (L - 1 - depth);
  if (depth == max_depth) {
    extend(x, y, z, 2 * half);
    return;
  }
  const std::uint32_t mask = v.child_mask(node);
  for (std::uint32_t c = 0; c < 8; ++c) {
    if (!((mask >> c) & 1)) continue;
    collect_bounds(v, v.child_at(node, mask, c), depth + 1, x + (c & 1) * half,
                   y + ((c >> 1) & 1) * half, z + ((c >> 2) & 1) * half, max_depth, b);
  }
}

template <DagView V>
void collect_cells(const V& v, typename V::Node node, std::uint32_t depth, std::uint32_t x,
                   std::uint32_t y, std::uint32_t z, std::uint32_t max_depth,
                   std::vector<CellBox>& out) {
  const std::uint32_t size = 1u << (v.levels() - depth);
  if (depth == max_depth) {
    out.push_back({{x, y, z}, size});
    return;
  }
  const std::uint32_t half = size / 2;
  const std::uint32_t mask = v.child_mask(node);
  for (std::uint32_t c = 0; c < 8; ++c) {
    if (!((mask >> c) & 1)) continue;
    collect_cells(v, v.child_at(node, mask, c), depth + 1, x + (c & 1) * half,
                  y + ((c >> 1) & 1) * half, z + ((c >> 2) & 1) * half, max_depth, out);
  }
}

// The direction from the target towards the eye and the up vector of a named view.
struct ViewBasis {
  Vec3 dir, up;
};
ViewBasis view_basis(ViewName view, std::uint32_t up_axis) {
  Vec3 dir{0, -1, 0};
  Vec3 up{0, 0, 1};
  if (view == ViewName::kIso) {
    dir = normalize(Vec3{1, -1, 1});
  } else if (view == ViewName::kTop) {
    dir = {0, 0, 1};
    up = {0, 1, 0};
  }
  // The views above are for z up; rotate them so that z goes to the up axis.
  return {from_z_up(dir, up_axis), from_z_up(up, up_axis)};
}

bool finite3(const Vec3& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

}  // namespace

Result<ViewName> parse_view_name(std::string_view name) {
  if (name == "front") return ViewName::kFront;
  if (name == "iso") return ViewName::kIso;
  if (name == "top") return ViewName::kTop;
  return fail(ErrorCode::kInvalidArgument,
              fmt::format("unknown view '{}' (expected front, iso or top)", name));
}

Bounds occupied_bounds(const Dag& dag) {
  Bounds b;
  if (dag.empty()) {
    b.hi = {dag.resolution(), dag.resolution(), dag.resolution()};
    return b;
  }
  const std::uint32_t max_depth = std::min<std::uint32_t>(dag.levels() - 2, 7);
  visit_view(dag, [&](const auto& v) {
    collect_bounds(v, v.root(), 0, 0, 0, 0, max_depth, b);
    return 0;
  });
  return b;
}

std::vector<CellBox> occupied_cells(const Dag& dag, std::uint32_t max_depth) {
  std::vector<CellBox> out;
  if (dag.empty()) return out;
  const std::uint32_t depth = std::min<std::uint32_t>({dag.levels() - 2, max_depth, 7});
  visit_view(dag, [&](const auto& v) {
    collect_cells(v, v.root(), 0, 0, 0, 0, depth, out);
    return 0;
  });
  return out;
}

Camera fit_camera(std::span<const CellBox> cells, std::uint32_t resolution, ViewName view,
                  double fov_deg, double aspect, std::uint32_t up_axis) {
  const CellBox whole{{0, 0, 0}, resolution};
  if (cells.empty()) cells = std::span<const CellBox>(&whole, 1);
  const ViewBasis basis = view_basis(view, up_axis);
  const Vec3 d = basis.dir;
  const Vec3 r = normalize(cross(scale(d, -1), basis.up));
  const Vec3 u = cross(r, scale(d, -1));
  const double tan_v = std::tan(0.5 * fov_deg * kPi / 180.0);
  const double tan_h = tan_v * std::max(aspect, 1e-6);
  // With the eye at C + a r + b u + s d and a corner at C + x r + y u + z d (C: the grid's
  // center), the corner is in the frustum when |x - a| <= tan_h (s - z) and |y - b| <=
  // tan_v (s - z), i.e. s >= max(X_hi - a, a - X_lo) / tan_h with X_hi = max(x + tan_h z) and
  // X_lo = min(x - tan_h z): smallest at a = (X_hi + X_lo) / 2. The same for b along u.
  const double half = 0.5 * resolution;
  const Vec3 center{half, half, half};
  double x_hi = -HUGE_VAL, x_lo = HUGE_VAL, y_hi = -HUGE_VAL, y_lo = HUGE_VAL;
  for (const CellBox& c : cells) {
    for (int k = 0; k < 8; ++k) {
      const Vec3 corner{double(c.lo[0]) + (k & 1 ? c.size : 0),
                        double(c.lo[1]) + (k & 2 ? c.size : 0),
                        double(c.lo[2]) + (k & 4 ? c.size : 0)};
      const Vec3 off = sub(corner, center);
      const double x = dot(off, r), y = dot(off, u), z = dot(off, d);
      x_hi = std::max(x_hi, x + tan_h * z);
      x_lo = std::min(x_lo, x - tan_h * z);
      y_hi = std::max(y_hi, y + tan_v * z);
      y_lo = std::min(y_lo, y - tan_v * z);
    }
  }
  const double a = 0.5 * (x_hi + x_lo), b = 0.5 * (y_hi + y_lo);
  const double s = std::max(0.5 * (x_hi - x_lo) / tan_h, 0.5 * (y_hi - y_lo) / tan_v);
  Camera cam;
  cam.fov_deg = fov_deg;
  cam.up = basis.up;
  cam.target = add(center, add(scale(r, a), scale(u, b)));
  // The target sits in the plane through the grid's center; the eye backs off 5% of its
  // distance to that plane (at least one voxel).
  cam.eye = add(cam.target, scale(d, std::max(1.0, 1.05 * s)));
  return cam;
}

Camera auto_camera(const Bounds& bounds, std::uint32_t resolution, ViewName view, double fov_deg,
                   double aspect, std::uint32_t up_axis) {
  Vec3 lo{0, 0, 0}, hi{double(resolution), double(resolution), double(resolution)};
  if (!bounds.empty) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = bounds.lo[a];
      hi[a] = bounds.hi[a];
    }
  }
  const Vec3 center = scale(add(lo, hi), 0.5);
  const double tan_v = std::tan(0.5 * fov_deg * kPi / 180.0);
  const double tan_h = tan_v * std::max(aspect, 1e-6);
  Camera cam;
  cam.fov_deg = fov_deg;
  cam.target = center;
  const ViewBasis basis = view_basis(view, up_axis);
  const Vec3 dir = basis.dir;  // from the target towards the eye
  cam.up = basis.up;
  // The nearest eye distance at which all 8 corners of the bounds are inside the frustum.
  const Vec3 right = normalize(cross(scale(dir, -1), cam.up));
  const Vec3 up = cross(right, scale(dir, -1));
  double dist = 1;
  for (int k = 0; k < 8; ++k) {
    const Vec3 corner{k & 1 ? hi[0] : lo[0], k & 2 ? hi[1] : lo[1], k & 4 ? hi[2] : lo[2]};
    const Vec3 off = sub(corner, center);
    const double need =
        dot(off, dir) + std::max(std::abs(dot(off, right)) / tan_h, std::abs(dot(off, up)) / tan_v);
    dist = std::max(dist, need);
  }
  dist *= 1.05;
  cam.eye = add(center, scale(dir, dist));
  return cam;
}

Result<void> validate_camera(const Camera& c) {
  auto bad = [](std::string m) { return fail(ErrorCode::kInvalidArgument, std::move(m)); };
  if (!finite3(c.eye) || !finite3(c.target) || !finite3(c.up) || !std::isfinite(c.fov_deg)) {
    return bad("camera: non-finite value");
  }
  if (!(c.fov_deg > 0 && c.fov_deg < 180)) {
    return bad(fmt::format("camera: fov {} outside (0, 180) degrees", c.fov_deg));
  }
  const Vec3 f = sub(c.target, c.eye);
  const double fl = std::sqrt(dot(f, f));
  if (!(fl > 0)) return bad("camera: eye and target coincide");
  const double ul = std::sqrt(dot(c.up, c.up));
  if (!(ul > 0)) return bad("camera: up vector is zero");
  const Vec3 r = cross(f, c.up);
  if (!(std::sqrt(dot(r, r)) > 1e-9 * fl * ul)) {
    return bad("camera: up vector is parallel to the view direction");
  }
  return {};
}

CameraFrame camera_frame(const Camera& c, std::uint32_t width, std::uint32_t height) {
  CameraFrame f;
  f.eye = c.eye;
  f.fwd = normalize(sub(c.target, c.eye));
  f.right = normalize(cross(f.fwd, c.up));
  f.up = cross(f.right, f.fwd);
  f.th = std::tan(0.5 * c.fov_deg * kPi / 180.0);
  f.aspect = static_cast<double>(width) / height;
  return f;
}

Ray frame_ray(const CameraFrame& f, std::uint32_t width, std::uint32_t height, std::uint32_t px,
              std::uint32_t py) {
  return frame_ray_at(f, width, height, px + 0.5, py + 0.5);
}

Ray frame_ray_at(const CameraFrame& f, std::uint32_t width, std::uint32_t height, double fx,
                 double fy) {
  const double u = (2.0 * fx / width - 1.0) * f.th * f.aspect;
  const double v = (1.0 - 2.0 * fy / height) * f.th;
  Ray r;
  r.origin = f.eye;
  r.dir = normalize(add(f.fwd, add(scale(f.right, u), scale(f.up, v))));
  return r;
}

Ray camera_ray(const Camera& c, std::uint32_t width, std::uint32_t height, std::uint32_t px,
               std::uint32_t py) {
  return frame_ray(camera_frame(c, width, height), width, height, px, py);
}

}  // namespace voxdag
