// Ray caster driver: trace_dag, occluded_dag, shading with shadows and AO, and the tiled
// parallel render loop with antialiasing.
#include "voxdag/render.hpp"

#include "voxdag/beam.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <numbers>

#include <fmt/format.h>
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "core/vec3.hpp"
#include "render/sampling.hpp"

namespace voxdag {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr std::uint32_t kMaxSamples = 256;
constexpr std::uint32_t kTagPixel = 1, kTagAo = 2;  // purposes of render_sampling::hash

// ambient x ao + (1 - ambient) x Lambert x light, the factor shade() applies in linear light.
float shade_factor(const Vec3& light_dir, std::uint32_t axis, int normal, double light, double ao) {
  const double lambert = std::max(0.0, light_dir[axis % 3] * normal);
  return static_cast<float>(kAmbient * ao + (1.0 - kAmbient) * lambert * light);
}

// albedo x f in linear light, back to sRGB.
Rgb8 scale_linear(Rgb8 c, float f) {
  return {linear_to_srgb(srgb_to_linear(c.r) * f), linear_to_srgb(srgb_to_linear(c.g) * f),
          linear_to_srgb(srgb_to_linear(c.b) * f)};
}

// What the secondary rays of a render need.
struct Lighting {
  Vec3 dir;  // towards the light, unit
  bool shadows;
  std::uint32_t ao_rays;
  double ao_range;
  std::uint32_t levels;  // of the DAG: cell sizes of LOD hits
};

struct RayCounts {
  std::uint64_t shadow = 0, ao = 0;
};

// The shading factor of a primary hit (shade_factor) with its shadow and AO rays traced from a
// point kFaceOffset off the hit face, each starting in the hit's path (trace_ray's `path`: the
// origin lies in or next to the hit's brick, so the rays skip the descent from the root). Sample
// k of pixel (px, py) picks the AO pattern's shift.
template <DagView V>
float light_factor(const V& view, const Lighting& l, const Ray& ray, const RayHit& h,
                   const StartNode<typename V::Node>& path, std::uint32_t px, std::uint32_t py,
                   std::uint32_t k, RayCounts& counts) {
  const double lambert = std::max(0.0, l.dir[h.axis] * h.normal);
  if (!l.shadows && l.ao_rays == 0) return shade_factor(l.dir, h.axis, h.normal, 1, 1);
  const Vec3 p = secondary_origin(ray, h, l.levels);
  double light = 1;
  if (l.shadows && lambert > 0) {
    ++counts.shadow;
    if (occluded_ray(view, Ray{p, l.dir}, {}, &path)) light = 0;
  }
  double ao = 1;
  if (l.ao_rays > 0) {
    TraceOptions opt;
    opt.t_max = l.ao_range;
    std::uint32_t open = 0;
    for (std::uint32_t j = 0; j < l.ao_rays; ++j) {
      open += !occluded_ray(view, Ray{p, ao_direction(h, px, py, k, j, l.ao_rays)}, opt, &path);
    }
    counts.ao += l.ao_rays;
    ao = static_cast<double>(open) / l.ao_rays;
  }
  return shade_factor(l.dir, h.axis, h.normal, light, ao);
}

// The settings of a render that do not depend on the camera, checked against the DAG and its
// colors. O(1). Errors: kInvalidArgument for a bad size, LOD, sample or AO count, AO range, beam
// block, up axis or geometry variant; kCorrupt when the decoder's size differs from the slot
// count.
Result<void> check_settings(const Dag& dag, const ColorDecoder& colors, const RenderSettings& s) {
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
  if (s.spp < 1 || s.spp > kMaxSamples) {
    return bad(fmt::format("render: {} samples per pixel outside [1, {}]", s.spp, kMaxSamples));
  }
  if (s.ao_rays > kMaxSamples) {
    return bad(fmt::format("render: {} AO rays per hit outside [0, {}]", s.ao_rays, kMaxSamples));
  }
  if (!(s.ao_range >= 0) || !std::isfinite(s.ao_range)) {
    return bad(fmt::format("render: AO range {} must be a positive number of voxels (0: auto)",
                           s.ao_range));
  }
  if (s.beam_block > 64) {
    return bad(fmt::format("render: beam block {} outside [0, 64] pixels", s.beam_block));
  }
  if (s.up_axis > 2) return bad(fmt::format("render: up axis {} is not 0, 1 or 2", s.up_axis));
  if (colors.size() != dag.slot_count()) {
    return fail(ErrorCode::kCorrupt, fmt::format("render: {} colors for {} color slots",
                                                 colors.size(), dag.slot_count()));
  }
  if (s.geometry && (s.geometry->voxel_count() != dag.voxel_count() ||
                     s.geometry->slot_count() != dag.slot_count() ||
                     s.geometry->levels() != dag.levels() || s.geometry->mips() != dag.mips())) {
    return bad("render: the DAG variant to trace does not hold the same voxels as the DAG");
  }
  return {};
}

// The camera of a render: settings.camera, else the view fitted to the occupied cells;
// validated. O(occupied cells of depth <= 5). Errors: kInvalidArgument for a bad fov or camera.
Result<Camera> render_camera(const Dag& dag, const RenderSettings& s) {
  Camera camera;
  if (s.camera) {
    camera = *s.camera;
  } else {
    if (!(s.fov_deg > 0 && s.fov_deg < 180)) {
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("camera: fov {} outside (0, 180) degrees", s.fov_deg));
    }
    camera = fit_camera(occupied_cells(dag), dag.resolution(), s.view, s.fov_deg,
                        static_cast<double>(s.width) / s.height, s.up_axis);
  }
  VOXDAG_RETURN_IF_ERROR(validate_camera(camera));
  return camera;
}

