// Placeholder until the importers land: dispatches nothing.
#include "voxdag/import.hpp"

namespace voxdag {
Result<VoxelSet> import_file(const std::filesystem::path& path, const ImportSettings&) {
  return fail(ErrorCode::kUnsupported, "no importers built yet", path.string());
}
}  // namespace voxdag
