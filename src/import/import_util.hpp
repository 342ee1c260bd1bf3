// Internal helpers shared by the importers: bounds-checked little/big-endian reads and the grid
// size rule (see include/voxdag/import.hpp).
#pragma once

#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>

#include <fmt/format.h>

#include "voxdag/error.hpp"
#include "voxdag/import.hpp"
#include "voxdag/voxels.hpp"

namespace voxdag::detail {

// Printable form of a 4-byte chunk id (non-printable bytes as \xNN).
inline std::string chunk_id_string(const std::uint8_t* p) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    if (p[i] >= 0x20 && p[i] < 0x7f && p[i] != '\'') {
      s += static_cast<char>(p[i]);
    } else {
      s += fmt::format("\\x{:02x}", p[i]);
    }
  }
  return s;
}

// Validates settings.resolution: 0, or a power of two in [2^kMinLevels, 2^kMaxLevels].
inline Result<void> check_resolution(std::uint32_t resolution, std::string_view name) {
  if (resolution == 0) return {};
  const bool pow2 = (resolution & (resolution - 1)) == 0;
  if (!pow2 || resolution < (1u << kMinLevels) || resolution > (1u << kMaxLevels)) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("resolution {} is not a power of two in [{}, {}]", resolution,
                            1u << kMinLevels, 1u << kMaxLevels),
                std::string(name));
  }
  return {};
}

inline std::uint32_t log2_pow2(std::uint32_t v) {
  std::uint32_t l = 0;
  while ((1u << l) < v) ++l;
  return l;
}

// Grid levels for an integer extent (cells per axis) under settings.resolution: the smallest
// power of two holding `extent`, or the requested resolution when larger. kTooLarge above 2^20,
// kInvalidArgument when the requested resolution is smaller than the extent.
inline Result<std::uint32_t> grid_levels(std::uint64_t extent, std::uint32_t resolution,
                                         std::string_view name) {
  VOXDAG_RETURN_IF_ERROR(check_resolution(resolution, name));
  auto native = levels_for_extent(extent);
  if (!native) return tl::unexpected(with_file(native.error(), name));
  if (resolution == 0) return *native;
  if (resolution < extent) {
    return fail(
        ErrorCode::kInvalidArgument,
        fmt::format("resolution {} is smaller than the model's extent {}", resolution, extent),
        std::string(name));
  }
  return log2_pow2(resolution);
}

// Checks the memory an import of `voxels` voxels (a count the input declares) would need against
// settings.max_memory before anything is allocated: kTooLarge naming both, at `offset` of `file`.
inline Result<void> check_memory_budget(std::uint64_t voxels, const ImportSettings& settings,
                                        std::string_view file, std::int64_t offset) {
  if (settings.max_memory == 0) return {};
  const std::uint64_t need =
      voxels > UINT64_MAX / kImportBytesPerVoxel ? UINT64_MAX : voxels * kImportBytesPerVoxel;
  if (need <= settings.max_memory) return {};
  return fail(ErrorCode::kTooLarge,
              fmt::format("{} voxels need about {} bytes of memory, more than the limit of {} "
                          "bytes (max memory)",
                          voxels, need, settings.max_memory),
              std::string(file), offset);
}

// True when `bytes` start with a PLY header (the reader's own parser, ply.cpp) that declares an
// element "face" with a count above zero; false for any other bytes, or a header not ended
// within them. No allocation beyond the header's element list.
bool ply_declares_faces(std::span<const std::uint8_t> bytes);

}  // namespace voxdag::detail
