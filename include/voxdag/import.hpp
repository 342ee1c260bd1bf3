// voxdag/import.hpp — readers from voxel and point formats into a VoxelSet.
//
// Every reader treats its input as hostile: sizes and offsets are bounds-checked before use,
// allocations are bounded by what the file's size justifies, and errors name the file, the
// problem and the byte offset. Readers return a normalized VoxelSet (sorted, duplicates resolved).
// Thread safety: all functions are reentrant.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>

#include "voxdag/color.hpp"
#include "voxdag/error.hpp"
#include "voxdag/voxels.hpp"

namespace voxdag {

struct ImportSettings {
  // Grid resolution (power of two, 4..2^20), or 0 for the input's native size: the smallest
  // power of two holding its integer extent (.vox, .binvox, integer PLY) or 1024 for float PLY.
  std::uint32_t resolution = 0;
  // Color of voxels whose format carries none (binvox, PLY without colors).
  Rgb8 default_color{200, 200, 200};
};

// MagicaVoxel .vox, versions 150 and 200 (see docs/import.md for the rules applied).
Result<VoxelSet> parse_vox(std::span<const std::uint8_t> bytes, std::string_view name,
                           const ImportSettings& settings);
// PLY point clouds (ascii, binary_little_endian, binary_big_endian).
Result<VoxelSet> parse_ply(std::span<const std::uint8_t> bytes, std::string_view name,
                           const ImportSettings& settings);
// binvox (geometry only; every voxel gets settings.default_color).
Result<VoxelSet> parse_binvox(std::span<const std::uint8_t> bytes, std::string_view name,
                              const ImportSettings& settings);

// Reads a file and dispatches on its extension (.vox, .ply, .binvox, case-insensitive).
// kUnsupported for other extensions.
Result<VoxelSet> import_file(const std::filesystem::path& path, const ImportSettings& settings);

}  // namespace voxdag
