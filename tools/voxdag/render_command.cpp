// voxdag render: ray-casts a .vdag into a PNG (plus optional depth and normal PNGs).
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "voxdag/process_stats.hpp"
#include "voxdag/render.hpp"
#include "voxdag/render_png.hpp"
#include "voxdag/up_axis.hpp"

namespace voxdag::cli {
namespace {

// The shaded image as PNG bytes on stdout (render -o -).
Result<void> write_color_png_to_stdout(const RenderResult& r) {
  auto png = encode_png_rgb(r.color, r.width, r.height);
  VOXDAG_RETURN_IF_ERROR(png);
  if (std::fwrite(png->data(), 1, png->size(), stdout) != png->size() || std::fflush(stdout) != 0) {
    return tl::unexpected(Error{ErrorCode::kIo, "writing the PNG to stdout failed", "-"});
  }
  return {};
}

// Splits "a,b,c" into exactly `count` finite numbers; nullopt otherwise.
std::optional<std::vector<double>> parse_numbers(const std::string& text, std::size_t count) {
  std::vector<double> out;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t comma = std::min(text.find(',', pos), text.size());
    const std::string item = text.substr(pos, comma - pos);
    if (item.empty()) return std::nullopt;
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(item, &used);
    } catch (...) {
      return std::nullopt;
    }
    if (used != item.size() || !std::isfinite(v)) return std::nullopt;
    out.push_back(v);
    pos = comma + 1;
  }
  if (out.size() != count) return std::nullopt;
  return out;
}

// The output paths: PNG only; "-" writes the image to stdout. 0, or the usage exit code.
int check_outputs(const RenderOptions& o) {
  if (int c = check_output(o.output, "render -o", {".png"}, true); c != 0) return c;
  if (!o.depth.empty()) {
    if (int c = check_output(o.depth, "render --depth", {".png"}); c != 0) return c;
  }
  if (!o.normals.empty()) {
    if (int c = check_output(o.normals, "render --normals", {".png"}); c != 0) return c;
  }
  return 0;
}

// The options as RenderSettings (the up axis aside, which needs the file); each out-of-range
// value is a usage error. 0, or the usage exit code.
int fill_settings(const RenderOptions& o, RenderSettings& s) {
  s.width = o.width;
  s.height = o.height;
  s.fov_deg = o.fov;
  s.lod_pixels = o.lod;
  s.threads = o.threads;
  s.shadows = o.shadows;
  s.ao_rays = o.ao;
  s.ao_range = o.ao_range;
  s.spp = o.spp;
  if (o.width < 1 || o.width > 16384 || o.height < 1 || o.height > 16384) {
    return usage_error(
        fmt::format("--width/--height {}x{}: each must be in [1, 16384]", o.width, o.height));
  }
  if (o.spp < 1 || o.spp > 256) return usage_error(fmt::format("--spp {}: not in [1, 256]", o.spp));
  if (o.ao > 256) return usage_error(fmt::format("--ao {}: not in [0, 256]", o.ao));
  if (!(o.ao_range >= 0) || !std::isfinite(o.ao_range)) {
    return usage_error(
        fmt::format("--ao-range {}: must be a positive number of voxels", o.ao_range));
  }
  if (!(o.fov > 0 && o.fov < 180)) {
    return usage_error(fmt::format("--fov {}: not in (0, 180) degrees", o.fov));
  }
  auto view = parse_view_name(o.view);
  if (!view) return usage_error(view.error().message);
  s.view = *view;
  if (!o.camera.empty()) {
    const auto v = parse_numbers(o.camera, 9);
    if (!v)
      return usage_error("--camera needs 9 comma-separated numbers ex,ey,ez,tx,ty,tz,ux,uy,uz");
    const auto& n = *v;
    s.camera = Camera{{n[0], n[1], n[2]}, {n[3], n[4], n[5]}, {n[6], n[7], n[8]}, o.fov};
    if (auto ok = validate_camera(*s.camera); !ok) {
      return usage_error(fmt::format("--camera {}: {}", o.camera, ok.error().message));
    }
  }
  if (!o.background.empty()) {
    const auto v = parse_numbers(o.background, 3);
    auto ok = [](double c) { return c >= 0 && c <= 255 && c == std::floor(c); };
    if (!v || !ok((*v)[0]) || !ok((*v)[1]) || !ok((*v)[2])) {
      return usage_error("--background needs r,g,b with integers 0-255");
    }
    s.background = {static_cast<std::uint8_t>((*v)[0]), static_cast<std::uint8_t>((*v)[1]),
                    static_cast<std::uint8_t>((*v)[2])};
  }
  return 0;
}

