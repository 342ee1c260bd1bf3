// Placeholder until the .vdag reader/writer lands.
#include "voxdag/format.hpp"

namespace voxdag {
Result<std::vector<std::uint8_t>> serialize_vdag(const VdagContents&) {
  return fail(ErrorCode::kUnsupported, "vdag writer not built yet");
}
Result<VdagContents> parse_vdag(std::span<const std::uint8_t>, std::string_view name) {
  return fail(ErrorCode::kUnsupported, "vdag reader not built yet", std::string(name));
}
Result<void> write_vdag(const std::filesystem::path& path, const VdagContents&) {
  return fail(ErrorCode::kUnsupported, "vdag writer not built yet", path.string());
}
Result<VdagContents> read_vdag(const std::filesystem::path& path) {
  return fail(ErrorCode::kUnsupported, "vdag reader not built yet", path.string());
}
}  // namespace voxdag
