// PNG encoding with libpng's write API into memory (one pass), then an atomic write.
#include "voxdag/png.hpp"

#include <png.h>

#include <algorithm>
#include <csetjmp>

#include <fmt/format.h>

#include "voxdag/io.hpp"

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
bool encode_rows(std::vector<std::uint8_t>& out, png_bytep* rows, std::uint32_t width,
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
  if (bit_depth == 8)
    png_set_sRGB(png, info, PNG_sRGB_INTENT_PERCEPTUAL);  // voxdag colors are sRGB
  png_set_compression_level(png, 6);
  png_write_info(png, info);
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

Result<void> check_size(std::uint64_t samples, std::uint32_t width, std::uint32_t height,
                        std::uint32_t channels, std::uint32_t bit_depth) {
  if (width < 1 || height < 1 || width > (1u << 20) || height > (1u << 20)) {
    return fail(ErrorCode::kInvalidArgument, fmt::format("png: bad size {}x{}", width, height));
  }
  if ((channels != 1 && channels != 3) || (bit_depth != 8 && bit_depth != 16)) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("png: {} channels at {} bits unsupported", channels, bit_depth));
  }
  if (samples != static_cast<std::uint64_t>(width) * height * channels) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("png: {} samples for {}x{}x{}", samples, width, height, channels));
  }
  return {};
}

// Encodes `height` rows of `row_bytes` bytes each, starting at `bytes`.
Result<std::vector<std::uint8_t>> encode_bytes(const std::uint8_t* bytes, std::size_t row_bytes,
                                               std::uint32_t width, std::uint32_t height,
                                               std::uint32_t channels, std::uint32_t bit_depth) {
  // libpng takes non-const rows but only reads them when writing without transforms.
  std::vector<png_bytep> rows(height);
  for (std::uint32_t y = 0; y < height; ++y) {
    rows[y] = const_cast<png_bytep>(bytes + y * row_bytes);
  }
  std::vector<std::uint8_t> out;
  out.reserve(row_bytes * height / 2 + 1024);
  if (!encode_rows(out, rows.data(), width, height,
                   channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY,
                   static_cast<int>(bit_depth))) {
    return fail(ErrorCode::kIo, "png: libpng failed to encode the image");
  }
  return out;
}

}  // namespace

Result<std::vector<std::uint8_t>> encode_png(std::span<const std::uint16_t> samples,
                                             std::uint32_t width, std::uint32_t height,
                                             std::uint32_t channels, std::uint32_t bit_depth) {
  VOXDAG_RETURN_IF_ERROR(check_size(samples.size(), width, height, channels, bit_depth));
  const std::size_t bps = bit_depth / 8;
  std::vector<std::uint8_t> raw(samples.size() * bps);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (bit_depth == 8) {
      raw[i] = static_cast<std::uint8_t>(std::min<std::uint16_t>(samples[i], 255));
    } else {
      raw[2 * i] = static_cast<std::uint8_t>(samples[i] >> 8);  // PNG is big-endian
      raw[2 * i + 1] = static_cast<std::uint8_t>(samples[i] & 0xff);
    }
  }
  return encode_bytes(raw.data(), static_cast<std::size_t>(width) * channels * bps, width, height,
                      channels, bit_depth);
}

Result<std::vector<std::uint8_t>> encode_png_rgb(std::span<const Rgb8> pixels, std::uint32_t width,
                                                 std::uint32_t height) {
  static_assert(sizeof(Rgb8) == 3, "Rgb8 rows are PNG RGB rows");
  VOXDAG_RETURN_IF_ERROR(check_size(pixels.size() * 3, width, height, 3, 8));
  return encode_bytes(reinterpret_cast<const std::uint8_t*>(pixels.data()),
                      static_cast<std::size_t>(width) * 3, width, height, 3, 8);
}

Result<void> write_png_rgb(const std::filesystem::path& path, std::span<const Rgb8> pixels,
                           std::uint32_t width, std::uint32_t height) {
  auto png = encode_png_rgb(pixels, width, height);
  if (!png) return tl::unexpected(with_file(png.error(), path.string()));
  return write_file_atomic(path, *png);
}

}  // namespace voxdag