// The color PNG (or stdout), and the depth and normal PNGs asked for. 0, or the error's code.
int write_outputs(const RenderOptions& o, const RenderResult& image) {
  if (auto w =
          o.output == "-" ? write_color_png_to_stdout(image) : write_color_png(o.output, image);
      !w) {
    return report_error(w.error());
  }
  if (!o.depth.empty()) {
    if (auto w = write_depth_png(o.depth, image); !w) return report_error(w.error());
  }
  if (!o.normals.empty()) {
    if (auto w = write_normal_png(o.normals, image); !w) return report_error(w.error());
  }
  return 0;
}

// What a render measured: seconds to open the file and CPU seconds of the render itself.
struct RenderCosts {
  double open_seconds = 0, cpu_seconds = 0;
};

// The report, as JSON (--json) or lines (unless --quiet), on `report`.
void print_report(std::FILE* report, const GlobalOptions& g, const RenderOptions& o,
                  const RenderSettings& s, const RenderResult& image, RenderCosts costs) {
  std::uint64_t hits = 0;
  for (const RayHit& h : image.hits) hits += h.hit;
  const Camera& c = image.camera;
  const std::string camera = fmt::format(
      "{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f}", c.eye[0], c.eye[1],
      c.eye[2], c.target[0], c.target[1], c.target[2], c.up[0], c.up[1], c.up[2]);
  const auto rays = static_cast<double>(image.rays());
  const double cpu = costs.cpu_seconds;
  if (o.json) {
    nlohmann::json j{{"file", o.file},
                     {"output", o.output},
                     {"width", image.width},
                     {"height", image.height},
                     {"rays", image.rays()},
                     {"hits", hits},
                     {"seconds", image.seconds},
                     {"open_seconds", costs.open_seconds},
                     {"cpu_seconds", cpu},
                     {"mrays_per_cpu_second", cpu > 0 ? rays / cpu / 1e6 : 0.0},
                     {"mrays_per_second", image.mrays_per_second()},
                     {"camera", camera},
                     {"fov", c.fov_deg},
                     {"up_axis", std::string(1, "xyz"[s.up_axis])},
                     {"lod", o.lod},
                     {"spp", o.spp},
                     {"shadows", o.shadows},
                     {"ao", o.ao},
                     {"ao_range", image.ao_range},
                     {"primary_rays", image.primary_rays},
                     {"shadow_rays", image.shadow_rays},
                     {"ao_rays", image.ao_rays}};
    fmt::print(report, "{}\n", j.dump());
  } else if (!g.quiet) {
    fmt::print(report, "rendered  {}x{} ({:.1f}% hit) -> {}\n", image.width, image.height,
               100.0 * hits / image.hits.size(), o.output);
    fmt::print(report, "rays      {} primary ({} per pixel), {} shadow, {} AO (range {:.1f})\n",
               image.primary_rays, o.spp, image.shadow_rays, image.ao_rays, image.ao_range);
    fmt::print(report,
               "time      {:.3f} s render ({:.2f} Mrays/s; {:.3f} CPU s, {:.2f} Mrays per CPU s), "
               "{:.3f} s open\n",
               image.seconds, image.mrays_per_second(), cpu, cpu > 0 ? rays / cpu / 1e6 : 0.0,
               costs.open_seconds);
    fmt::print(report, "camera    --camera {} --fov {}\n", camera, c.fov_deg);
  }
}

}  // namespace

int run_render(const GlobalOptions& g, const RenderOptions& o) {
  if (int c = check_outputs(o); c != 0) return c;
  RenderSettings s;
  if (int c = fill_settings(o, s); c != 0) return c;
  const auto t0 = std::chrono::steady_clock::now();
  auto scene = Scene::open(o.file, {.verify_colors = true});
  if (!scene) return report_error(scene.error());
  if (!o.up.empty()) {
    auto up = parse_up_axis(o.up);
    if (!up) return usage_error(up.error().message);
    s.up_axis = *up;
  } else {
    auto up = metadata_up_axis(scene->metadata_json());
    if (!up) return report_error(with_file(up.error(), o.file));
    s.up_axis = up->value_or(2);
  }
  RenderCosts costs;
  costs.open_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu0 = process_cpu_seconds();
  s.geometry = scene->contents().variant.get();  // trace the stored DAG variant, if any
  auto image = render(scene->dag(), scene->colors(), s);
  costs.cpu_seconds = process_cpu_seconds() - cpu0;
  if (!image) return report_error(with_file(image.error(), o.file));
  if (int c = write_outputs(o, *image); c != 0) return c;
  // "-" put the image on stdout: the report goes to stderr.
  print_report(o.output == "-" ? stderr : stdout, g, o, s, *image, costs);
  return 0;
}

}  // namespace voxdag::cli