// What the pixels of one render share (read-only in the tile loop) and where they write: the
// result's per-pixel vectors, sized, each pixel written by one task.
struct ImageJob {
  const RenderSettings& s;
  const ColorDecoder& colors;
  CameraFrame frame;
  TraceOptions opt;            // of the primary rays (LOD)
  Lighting light;              // secondary rays
  bool beam;                   // the beam pre-pass per block of s.beam_block pixels
  BeamSettings beam_settings;  // with the LOD of opt
  RenderResult& r;
};

// One pixel (px, py): its s.spp samples traced from the block's start (beam.hpp; distance 0:
// from the root entry), each hit's color decoded and shaded with its shadow and AO rays
// (light_factor, starting in the hit's path), and the pixel's hit, albedo and color written to
// job.r. `path` is the last hit's path (trace_ray's, whose slot bases the next hit reuses), kept
// by the caller across the pixels of a tile. O(spp x (1 + secondary rays)) traversals; no
// allocation. Counts the secondary rays into `counts`.
template <DagView V>
void trace_pixel(const V& view, const ImageJob& job, std::uint32_t px, std::uint32_t py,
                 const BlockStart<typename V::Node>& start, StartNode<typename V::Node>& path,
                 RayCounts& counts) {
  const RenderSettings& s = job.s;
  RenderResult& r = job.r;
  const std::size_t i = static_cast<std::size_t>(py) * s.width + px;
  float acc[3] = {0, 0, 0};
  for (std::uint32_t k = 0; k < s.spp; ++k) {
    double fx = px + 0.5, fy = py + 0.5;
    if (s.spp > 1) {
      double s0, s1, u, v;
      render_sampling::unit_pair(render_sampling::hash(px, py, 0, kTagPixel), s0, s1);
      render_sampling::stratified(k, s.spp, s0, s1, u, v);
      fx = px + u;
      fy = py + v;
    }
    const Ray ray = frame_ray_at(job.frame, s.width, s.height, fx, fy);
    TraceOptions ray_opt = job.opt;
    ray_opt.t_start = beam_t_start(start.distance, ray.dir);
    const RayHit h = trace_ray(view, ray, ray_opt, &start.node, &path);
    Rgb8 a = s.background;
    float f = 1;
    if (h.hit) {
      a = job.colors.at(h.slot);
      f = light_factor(view, job.light, ray, h, path, px, py, k, counts);
    }
    if (k == 0) {
      r.hits[i] = h;
      r.albedo[i] = a;
    }
    if (s.spp == 1) {  // exact sRGB background, no averaging
      r.color[i] = h.hit ? scale_linear(a, f) : a;
      return;
    }
    acc[0] += srgb_to_linear(a.r) * f;
    acc[1] += srgb_to_linear(a.g) * f;
    acc[2] += srgb_to_linear(a.b) * f;
  }
  const float inv = 1.0f / static_cast<float>(s.spp);
  r.color[i] = {linear_to_srgb(acc[0] * inv), linear_to_srgb(acc[1] * inv),
                linear_to_srgb(acc[2] * inv)};
}

// One tile: its blocks of s.beam_block pixels (16 without the pre-pass), each with its
// BlockStart (block_start: one cone walk and the start path), then their pixels row by row, one
// hit path carried from pixel to pixel. Cost: the blocks' cone walks plus trace_pixel per pixel;
// no allocation.
template <DagView V>
void trace_tile(const V& view, const ImageJob& job, const tbb::blocked_range2d<std::uint32_t>& tile,
                RayCounts& counts) {
  using Start = BlockStart<typename V::Node>;
  const RenderSettings& s = job.s;
  const std::uint32_t step = job.beam ? s.beam_block : 16;
  StartNode<typename V::Node> path;  // the last hit's (trace_pixel)
  for (std::uint32_t y0 = tile.rows().begin(); y0 < tile.rows().end(); y0 += step) {
    const std::uint32_t y1 = std::min(y0 + step, tile.rows().end());
    for (std::uint32_t x0 = tile.cols().begin(); x0 < tile.cols().end(); x0 += step) {
      const std::uint32_t x1 = std::min(x0 + step, tile.cols().end());
      const Start start = job.beam ? block_start(view, job.frame, s.width, s.height, x0, y0, x1, y1,
                                                 job.beam_settings)
                                   : Start{};
      for (std::uint32_t py = y0; py < y1; ++py) {
        for (std::uint32_t px = x0; px < x1; ++px)
          trace_pixel(view, job, px, py, start, path, counts);
      }
    }
  }
}

