// PNG encoding with libpng into memory, then an atomic write.
#include <png.h>

#include <algorithm>
#include <csetjmp>
#include <cstring>

#include <fmt/format.h>

#include "voxdag/io.hpp"
#include "voxdag/png.hpp"

namespace voxdag {
namespace {

struct PngSink {
  std::vector<std::uint8_t>* out;
};

void png_write_cb(png_structp png, png_bytep data, png_size_t size) {
  auto* sink = static_cast<PngSink*>(png_get_io_ptr(png));
  sink->out->insert(sink->out->end(), data, data + size);
}
void png_flush_cb(png_structp) {}
void png_error_cb(png_structp png, png_const_charp) {
  png_longjmp(png, 1);
}
void png_warning_cb(png_structp, png_const_charp) {}

// Runs the libpng calls; kept free of objects with destructors so longjmp skips nothing.
bool encode_raw(std::vector<std::uint8_t>& out, std::vector<png_bytep>& rows, std::uint32_t width,
                std::uint32_t height, int color_type, int bit_depth) {
  png_structp png =
      png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, png_error_cb, png_warning_cb);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return false;
  }
  PngSink sink{&out};
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_set_write_fn(png, &sink, png_write_cb, png_flush_cb);
  png_set_IHDR(png, info, width, height, bit_depth, color_type, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 6);
  png_write_info(png, info);
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

}  // namespace

Result<std::vector<std::uint8_t>> encode_png(std::span<const std::uint16_t> samples,
                                             std::uint32_t width, std::uint32_t height,
                                             std::uint32_t channels, std::uint32_t bit_depth) {
  if (width < 1 || height < 1 || width > (1u << 20) || height > (1u << 20)) {
    return fail(ErrorCode::kInvalidArgument, fmt::format("png: bad size {}x{}", width, height));
  }
  if ((channels != 1 && channels != 3) || (bit_depth != 8 && bit_depth != 16)) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("png: {} channels at {} bits unsupported", channels, bit_depth));
  }
  const std::uint64_t count = static_cast<std::uint64_t>(width) * height * channels;
  if (samples.size() != count) {
    return fail(ErrorCode::kInvalidArgument, fmt::format("png: {} samples for {}x{}x{}",
                                                         samples.size(), width, height, channels));
  }
  const std::size_t bps = bit_depth / 8;
  const std::size_t row_bytes = static_cast<std::size_t>(width) * channels * bps;
  std::vector<std::uint8_t> raw(row_bytes * height);
  for (std::size_t i = 0; i < count; ++i) {
    if (bit_depth == 8) {
      raw[i] = static_cast<std::uint8_t>(std::min<std::uint16_t>(samples[i], 255));
    } else {
      raw[2 * i] = static_cast<std::uint8_t>(samples[i] >> 8);  // PNG is big-endian
      raw[2 * i + 1] = static_cast<std::uint8_t>(samples[i] & 0xff);
    }
  }
  std::vector<png_bytep> rows(height);
  for (std::uint32_t y = 0; y < height; ++y) rows[y] = raw.data() + y * row_bytes;
  std::vector<std::uint8_t> out;
  out.reserve(raw.size() / 2 + 1024);
  if (!encode_raw(out, rows, width, height,
                  channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY,
                  static_cast<int>(bit_depth))) {
    return fail(ErrorCode::kIo, "png: libpng failed to encode the image");
  }
  return out;
}

Result<void> write_png_rgb(const std::filesystem::path& path, std::span<const Rgb8> pixels,
                           std::uint32_t width, std::uint32_t height) {
  std::vector<std::uint16_t> s(pixels.size() * 3);
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    s[3 * i] = pixels[i].r;
    s[3 * i + 1] = pixels[i].g;
    s[3 * i + 2] = pixels[i].b;
  }
  auto png = encode_png(s, width, height, 3, 8);
  if (!png) return tl::unexpected(with_file(png.error(), path.string()));
  return write_file_atomic(path, *png);
}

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
