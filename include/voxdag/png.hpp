// voxdag/png.hpp — PNG output of images and render results (libpng), written atomically.
//
// Thread safety: reentrant. Errors as values: kInvalidArgument for inconsistent sizes, kIo when
// libpng or the file system fails; a failed write leaves no file behind (write_file_atomic).
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "voxdag/srgb.hpp"
#include "voxdag/error.hpp"
#include "voxdag/render.hpp"

namespace voxdag {

// Encodes an 8- or 16-bit image with 1 (gray) or 3 (RGB) channels. `samples` holds
// width * height * channels values, row-major from the top, each < 2^bit_depth. Errors:
// kInvalidArgument for inconsistent sizes, kIo when libpng fails.
Result<std::vector<std::uint8_t>> encode_png(std::span<const std::uint16_t> samples,
                                             std::uint32_t width, std::uint32_t height,
                                             std::uint32_t channels, std::uint32_t bit_depth);

// Writes an 8-bit RGB PNG of `pixels` (width * height). kIo on failure.
Result<void> write_png_rgb(const std::filesystem::path& path, std::span<const Rgb8> pixels,
                           std::uint32_t width, std::uint32_t height);

// The shaded image as 8-bit RGB PNG.
Result<void> write_color_png(const std::filesystem::path& path, const RenderResult& r);
// Depth as a 16-bit gray PNG: 65535 at the nearest hit, 1 at the farthest, 0 where no hit.
Result<void> write_depth_png(const std::filesystem::path& path, const RenderResult& r);
// Face normals as 8-bit RGB PNG: (n + 1) / 2 * 255 per axis, black where no hit.
Result<void> write_normal_png(const std::filesystem::path& path, const RenderResult& r);

}  // namespace voxdag
