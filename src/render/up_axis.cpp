// The scene's up axis: its names and the "up_axis" key of a .vdag META.
#include "voxdag/up_axis.hpp"

#include <fmt/format.h>

#include "voxdag/metadata.hpp"

namespace voxdag {

Result<std::uint32_t> parse_up_axis(std::string_view name) {
  if (name == "x") return 0u;
  if (name == "y") return 1u;
  if (name == "z") return 2u;
  return fail(ErrorCode::kInvalidArgument,
              fmt::format("unknown up axis '{}' (expected x, y or z)", name));
}

Result<std::optional<std::uint32_t>> metadata_up_axis(std::string_view metadata_json) {
  const VdagMetadata meta = metadata_from_json(metadata_json);
  if (meta.up_axis) return meta.up_axis;
  // A value metadata_from_json did not take stays among the unknown keys.
  const auto bad = meta.unknown.find("up_axis");
  if (bad == meta.unknown.end()) return std::optional<std::uint32_t>{};
  return fail(ErrorCode::kCorrupt,
              fmt::format("META: up_axis {} is not \"x\", \"y\" or \"z\"", bad->second));
}

}  // namespace voxdag
