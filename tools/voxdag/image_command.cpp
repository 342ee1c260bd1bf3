// voxdag export-image: the color stream of a .vdag as the 2D Morton layout image (PNG), the
// picture the image codec compresses (docs/codecs.md).
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "voxdag/image_codec.hpp"
#include "voxdag/png.hpp"

namespace voxdag::cli {

int run_export_image(const GlobalOptions&, const ExportImageOptions& o) {
  if (int c = check_output(o.output, "export-image -o", {".png"}); c != 0) return c;
  auto scene = Scene::open(o.file, {.verify_colors = true});
  if (!scene) {
    fmt::print(stderr, "voxdag: error: {}\n", scene.error().to_string());
    return 1;
  }
  const std::vector<Rgb8> colors = scene->decoded_colors();
  if (colors.empty()) {
    fmt::print(stderr, "voxdag: error: {}: the file holds no colors\n", o.file);
    return 1;
  }
  const ColorLayoutImage img = color_layout_image(colors);
  if (img.pixels.size() < colors.size()) {
    fmt::print(stderr, "voxdag: error: {}: {} colors are too many for one image\n", o.file,
               colors.size());
    return 1;
  }
  if (auto w = write_png_rgb(o.output, img.pixels, img.width, img.height); !w) {
    fmt::print(stderr, "voxdag: error: {}\n", with_file(w.error(), o.output).to_string());
    return 1;
  }
  if (o.json) {
    nlohmann::json j{{"output", o.output},
                     {"width", img.width},
                     {"height", img.height},
                     {"colors", colors.size()},
                     {"codec", scene->codec()}};
    fmt::print("{}\n", j.dump(2));
  } else {
    spdlog::info("wrote {} ({}x{} pixels, {} colors in 2D Morton order, codec {})", o.output,
                 img.width, img.height, colors.size(), scene->codec());
  }
  return 0;
}

}  // namespace voxdag::cli
