// voxdag/render_png.hpp — render results as PNG files (color, depth, normals), written
// atomically through voxdag/png.hpp.
//
// Thread safety: reentrant. Errors as values: those of encode_png and write_file_atomic, with the
// file named; a failed write leaves no file behind.
#pragma once

#include <filesystem>

#include "voxdag/error.hpp"
#include "voxdag/png.hpp"
#include "voxdag/render.hpp"

namespace voxdag {

// The shaded image as 8-bit RGB PNG.
Result<void> write_color_png(const std::filesystem::path& path, const RenderResult& r);
// Depth as a 16-bit gray PNG: 65535 at the nearest hit, 1 at the farthest, 0 where no hit.
Result<void> write_depth_png(const std::filesystem::path& path, const RenderResult& r);
// Face normals as 8-bit RGB PNG: (n + 1) / 2 * 255 per axis, black where no hit.
Result<void> write_normal_png(const std::filesystem::path& path, const RenderResult& r);

}  // namespace voxdag
