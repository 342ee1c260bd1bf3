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
  if (!scene) return report_error(scene.error());
  const std::vector<Rgb8> colors = scene->decoded_colors();
  if (colors.empty()) return print_error(fmt::format("{}: the file holds no colors", o.file), 1);
  const ColorLayoutImage img = color_layout_image(colors);
  if (img.pixels.size() < colors.size()) {
    return print_error(
        fmt::format("{}: {} colors are too many for one image", o.file, colors.size()), 1);
  }
  if (auto w = write_png_rgb(o.output, img.pixels, img.width, img.height); !w) {
    return report_error(with_file(w.error(), o.output));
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
