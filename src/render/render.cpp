// Ray caster driver: trace_dag, shading, and the tiled parallel render loop.
#include "voxdag/render.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include <fmt/format.h>
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "voxelize/vec3.hpp"

namespace voxdag {
namespace {

constexpr double kPi = std::numbers::pi;

}  // namespace

RayHit trace_dag(const Dag& dag, const Ray& ray, const TraceOptions& opt) {
  return visit_view(dag, [&](const auto& v) { return trace_ray(v, ray, opt); });
}

Rgb8 shade(Rgb8 albedo, std::uint32_t axis, int normal, std::uint32_t up_axis) {
  static const Vec3 lights[3] = {from_z_up(vec3::normalize(kLightDir), 0),
                                 from_z_up(vec3::normalize(kLightDir), 1),
                                 vec3::normalize(kLightDir)};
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
  visit_view(dag, [&](const auto& view) {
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
