// Ray caster driver: camera, automatic framing, shading, and the tiled parallel render loop.
#include "voxdag/render.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <nlohmann/json.hpp>

#include "voxdag/morton.hpp"

namespace voxdag {
namespace {

Vec3 sub(const Vec3& a, const Vec3& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
Vec3 add(const Vec3& a, const Vec3& b) {
  return {a[0] + b[0], a[1] + b[1], a[2] + b[2]};
}
Vec3 scale(const Vec3& a, double s) {
  return {a[0] * s, a[1] * s, a[2] * s};
}
double dot(const Vec3& a, const Vec3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 normalize(const Vec3& a) {
  const double n = std::sqrt(dot(a, a));
  return n > 0 ? scale(a, 1.0 / n) : a;
}

constexpr double kPi = 3.14159265358979323846;

// A direction given for z up, rotated so that z goes to `up_axis` (see auto_camera).
Vec3 from_z_up(const Vec3& v, std::uint32_t up_axis) {
  if (up_axis == 1) return {v[0], v[2], -v[1]};
  if (up_axis == 0) return {v[2], v[0], v[1]};
  return v;
}

// Bounds of the occupied cells, descending to `max_depth` (bricks give exact voxel bounds).
template <DagView V>
void collect_bounds(const V& v, std::uint32_t node, std::uint32_t depth, std::uint32_t x,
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
  std::uint32_t rank = 0;
  for (std::uint32_t c = 0; c < 8; ++c) {
    if (!((mask >> c) & 1)) continue;
    collect_bounds(v, v.child(node, rank++), depth + 1, x + (c & 1) * half,
                   y + ((c >> 1) & 1) * half, z + ((c >> 2) & 1) * half, max_depth, b);
  }
}

template <class F>
auto with_view(const Dag& dag, F&& f) {
  if (dag.index_variant() == IndexVariant::kPrefix) return f(PrefixView(dag));
  return f(CountsView(dag));
}

bool finite3(const Vec3& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

}  // namespace

RayHit trace_dag(const Dag& dag, const Ray& ray, const TraceOptions& opt) {
  return with_view(dag, [&](const auto& v) { return trace_ray(v, ray, opt); });
}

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
  with_view(dag, [&](const auto& v) {
    collect_bounds(v, v.root(), 0, 0, 0, 0, max_depth, b);
    return 0;
  });
  return b;
}

Result<std::uint32_t> parse_up_axis(std::string_view name) {
  if (name == "x") return 0u;
  if (name == "y") return 1u;
  if (name == "z") return 2u;
  return fail(ErrorCode::kInvalidArgument,
              fmt::format("unknown up axis '{}' (expected x, y or z)", name));
}

Result<std::optional<std::uint32_t>> metadata_up_axis(std::string_view metadata_json) {
  const auto meta = nlohmann::json::parse(metadata_json, nullptr, /*allow_exceptions=*/false);
  if (!meta.is_object() || !meta.contains("up_axis")) return std::optional<std::uint32_t>{};
  const auto& v = meta["up_axis"];
  if (v.is_string()) {
    if (auto a = parse_up_axis(v.get<std::string>())) return std::optional<std::uint32_t>(*a);
  }
  return fail(ErrorCode::kCorrupt,
              fmt::format("META: up_axis {} is not \"x\", \"y\" or \"z\"", v.dump()));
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
  Vec3 dir{0, -1, 0};  // from the target towards the eye
  cam.up = {0, 0, 1};
  if (view == ViewName::kIso) {
    dir = normalize(Vec3{1, -1, 1});
  } else if (view == ViewName::kTop) {
    dir = {0, 0, 1};
    cam.up = {0, 1, 0};
  }
  // The views above are for z up; rotate them so that z goes to the up axis.
  dir = from_z_up(dir, up_axis);
  cam.up = from_z_up(cam.up, up_axis);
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

namespace {

// The per-image part of camera_ray, computed once per render.
struct CameraFrame {
  Vec3 eye, fwd, right, up;
  double th, aspect;
};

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
  const double u = (2.0 * (px + 0.5) / width - 1.0) * f.th * f.aspect;
  const double v = (1.0 - 2.0 * (py + 0.5) / height) * f.th;
  Ray r;
  r.origin = f.eye;
  r.dir = normalize(add(f.fwd, add(scale(f.right, u), scale(f.up, v))));
  return r;
}

}  // namespace

Ray camera_ray(const Camera& c, std::uint32_t width, std::uint32_t height, std::uint32_t px,
               std::uint32_t py) {
  return frame_ray(camera_frame(c, width, height), width, height, px, py);
}

Rgb8 shade(Rgb8 albedo, std::uint32_t axis, int normal, std::uint32_t up_axis) {
  static const Vec3 lights[3] = {from_z_up(normalize(kLightDir), 0),
                                 from_z_up(normalize(kLightDir), 1), normalize(kLightDir)};
  const Vec3& light = lights[up_axis < 3 ? up_axis : 2];
  const double lambert = std::max(0.0, light[axis % 3] * normal);
  const auto k = static_cast<float>(kAmbient + (1.0 - kAmbient) * lambert);
  return {linear_to_srgb(srgb_to_linear(albedo.r) * k),
          linear_to_srgb(srgb_to_linear(albedo.g) * k),
          linear_to_srgb(srgb_to_linear(albedo.b) * k)};
}

Result<RenderResult> render(const Dag& dag, const ColorDecoder& colors, const RenderSettings& s) {
  auto bad = [](std::string m) { return fail(ErrorCode::kInvalidArgument, std::move(m)); };
  if (s.width < 1 || s.width > 16384 || s.height < 1 || s.height > 16384) {
    return bad(fmt::format("render: image size {}x{} outside [1, 16384]", s.width, s.height));
  }
  if (!(s.lod_pixels >= 0) || !std::isfinite(s.lod_pixels)) {
    return bad(fmt::format("render: lod {} must be a non-negative number", s.lod_pixels));
  }
  if (s.lod_pixels > 0 && !dag.mips()) {
    return bad("render: --lod needs colors at all levels (build with --mips)");
  }
  if (colors.size() != dag.slot_count()) {
    return fail(ErrorCode::kCorrupt, fmt::format("render: {} colors for {} color slots",
                                                 colors.size(), dag.slot_count()));
  }
  RenderResult r;
  r.width = s.width;
  r.height = s.height;
  if (s.camera) {
    r.camera = *s.camera;
  } else {
    if (!(s.fov_deg > 0 && s.fov_deg < 180)) {
      return bad(fmt::format("camera: fov {} outside (0, 180) degrees", s.fov_deg));
    }
    if (s.up_axis > 2) return bad(fmt::format("render: up axis {} is not 0, 1 or 2", s.up_axis));
    r.camera = auto_camera(occupied_bounds(dag), dag.resolution(), s.view, s.fov_deg,
                           static_cast<double>(s.width) / s.height, s.up_axis);
  }
  if (auto ok = validate_camera(r.camera); !ok) return tl::unexpected(ok.error());

  const std::size_t n = static_cast<std::size_t>(s.width) * s.height;
  r.hits.resize(n);
  r.albedo.resize(n);
  r.color.resize(n);
  TraceOptions opt;
  opt.lod_per_t = s.lod_pixels * 2.0 * std::tan(0.5 * r.camera.fov_deg * kPi / 180.0) / s.height;

  const CameraFrame frame = camera_frame(r.camera, s.width, s.height);
  const auto start = std::chrono::steady_clock::now();
  tbb::task_arena arena(s.threads ? static_cast<int>(s.threads) : tbb::task_arena::automatic);
  with_view(dag, [&](const auto& view) {
    arena.execute([&] {
      tbb::parallel_for(
          tbb::blocked_range2d<std::uint32_t>(0, s.height, 16, 0, s.width, 16),
          [&](const tbb::blocked_range2d<std::uint32_t>& tile) {
            for (std::uint32_t py = tile.rows().begin(); py < tile.rows().end(); ++py) {
              for (std::uint32_t px = tile.cols().begin(); px < tile.cols().end(); ++px) {
                const std::size_t i = static_cast<std::size_t>(py) * s.width + px;
                const RayHit h = trace_ray(view, frame_ray(frame, s.width, s.height, px, py), opt);
                r.hits[i] = h;
                if (h.hit) {
                  const Rgb8 a = colors.at(h.slot);
                  r.albedo[i] = a;
                  r.color[i] = shade(a, h.axis, h.normal, s.up_axis);
                } else {
                  r.albedo[i] = s.background;
                  r.color[i] = s.background;
                }
              }
            }
          },
          tbb::simple_partitioner());
    });
    return 0;
  });
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

}  // namespace voxdag
