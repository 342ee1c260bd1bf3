// Render results as PNG files: the color image, depth and normals, through voxdag/png.hpp.
#include "voxdag/render_png.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "voxdag/io.hpp"

namespace voxdag {

Result<void> write_color_png(const std::filesystem::path& path, const RenderResult& r) {
  return write_png_rgb(path, r.color, r.width, r.height);
}

Result<void> write_depth_png(const std::filesystem::path& path, const RenderResult& r) {
  double lo = INFINITY, hi = -INFINITY;
  for (const RayHit& h : r.hits) {
    if (!h.hit) continue;
    lo = std::min(lo, h.t);
    hi = std::max(hi, h.t);
  }
  std::vector<std::uint16_t> s(r.hits.size(), 0);
  const double range = hi > lo ? hi - lo : 1.0;
  for (std::size_t i = 0; i < r.hits.size(); ++i) {
    if (!r.hits[i].hit) continue;
    const double f = (r.hits[i].t - lo) / range;  // 0 nearest .. 1 farthest
    s[i] = static_cast<std::uint16_t>(std::lround(65535.0 - f * 65534.0));
  }
  auto png = encode_png(s, r.width, r.height, 1, 16);
  if (!png) return tl::unexpected(with_file(png.error(), path.string()));
  return write_file_atomic(path, *png);
}

Result<void> write_normal_png(const std::filesystem::path& path, const RenderResult& r) {
  std::vector<Rgb8> px(r.hits.size(), Rgb8{0, 0, 0});
  for (std::size_t i = 0; i < r.hits.size(); ++i) {
    const RayHit& h = r.hits[i];
    if (!h.hit) continue;
    std::uint8_t c[3] = {128, 128, 128};
    c[h.axis % 3] = h.normal > 0 ? 255 : 0;
    px[i] = {c[0], c[1], c[2]};
  }
  return write_png_rgb(path, px, r.width, r.height);
}

}  // namespace voxdag
