// voxdag/png.hpp — PNG encoding (libpng), the one PNG writer of the project: rendered images,
// exported color images and the image codec's png bitstreams all go through it. Component
// voxdag::png (src/png/), which needs libpng and nothing else.
//
// Thread safety: reentrant. Errors as values: kInvalidArgument for inconsistent sizes, kIo when
// libpng or the file system fails; a failed write leaves no file behind (write_file_atomic).
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "voxdag/error.hpp"
#include "voxdag/srgb.hpp"

namespace voxdag {

// Encodes an 8- or 16-bit image with 1 (gray) or 3 (RGB) channels. `samples` holds
// width * height * channels values, row-major from the top, each < 2^bit_depth (8-bit samples
// above 255 are clamped). Non-interlaced, zlib level 6, libpng's default filters; an sRGB chunk
// on 8-bit images. Cost: one pass, one copy of the samples as bytes. Errors: kInvalidArgument for
// inconsistent sizes (width or height 0 or over 2^20, other channel counts or depths), kIo when
// libpng fails.
Result<std::vector<std::uint8_t>> encode_png(std::span<const std::uint16_t> samples,
                                             std::uint32_t width, std::uint32_t height,
                                             std::uint32_t channels, std::uint32_t bit_depth);

// The same encoding of 8-bit RGB pixels (width * height, row-major from the top), read in place:
// no copy of the pixels. Errors as encode_png.
Result<std::vector<std::uint8_t>> encode_png_rgb(std::span<const Rgb8> pixels, std::uint32_t width,
                                                 std::uint32_t height);

// Writes an 8-bit RGB PNG of `pixels` (width * height) to `path` atomically. Errors as
// encode_png, with the file named; kIo when the file cannot be written.
Result<void> write_png_rgb(const std::filesystem::path& path, std::span<const Rgb8> pixels,
                           std::uint32_t width, std::uint32_t height);

}  // namespace voxdag
