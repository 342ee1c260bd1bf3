// import_file: reads a file and dispatches to the reader chosen by its extension.
#include <algorithm>
#include <string>

#include <fmt/format.h>

#include "voxdag/import.hpp"
#include "voxdag/io.hpp"

namespace voxdag {

Result<VoxelSet> import_file(const std::filesystem::path& path, const ImportSettings& settings) {
  const std::string file = path.string();
  const std::string ext = lower_extension(path);
  using Parser =
      Result<VoxelSet> (*)(std::span<const std::uint8_t>, std::string_view, const ImportSettings&);
  Parser parser = nullptr;
  if (ext == ".vox") {
    parser = parse_vox;
  } else if (ext == ".ply") {
    parser = parse_ply;
  } else if (ext == ".binvox") {
    parser = parse_binvox;
  } else {
    return fail(ErrorCode::kUnsupported,
                fmt::format("unsupported extension '{}' (voxel and point files: .vox .ply .binvox; "
                            "meshes: .gltf .glb .obj .fbx .dae .3ds .stl .off, .ply with faces)",
                            ext),
                file);
  }
  auto bytes = read_file_bytes(path);
  if (!bytes) return tl::unexpected(with_file(bytes.error(), file));
  auto result = parser(*bytes, file, settings);
  if (!result) return tl::unexpected(with_file(result.error(), file));
  return result;
}

}  // namespace voxdag
