#include "commands.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "progress_bar.hpp"
#include "voxdag/format.hpp"
#include "voxdag/image_codec.hpp"
#include "voxdag/inspect.hpp"
#include "voxdag/io.hpp"
#include "voxdag/metadata.hpp"
#include "voxdag/metrics.hpp"
#include "voxdag/render_png.hpp"
#include "voxdag/render.hpp"
#include "voxdag/up_axis.hpp"

namespace voxdag::cli {

void apply_global_options(const GlobalOptions& g) {
  set_codec_library_diagnostics(g.verbose);  // libjxl's traces only with --verbose
}
namespace {

// The .vdag path for `input` when building into the folder `dir`: dir/<stem>.vdag.
std::string output_in_folder(const std::string& dir, const std::string& input) {
  return (std::filesystem::path(dir) / std::filesystem::path(input).stem()).string() + ".vdag";
}

int build_one(const GlobalOptions& g, const BuildOptions& o, const std::string& input,
              const std::string& output) {
  BuildSettings settings = o.settings;
  ProgressBar bar(!g.quiet);
  settings.progress = bar.callback();
  // Temporary files of a --memory build go beside the output unless --spill-dir says otherwise.
  if (settings.spill_dir.empty()) {
    settings.spill_dir = std::filesystem::absolute(output).parent_path();
  }
  auto variant = parse_dag_variant(o.dag);
  if (!variant) return report_error(variant.error());
  auto contents = build_from_file(input, settings);
  bar.finish();
  if (!contents) return report_error(contents.error());
  if (auto v = set_dag_variant(*contents, *variant); !v) return report_error(v.error());
  if (auto w = write_vdag(output, *contents); !w) return report_error(w.error());
  print_built(o.json, output, *contents);
  return 0;
}

}  // namespace

int run_build(const GlobalOptions& g, BuildOptions& o) {
  auto index = parse_index_variant(o.index);
  if (!index) return report_error(index.error());
  o.settings.index = *index;
  o.settings.import.max_memory = g.max_memory;
  if (!o.up.empty()) {
    auto up = parse_up_axis(o.up);
    if (!up) return usage_error(up.error().message);
    o.settings.up_axis = *up;
  }
  if (o.lossy) o.settings.codec = kLossyCodec;
  if (!o.part.empty() || o.mpi) {
    // The default and --lossy are auto specs, which a partitioned build refuses: the block
    // codec's lossless or 38.5 dB mode instead (an explicit --codec auto:... is refused).
    if (!o.codec_given) o.settings.codec = o.lossy ? kPartLossyCodec : kPartDefaultCodec;
    if (o.inputs.size() != 1) return usage_error("--part and --mpi take one input");
    if (!o.part.empty() && o.mpi) return usage_error("--part and --mpi exclude each other");
    return o.mpi ? run_build_mpi(g, o) : run_build_part(g, o);
  }
  std::error_code ec;
  const bool folder =
      o.inputs.size() > 1 || o.output.ends_with('/') || std::filesystem::is_directory(o.output, ec);
  if (!folder) {
    if (int c = check_output(o.output, "build -o", {".vdag"}); c != 0) return c;
    return build_one(g, o, o.inputs[0], o.output);
  }
  if (o.output == "-") return check_output(o.output, "build -o", {});
  // Several inputs into a folder: each one's errors are reported and the others still built.
  std::filesystem::create_directories(o.output, ec);
  if (ec) {
    return report_error(Error{ErrorCode::kIo,
                              fmt::format("cannot create the output folder: {}", ec.message()),
                              o.output});
  }
  int worst = 0;
  for (const std::string& input : o.inputs) {
    const std::string out = output_in_folder(o.output, input);
    if (!g.quiet && !o.json)
      fmt::print("{}== {} -> {}\n", &input == &o.inputs[0] ? "" : "\n", input, out);
    worst = std::max(worst, build_one(g, o, input, out));
  }
  return worst;
}

int run_export(const GlobalOptions&, const ExportOptions& o) {
  if (int c = check_output(o.output, "export -o", {".ply", ".vox"}); c != 0) return c;
  auto scene = Scene::open(o.file, {.verify_colors = true});  // reads every color anyway
  if (!scene) return report_error(scene.error());
  const std::string ext = lower_extension(o.output);
  const VoxelSet voxels = scene->voxels();
  auto r = ext == ".ply" ? export_ply(voxels, o.output, o.ascii) : export_vox(voxels, o.output);
  if (!r) return report_error(r.error());
  spdlog::info("wrote {} voxels to {}", grouped(voxels.size()), o.output);
  return 0;
}

int run_recode(const GlobalOptions&, const RecodeOptions& o) {
  if (int c = check_output(o.output, "recode -o", {".vdag"}); c != 0) return c;
  auto scene = Scene::open(o.file, {.verify_colors = true});  // reads every color anyway
  if (!scene) return report_error(scene.error());
  if (o.codec.empty() && o.dag.empty()) return usage_error("recode: give --codec, --dag or both");
  // --dag alone keeps the color payload byte for byte (no color error to report).
  Scene::Recoded recoded;
  if (o.codec.empty()) {
    recoded.contents = scene->contents();
  } else {
    auto r = scene->recode(o.codec);
    if (!r) return report_error(r.error());
    recoded = std::move(*r);
  }
  VdagContents& contents = recoded.contents;
  if (!o.dag.empty()) {
    auto variant = parse_dag_variant(o.dag);
    if (!variant) return report_error(variant.error());
    if (auto v = set_dag_variant(contents, *variant); !v) return report_error(v.error());
  }
  if (auto w = write_vdag(o.output, contents); !w) return report_error(w.error());
  // Error of the new colors against the file's previous colors (the reference when it was raw),
  // as the recode measured it.
  const std::optional<ColorErrorStats>& err = recoded.quality.error;
  const std::uint64_t colors = contents.color_count;
  const std::uint64_t old_bytes = scene->contents().payload_size();
  const std::uint64_t new_bytes = contents.payload_size();
  nlohmann::json j{{"input", o.file},
                   {"output", o.output},
                   {"from_codec", scene->codec()},
                   {"to_codec", o.codec.empty() ? scene->codec() : scene_info(contents).codec_spec},
                   {"colors", colors},
                   {"bytes_before", old_bytes},
                   {"bytes_after", new_bytes},
                   {"bits_per_color", bits_per_color(new_bytes, colors)}};
  if (err) {
    j["rgb_psnr"] = err->rgb_psnr;
    j["y_psnr"] = err->y_psnr;
    j["max_euclidean_error"] = err->max_euclidean_error;
  }
  if (o.json) {
    fmt::print("{}\n", j.dump(2));
    return 0;
  }
  fmt::print("{} -> {}: {} colors, {} -> {} ({:.3f} bits/color)\n", scene->codec(), contents.codec,
             grouped(colors), human_bytes(old_bytes), human_bytes(new_bytes),
             bits_per_color(new_bytes, colors));
  if (err) {
    fmt::print("error vs. the previous colors: RGB-PSNR {:.2f} dB, Y-PSNR {:.2f} dB, max {:.4f}\n",
               err->rgb_psnr, err->y_psnr, err->max_euclidean_error);
  }
  return 0;
}

int run_demo(const GlobalOptions& g, const DemoOptions& o) {
  if (int c = check_output(o.output, "demo -o", {".vdag"}); c != 0) return c;
  if (o.resolution < 16 || o.resolution > 4096 || (o.resolution & (o.resolution - 1))) {
    return usage_error(
        fmt::format("demo resolution {} must be a power of two in [16, 4096]", o.resolution));
  }
  const auto levels = static_cast<std::uint32_t>(std::countr_zero(o.resolution));
  spdlog::info("voxdag demo: a procedural terrain, sphere and torus at {}^3", o.resolution);
  const VoxelSet voxels = demo_voxels(levels);
  BuildSettings s;
  s.mips = o.mips;
  ProgressBar bar(!g.quiet);
  s.progress = bar.callback();
  auto contents = build_contents(voxels, s, "built-in demo scene");
  bar.finish();
  if (!contents) return report_error(contents.error());
  if (auto w = write_vdag(o.output, *contents); !w) return report_error(w.error());
  auto scene = Scene::from_contents(std::move(*contents));
  if (!scene) return report_error(scene.error());
  print_info(o.output, scene->contents());
  // A few queries, as a user would make them.
  fmt::print("\nsample queries (voxdag query {} X Y Z):\n", o.output);
  const std::uint32_t n = o.resolution;
  const std::uint32_t probes[][3] = {
      {n / 2, n / 2, 0}, {n * 5 / 8, n * 7 / 16, n * 7 / 16}, {n - 1, n - 1, n - 1}};
  for (const auto& p : probes) {
    // Walk down from the top of the column to the first voxel, so the probe hits something.
    std::optional<Rgb8> c;
    std::uint32_t z = n;
    while (z-- > 0 && !(c = scene->color(p[0], p[1], z))) {
    }
    if (c) {
      fmt::print("  ({}, {}, {})  rgb {} {} {}\n", p[0], p[1], z, c->r, c->g, c->b);
    } else {
      fmt::print("  ({}, {}, *)  empty column\n", p[0], p[1]);
    }
  }
  // And a picture: the iso view, ray-cast from the DAG and its color stream.
  const std::string png = std::filesystem::path(o.output).replace_extension(".png").string();
  RenderSettings rs;
  rs.width = 1024;
  rs.height = 768;
  auto image = render(scene->dag(), scene->colors(), rs);
  if (!image) return report_error(image.error());
  if (auto w = write_color_png(png, *image); !w) return report_error(w.error());
  fmt::print("\nrendered {} ({}x{}, {:.2f} s)\n", png, rs.width, rs.height, image->seconds);
  fmt::print("\nnext: voxdag info {} --json   voxdag render {} -o view.png --view top\n", o.output,
             o.output);
  return 0;
}

int run_diff(const GlobalOptions&, const DiffOptions& o) {
  auto a = Scene::open(o.a);
  if (!a) return report_error(a.error());
  auto b = Scene::open(o.b);
  if (!b) return report_error(b.error());
  auto d = diff_scenes(*a, *b);
  if (!d) return report_error(d.error());
  if (o.json) {
    nlohmann::json j{{"a", o.a},
                     {"b", o.b},
                     {"resolution_a", d->resolution_a},
                     {"resolution_b", d->resolution_b},
                     {"common", d->common},
                     {"only_a", d->only_a},
                     {"only_b", d->only_b},
                     {"same_voxels", d->same_voxels()},
                     {"identical", d->identical()}};
    if (d->colors) {
      // +inf PSNR (identical colors) is not JSON: null.
      auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nullptr; };
      j["rgb_psnr"] = num(d->colors->rgb_psnr);
      j["y_psnr"] = num(d->colors->y_psnr);
      j["max_abs_error"] = d->colors->max_abs_error;
      j["max_euclidean_error"] = d->colors->max_euclidean_error;
    }
    fmt::print("{}\n", j.dump());
    return 0;
  }
  if (d->resolution_a != d->resolution_b) {
    fmt::print("grids     differ: {}^3 vs {}^3 (no voxel compared)\n", d->resolution_a,
               d->resolution_b);
  }
  fmt::print("voxels    {}: {} in both, {} only in {}, {} only in {}\n",
             d->same_voxels() ? "same" : "differ", grouped(d->common), grouped(d->only_a), o.a,
             grouped(d->only_b), o.b);
  if (d->colors && d->colors->mse == 0) {
    fmt::print("colors    identical over the {} common voxels\n", grouped(d->common));
  } else if (d->colors) {
    fmt::print(
        "colors    RGB-PSNR {:.2f} dB, Y-PSNR {:.2f} dB, max error {} ({:.4f}) over the {} "
        "common voxels\n",
        d->colors->rgb_psnr, d->colors->y_psnr, d->colors->max_abs_error,
        d->colors->max_euclidean_error, grouped(d->common));
  }
  return 0;
}

std::optional<int> unregistered_codec(std::string_view) {
  return std::nullopt;  // every codec is registered here (voxdag::voxdag)
}

}  // namespace voxdag::cli
