// voxdag/up_axis.hpp — the scene's up axis: names and the "up_axis" key of a .vdag META.
//
// Thread safety: reentrant. Errors as values (kInvalidArgument for a bad name, kCorrupt for a bad
// META value).
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

#include "voxdag/error.hpp"

namespace voxdag {

// The scene's up axis: 0 = x, 1 = y, 2 = z. voxdag's own scenes and MagicaVoxel files are z-up;
// glTF and OBJ are y-up, and mesh builds record "up_axis": "y" in the file's META.
// Parses "x", "y", "z"; kInvalidArgument otherwise.
Result<std::uint32_t> parse_up_axis(std::string_view name);

// The "up_axis" key of a .vdag META JSON object ("x", "y" or "z"): nullopt when META has no such
// key (or is not a JSON object). kCorrupt when the key holds anything else. O(size of META).
Result<std::optional<std::uint32_t>> metadata_up_axis(std::string_view metadata_json);

}  // namespace voxdag
