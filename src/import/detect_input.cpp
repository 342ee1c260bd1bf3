// detect_input: which reader a file goes to (include/voxdag/import.hpp).
#include <fstream>
#include <string>

#include "import/import_util.hpp"
#include "voxdag/import.hpp"
#include "voxdag/io.hpp"

namespace voxdag {

InputKind detect_input(const std::filesystem::path& path) {
  const std::string e = lower_extension(path);
  if (e == ".vox") return InputKind::kVox;
  if (e == ".binvox") return InputKind::kBinvox;
  static const char* const kMesh[] = {".gltf", ".glb", ".obj", ".fbx",
                                      ".dae",  ".3ds", ".stl", ".off"};
  for (const char* m : kMesh)
    if (e == m) return InputKind::kMesh;
  if (e != ".ply") return InputKind::kUnknown;
  std::ifstream in(path, std::ios::binary);
  if (!in) return InputKind::kPly;
  std::string header(64 * 1024, '\0');
  in.read(header.data(), static_cast<std::streamsize>(header.size()));
  header.resize(static_cast<std::size_t>(in.gcount()));
  const auto* data = reinterpret_cast<const std::uint8_t*>(header.data());
  return detail::ply_declares_faces({data, header.size()}) ? InputKind::kMesh : InputKind::kPly;
}

}  // namespace voxdag
