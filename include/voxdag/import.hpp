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

#include "voxdag/srgb.hpp"
#include "voxdag/error.hpp"
#include "voxdag/voxels.hpp"

namespace voxdag {

struct ImportSettings {
  // Grid resolution (power of two, 4..2^20), or 0 for the input's native size: the smallest
  // power of two holding its integer extent (.vox, .binvox, integer PLY) or 1024 for float PLY.
  std::uint32_t resolution = 0;
  // Color of voxels whose format carries none (binvox, PLY without colors).
  Rgb8 default_color{200, 200, 200};
  // Most voxels a reader may produce before duplicates are resolved (.vox instances times model
  // voxels, PLY vertices, filled binvox cells); kTooLarge above. Bounds memory for hostile input:
  // about 40 bytes per voxel at the peak.
  std::uint64_t max_voxels = 1ull << 28;
  // Most bytes of memory the import may need, estimated from the counts the file declares before
  // anything is allocated (kImportBytesPerVoxel per voxel); 0: no limit. kTooLarge above, naming
  // the estimate and the limit (the CLI's --max-memory).
  std::uint64_t max_memory = 0;
};

// Estimated peak bytes per voxel of an import and the DAG build that follows (the voxel set, its
// sort permutation, the parsers' per-point arrays), used against ImportSettings::max_memory.
inline constexpr std::uint64_t kImportBytesPerVoxel = 40;

// Common to the three parsers: `bytes` is the whole file, `name` is used as Error::file in every
// error (may be empty). The result is normalized and translated so that the model's minimum corner
// is at 0; levels is the smallest power of two holding the extent, or log2(settings.resolution)
// when that is larger. Errors: kInvalidArgument when settings.resolution is not 0 or a power of
// two in [4, 2^20], or (integer inputs) smaller than the extent; kTooLarge when the extent exceeds
// 2^20 or more than settings.max_voxels voxels would be produced, or they would need more than
// settings.max_memory bytes (checked before allocating); format errors as listed below,
// each with the byte offset. A valid file without voxels gives an empty set.

// MagicaVoxel .vox, versions 150 and 200: models, RGBA palette (MagicaVoxel's default palette
// when absent), scene graph (nTRN/nGRP/nSHP, LAYR hidden layers); duplicates: the last voxel in
// traversal order wins. Axes as in the file (z up). Cost O(file size + voxels log voxels) time,
// O(voxels) memory. Errors: kBadMagic, kUnsupported (version), kTruncated (a chunk past its
// parent), kCorrupt (palette index 0, voxel outside its SIZE, XYZI without SIZE, bad scene graph:
// unknown ids, cycles, depth > 64), kTooLarge (model side > 256). See docs/import.md.
Result<VoxelSet> parse_vox(std::span<const std::uint8_t> bytes, std::string_view name,
                           const ImportSettings& settings);

// PLY point clouds (ascii, binary_little_endian, binary_big_endian 1.0): the `vertex` element's
// x, y, z and optional red/green/blue (r/g/b, diffuse_*). Integer coordinates keep their grid;
// float coordinates map their bounding cube onto a resolution^3 grid (1024 when 0). Duplicates
// are averaged in linear light. Cost O(file size + points log points) time, O(points) memory.
// Errors: kBadMagic, kUnsupported (format), kCorrupt (missing x/y/z, non-finite coordinate,
// malformed number, bad header), kTruncated (data ends early), kTooLarge (vertex count beyond
// what the file can hold, checked before allocating).
Result<VoxelSet> parse_ply(std::span<const std::uint8_t> bytes, std::string_view name,
                           const ImportSettings& settings);

// binvox version 1 (geometry only; every voxel gets settings.default_color). binvox (x, y, z) map
// to ours unchanged; the grid is the full dim^3 box. Cost O(file size + filled voxels log filled
// voxels) time, O(filled voxels) memory. Errors: kBadMagic, kUnsupported (unequal dims, version),
// kCorrupt (bad header, zero run, value not 0/1, runs summing past dim^3), kTruncated (runs
// summing to less than dim^3), kTooLarge (dim above 2^20).
Result<VoxelSet> parse_binvox(std::span<const std::uint8_t> bytes, std::string_view name,
                              const ImportSettings& settings);

// Which reader a file goes to.
enum class InputKind {
  kVox,     // MagicaVoxel .vox (parse_vox)
  kPly,     // a PLY point cloud: no faces (parse_ply)
  kBinvox,  // .binvox (parse_binvox)
  kMesh,    // a mesh for load_mesh (voxdag/mesh.hpp) and the voxelizer
  kUnknown  // an extension no reader takes
};

// The kind of `path`: by its extension (case-insensitive): .vox, .binvox; .gltf .glb .obj .fbx
// .dae .3ds .stl .off are meshes; a .ply is a mesh when its header (the first 64 KiB, read here
// with the PLY reader's own header parser) declares an element "face" with a count above zero,
// otherwise (no faces, an unreadable file or header) a point cloud, whose reader then reports
// what is wrong. Reads at most 64 KiB; thread-safe.
InputKind detect_input(const std::filesystem::path& path);

// True when `path` goes to load_mesh rather than the point and voxel readers (detect_input).
inline bool is_mesh_file(const std::filesystem::path& path) {
  return detect_input(path) == InputKind::kMesh;
}

// Reads a file with read_file_bytes and dispatches on its extension (.vox, .ply, .binvox,
// case-insensitive); every error carries the path as Error::file. kUnsupported for other
// extensions, kIo when the file cannot be read, otherwise the parser's errors.
Result<VoxelSet> import_file(const std::filesystem::path& path, const ImportSettings& settings);

// Writes every voxel with its color as PLY (integer x y z, uchar red green blue; binary little
// endian unless `ascii`). Atomic write; kIo on failure.
Result<void> export_ply(const VoxelSet& voxels, const std::filesystem::path& path, bool ascii);

// Writes MagicaVoxel .vox (version 200): one model per occupied 256^3 tile placed by nTRN nodes.
// kUnsupported when there are more than 255 distinct colors (MagicaVoxel's palette limit). Atomic.
Result<void> export_vox(const VoxelSet& voxels, const std::filesystem::path& path);

}  // namespace voxdag