// The whole image: 16x16 tiles over the arena's threads (simple partitioner: the same tiles
// whatever the thread count, so the image is deterministic). Returns the secondary rays traced.
template <DagView V>
RayCounts trace_image(const V& view, const ImageJob& job, tbb::task_arena& arena) {
  std::atomic<std::uint64_t> shadow{0}, ao{0};
  arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range2d<std::uint32_t>(0, job.s.height, 16, 0, job.s.width, 16),
        [&](const tbb::blocked_range2d<std::uint32_t>& tile) {
          RayCounts counts;
          trace_tile(view, job, tile, counts);
          shadow += counts.shadow;
          ao += counts.ao;
        },
        tbb::simple_partitioner());
  });
  return RayCounts{.shadow = shadow, .ao = ao};
}

}  // namespace

RayHit trace_dag(const Dag& dag, const Ray& ray, const TraceOptions& opt) {
  return visit_view(dag, [&](const auto& v) { return trace_ray(v, ray, opt); });
}

bool occluded_dag(const Dag& dag, const Ray& ray, const TraceOptions& opt) {
  return visit_view(dag, [&](const auto& v) { return occluded_ray(v, ray, opt); });
}

Vec3 secondary_origin(const Ray& ray, const RayHit& h, std::uint32_t levels) {
  Vec3 p;
  for (int a = 0; a < 3; ++a) p[a] = ray.origin[a] + h.t * ray.dir[a];
  const std::uint32_t corner[3] = {h.x, h.y, h.z};
  const double size = std::ldexp(1.0, static_cast<int>(levels - h.level));
  p[h.axis] = corner[h.axis] + (h.normal > 0 ? size : 0.0) + h.normal * kFaceOffset;
  return p;
}

Vec3 ao_direction(const RayHit& h, std::uint32_t px, std::uint32_t py, std::uint32_t sample,
                  std::uint32_t j, std::uint32_t n) {
  double s0, s1, u, v;
  render_sampling::unit_pair(render_sampling::hash(px, py, sample, kTagAo), s0, s1);
  render_sampling::stratified(j, n, s0, s1, u, v);
  return render_sampling::cosine_direction(h.axis, h.normal, u, v);
}

double default_ao_range(const Bounds& b) {
  std::uint32_t extent = 0;
  for (int a = 0; a < 3; ++a) extent = std::max(extent, b.hi[a] - b.lo[a]);
  return std::max(4.0, extent / 32.0);
}

Vec3 light_direction(std::uint32_t up_axis) {
  return from_z_up(vec3::normalize(kLightDir), up_axis < 3 ? up_axis : 2);
}

Rgb8 shade(Rgb8 albedo, std::uint32_t axis, int normal, std::uint32_t up_axis, double light,
           double ao) {
  return scale_linear(albedo, shade_factor(light_direction(up_axis), axis, normal, light, ao));
}

Result<RenderResult> render(const Dag& dag, const ColorDecoder& colors, const RenderSettings& s) {
  VOXDAG_RETURN_IF_ERROR(check_settings(dag, colors, s));
  RenderResult r;
  r.width = s.width;
  r.height = s.height;
  VOXDAG_ASSIGN_OR_RETURN(r.camera, render_camera(dag, s));
  if (s.ao_rays > 0) {
    r.ao_range = s.ao_range > 0 ? s.ao_range : default_ao_range(occupied_bounds(dag));
  }
  const std::size_t n = static_cast<std::size_t>(s.width) * s.height;
  r.hits.resize(n);
  r.albedo.resize(n);
  r.color.resize(n);
  TraceOptions opt;
  opt.lod_per_t = s.lod_pixels * 2.0 * std::tan(0.5 * r.camera.fov_deg * kPi / 180.0) / s.height;
  // The beam pre-pass gives each block of primary rays a safe start and a start path; with LOD
  // its cone walk also stops where a ray may stop (the rays have unit directions).
  const ImageJob job{.s = s,
                     .colors = colors,
                     .frame = camera_frame(r.camera, s.width, s.height),
                     .opt = opt,
                     .light = Lighting{.dir = light_direction(s.up_axis),
                                       .shadows = s.shadows,
                                       .ao_rays = s.ao_rays,
                                       .ao_range = r.ao_range,
                                       .levels = dag.levels()},
                     .beam = s.beam_block > 0,
                     .beam_settings = {.lod_per_distance = dag.mips() ? opt.lod_per_t : 0},
                     .r = r};
  const auto start = std::chrono::steady_clock::now();
  tbb::task_arena arena(s.threads ? static_cast<int>(s.threads) : tbb::task_arena::automatic);
  const RayCounts counts =
      s.geometry ? trace_image(PackedView(*s.geometry), job, arena)
                 : visit_view(dag, [&](const auto& view) { return trace_image(view, job, arena); });
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  r.primary_rays = static_cast<std::uint64_t>(n) * s.spp;
  r.shadow_rays = counts.shadow;
  r.ao_rays = counts.ao;
  return r;
}

}  // namespace voxdag
