// voxdag/voxelize.hpp — conservative surface voxelization of textured meshes.
//
// Every voxel that a triangle touches becomes a voxel of the output, found with the exact
// triangle/box separating-axis test of Akenine-Möller run over the triangle's voxel bounding box,
// column by column along the normal's dominant axis (the plane test first). Cells are half-open,
// [i, i+1) per axis, so a triangle lying exactly on a grid plane marks the cells above it only;
// the last cell of an axis also owns the grid's upper face, so the default bounding cube loses
// nothing. A voxel's color is the area-weighted mean, in linear light, of the base color
// (factor × texture × vertex color, see voxdag/mesh.hpp) over the triangle pieces inside it:
// the surface is sampled on a regular grid of half-voxel spacing in the plane perpendicular to
// each triangle's dominant normal axis (every sample standing for the same area, so the samples
// estimate each triangle's area inside each voxel); the texture is fetched bilinearly from a
// box-filtered linear-light mip chain, trilinearly between the two levels matching one sample's
// footprint. A voxel that triangles touch but where no sample of any of them fell gets the mean
// of their colors at their points nearest to the voxel center. Several triangles in one voxel:
// their colors are averaged weighted by their (sampled) areas inside it. Zero-area triangles
// produce nothing. See docs/voxelize.md.
// Thread safety: reentrant; one call uses up to `threads` TBB worker threads.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>

#include "voxdag/error.hpp"
#include "voxdag/mesh.hpp"
#include "voxdag/progress.hpp"
#include "voxdag/voxels.hpp"

namespace voxdag {

// The world-space cube the grid covers: [min, min + size] on each axis.
struct VoxelBounds {
  std::array<double, 3> min{0, 0, 0};
  double size = 1;
};

struct VoxelizeSettings {
  std::uint32_t resolution = 256;     // cells per axis: a power of two in [4, 65536]
  std::optional<VoxelBounds> bounds;  // default: the mesh's bounding cube (see mesh_bounding_cube)
  std::uint32_t threads = 0;          // worker threads; 0 = all cores
  ProgressFn progress;                // stage "voxelize" (triangles done / total), then "merge"
  // Upper bound on (triangle, voxel) pairs, which is what memory is proportional to (32 bytes
  // each); kTooLarge when exceeded. The default allows about 8 GiB.
  std::uint64_t max_pairs = 1ull << 28;
};

// The default grid cube of a mesh: min corner of its bounds, size = largest extent (1 when the
// mesh is a single point). kEmpty for a mesh without triangles. O(triangles).
Result<VoxelBounds> mesh_bounding_cube(const Mesh& mesh);

// Voxelizes `mesh` into a normalized VoxelSet with levels = log2(resolution). Parts of the mesh
// outside the bounds are dropped. Errors: kInvalidArgument for a bad resolution or bounds
// (size not finite and positive); whatever Mesh::validate() reports; kTooLarge past max_pairs;
// kInterrupted when progress returns false; kEmpty when no voxel results (e.g. all triangles
// outside the bounds or of zero area).
// Cost: O(covered voxels + samples), samples ≈ 4 × (triangle area in voxels²) + 1 per triangle;
// memory O(triangle/voxel pairs) plus the mip chains (4/3 of the textures); no dense grids.
Result<VoxelSet> voxelize(const Mesh& mesh, const VoxelizeSettings& settings);

// load_mesh(path) then voxelize(). Same errors as both.
Result<VoxelSet> voxelize_file(const std::filesystem::path& path, const VoxelizeSettings& settings);

// True when `path` should go to load_mesh rather than the point/voxel importers: the extension
// (case-insensitive) is .gltf .glb .obj .fbx .dae .3ds .stl .off, or .ply whose header (read
// here, first 64 KiB) declares an "element face" with a count above zero. A .ply without faces,
// or one that cannot be read, is a point cloud (parse_ply in voxdag/import.hpp): false.
bool is_mesh_file(const std::filesystem::path& path);

// Exact triangle / axis-aligned box overlap (separating axis theorem, Akenine-Möller 2001):
// true when the closed triangle v0 v1 v2 and the closed box center ± half intersect. Exposed for
// tests; allocation-free, O(1).
bool triangle_box_overlap(const std::array<double, 3>& center, const std::array<double, 3>& half,
                          const std::array<std::array<double, 3>, 3>& v);

}  // namespace voxdag
