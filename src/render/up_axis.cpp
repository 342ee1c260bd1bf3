// The scene's up axis: its names and the "up_axis" key of a .vdag META.
#include "voxdag/up_axis.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace voxdag {

Result<std::uint32_t> parse_up_axis(std::string_view name) {
  if (name == "x") return 0u;
  if (name == "y") return 1u;
  if (name == "z") return 2u;
  return fail(ErrorCode::kInvalidArgument,
              fmt::format("unknown up axis '{}' (expected x, y or z)", name));
}

Result<std::optional<std::uint32_t>> metadata_up_axis(std::string_view metadata_json) {
  const auto meta = nlohmann::json::parse(metadata_json, nullptr, /*allow_exceptions=*/false);
  if (!meta.is_object() || !meta.contains("up_axis")) return std::optional<std::uint32_t>{};
  const auto& v = meta["up_axis"];
  if (v.is_string()) {
    if (auto a = parse_up_axis(v.get<std::string>())) return std::optional<std::uint32_t>(*a);
  }
  return fail(ErrorCode::kCorrupt,
              fmt::format("META: up_axis {} is not \"x\", \"y\" or \"z\"", v.dump()));
}

}  // namespace voxdag
