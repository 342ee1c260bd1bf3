// voxdag/mesh.hpp — triangle meshes with materials and textures, loaded from model files.
//
// A Mesh is a flat list of triangles in world space (every node transform of the source scene
// already applied), each with per-corner texture coordinates and vertex colors and an index into
// the mesh's materials. A material has a base color factor and optionally a base-color texture,
// decoded to RGBA8 (sRGB) once and shared between materials. The base color of a surface point is
//     factor × texture(uv) × vertex color      (products in linear light)
// which is what the voxelizer (voxdag/voxelize.hpp) samples.
//
// Conventions:
//   - Texture coordinates follow glTF: (0, 0) is the top-left corner of the image, v grows down.
//     Loaders convert other conventions. KHR_texture_transform (offset, rotation, scale) is already
//     applied to the stored coordinates.
//   - Vertex colors and factors are linear RGBA in [0, 1]. glTF vertex colors are linear by the
//     spec; vertex colors of other formats (PLY, OBJ extensions) are taken as sRGB and converted.
//   - Alpha (texture x factor x vertex) is linear; the material's AlphaMode says what it cuts out.
// Thread safety: loading functions are reentrant; a Mesh is a plain value.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "voxdag/error.hpp"

namespace voxdag {

// A decoded image: width × height texels, row 0 at the top, 4 bytes (R, G, B, A) per texel,
// color channels sRGB-encoded, alpha linear.
struct Image {
  std::uint32_t width = 0, height = 0;
  std::vector<std::uint8_t> rgba;  // width * height * 4 bytes
  std::string name;                // file path or "*N" for an embedded texture, for messages
};

// How texture coordinates outside [0, 1] are mapped (glTF sampler wrapS / wrapT).
enum class WrapMode : std::uint8_t { kRepeat, kClamp, kMirror };

// How a material's alpha (base_color[3] x texture alpha x vertex alpha) decides which surface
// is voxelized (docs/voxelize.md, "Alpha"): kOpaque ignores it; kMask keeps a triangle's piece
// in a voxel where its alpha, filtered over the piece at the voxel's texture level (so: the
// opaque fraction of the piece), is >= alpha_cutoff; kBlend does the same with
// VoxelizeSettings::blend_cutoff. Kept pieces weigh area x alpha in the voxel's color.
enum class AlphaMode : std::uint8_t { kOpaque, kMask, kBlend };

struct Material {
  std::string name;
  std::array<float, 4> base_color{1, 1, 1, 1};  // linear RGBA factor
  std::int32_t texture = -1;                    // index into Mesh::images, -1 when none
  WrapMode wrap_u = WrapMode::kRepeat, wrap_v = WrapMode::kRepeat;
  AlphaMode alpha_mode = AlphaMode::kOpaque;  // glTF alphaMode; OBJ/MTL d < 1: kBlend
  float alpha_cutoff = 0.5f;                  // kMask: glTF alphaCutoff
};

struct MeshTriangle {
  std::array<std::array<float, 3>, 3> p{};   // world-space corner positions
  std::array<std::array<float, 2>, 3> uv{};  // texture coordinates (0 when the source has none)
  std::array<std::array<float, 4>, 3> color{{{1, 1, 1, 1}, {1, 1, 1, 1}, {1, 1, 1, 1}}};  // linear
  std::uint32_t material = 0;  // index into Mesh::materials
};

struct Mesh {
  std::vector<MeshTriangle> triangles;
  std::vector<Material> materials;  // never empty once loaded: a default white one at worst
  std::vector<Image> images;
  std::vector<std::string> warnings;  // problems that were worked around (missing textures, ...)

  // Axis-aligned bounds of all corners as {min, max}; {0, 0} for an empty mesh. O(triangles).
  std::array<std::array<float, 3>, 2> bounds() const;

  // Checks the invariants the voxelizer relies on: finite positions and texture coordinates,
  // material indices in range, texture indices in range, image sizes matching their pixel
  // buffers. kCorrupt naming the first offending triangle; kEmpty when there are no triangles.
  // O(triangles), no allocation.
  Result<void> validate() const;
};

struct MeshLoadSettings {
  // Largest model file, and largest texture file, read (bytes). Larger ones fail with kTooLarge
  // (model) or are skipped with a warning (texture).
  std::uint64_t max_file_bytes = 1ull << 31;
  // Largest decoded texture in texels; larger ones are skipped with a warning.
  std::uint64_t max_texels = 1ull << 26;
  // Largest triangle count accepted (kTooLarge above).
  std::uint64_t max_triangles = 1ull << 28;
};

// Loads a model with assimp: glTF 2.0 (.gltf with external or data-URI buffers and images, .glb
// with embedded ones), OBJ/MTL, PLY (with faces; vertex colors), Collada (.dae), FBX and the other
// formats assimp reads. Faces are triangulated; points and lines are dropped. The base-color
// texture is aiTextureType_BASE_COLOR, else DIFFUSE; embedded textures ("*N") and files relative
// to the model's folder (also URI-decoded, e.g. "%20") are decoded with stb_image (PNG, JPEG,
// BMP, TGA, ...); images shared by several materials are decoded once, in parallel.
// A texture that is missing or cannot be decoded is a warning (logged with spdlog and kept in
// Mesh::warnings) naming the file; its materials keep their factor.
// Errors: kIo when the model file cannot be read; kCorrupt (with assimp's message) when assimp
// rejects the file, e.g. a missing or truncated .bin buffer or an index out of range; kCorrupt
// for NaN/infinite positions; kEmpty when the scene holds no triangle; kTooLarge per settings.
// Cost: assimp's import plus O(triangles + texels); memory ~112 bytes per triangle plus 4 bytes
// per texel.
Result<Mesh> load_mesh(const std::filesystem::path& path, const MeshLoadSettings& settings = {});

}  // namespace voxdag
