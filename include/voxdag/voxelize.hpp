// voxdag/voxelize.hpp — conservative surface voxelization of textured meshes.
//
// Every voxel that a triangle touches becomes a voxel of the output, found with the exact
// triangle/box separating-axis test of Akenine-Möller run over the triangle's voxel bounding box,
// column by column along the normal's dominant axis (the plane test first). Cells are half-open,
// [i, i+1) per axis, so a triangle lying exactly on a grid plane marks the cells above it only;
// the last cell of an axis also owns the grid's upper face, so the default bounding cube loses
// nothing. A voxel's color is the area-weighted mean, in linear light, of the base color
// (factor × texture × vertex color, see voxdag/mesh.hpp) over the triangle pieces inside it:
// each (triangle, voxel) piece is clipped exactly (the triangle projected along its dominant
// normal axis, cut to the voxel's column and to the slab of its cell), weighted by its area and
// colored at its centroid, the texture fetched bilinearly from a box-filtered linear-light mip
// chain, trilinearly between the two levels matching a voxel's piece of the surface. A voxel
// that triangles only touch (pieces of zero area) gets the mean of their colors at their points
// nearest to the voxel center. Zero-area triangles produce nothing. See docs/voxelize.md.
//
// Streaming: the grid is cut into cubic sub-volumes ("chunks", 64³ cells by default). Each
// triangle is binned to the chunks whose box it overlaps; each chunk is voxelized by one thread
// into dense per-cell accumulators, several chunks at once, and the chunks are handed out in
// Morton order of their positions. Since a chunk is an aligned cube, its voxels' Morton codes
// form one contiguous run, so the concatenation of the chunks is the sorted voxel list. Every
// cell sums its pieces in the same order whatever the chunk size or thread count, so the
// result is bit-identical for all of them. Memory: the bin list (8 bytes per triangle/chunk
// pair), 16 bytes per chunk cell per worker, and the chunks in flight (2 per worker).
// Thread safety: reentrant; one call uses up to `threads` TBB worker threads.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <vector>

#include "voxdag/error.hpp"
#include "voxdag/import.hpp"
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
  // Chunk edge in cells: a power of two in [4, 128], at most the resolution, with at most 1024
  // chunks per axis; 0 = min(resolution, 64). Does not change the result.
  std::uint32_t chunk_size = 0;
  // Stage "bin" (triangles binned, reported once done), then "voxelize" (triangle/chunk pairs
  // done / total), reported from one thread at a time.
  ProgressFn progress;
  // Materials with AlphaMode::kBlend: a triangle's piece in a voxel is kept where its filtered
  // alpha is >= this (in [0, 1]; 0 keeps every piece, as opaque). kMask uses the material's cutoff.
  float blend_cutoff = 0.5f;
  // voxelize() only: the most voxels it collects in memory (11 bytes each); kTooLarge beyond.
  std::uint64_t max_voxels = 1ull << 32;
  // Partitioned builds (voxdag/partition.hpp): voxelize only part `part_index` of `part_count`
  // consecutive chunk ranges balanced by the estimated voxels per chunk (chunk_voxel_estimates,
  // balanced_chunk_cuts). Every part bins all triangles, so all parts agree on the cuts. A part
  // without voxels is not an error (kEmpty only when part_count == 1).
  std::uint32_t part_index = 0, part_count = 1;
};

// The voxels of one chunk, handed to a ChunkSink: Morton codes (of the whole grid) increasing,
// one color each. The spans are valid during the call only.
struct VoxelChunk {
  std::uint64_t chunk_code = 0;  // Morton code of the chunk in the grid of chunks
  std::uint32_t chunk_size = 0;  // its edge in cells
  std::uint32_t levels = 0;      // of the grid: log2(resolution), at least kMinLevels
  std::span<const std::uint64_t> codes;
  std::span<const Rgb8> colors;
};

// Receives the chunks in Morton order, one call at a time (from any thread). An error stops the
// voxelization and is returned by voxelize_stream.
using ChunkSink = std::function<Result<void>(const VoxelChunk&)>;

struct VoxelizeStats {
  std::uint32_t levels = 0;  // log2(resolution), at least kMinLevels
  std::uint64_t voxels = 0;  // handed to the sink
  std::uint64_t chunks = 0;  // non-empty chunks handed to the sink
  std::uint64_t triangle_chunk_pairs = 0;
  double bin_seconds = 0, voxelize_seconds = 0;
  // The chunk codes voxelized: [chunk_first, chunk_end) (the whole grid unless partitioned),
  // and the estimated voxels of that range and of the grid (weights of chunk_voxel_estimates).
  std::uint64_t chunk_first = 0, chunk_end = 0;
  std::uint64_t estimate_part = 0, estimate_total = 0;
};

// A chunk's weight for balancing partitions: its code and an estimate of its voxels.
struct ChunkWeight {
  std::uint64_t chunk = 0;
  std::uint64_t weight = 0;
};

// Cuts the chunk codes [0, chunk_total) into `parts` consecutive ranges of about equal weight:
// `weights` by increasing chunk code (chunks not listed weigh 0). Returns parts + 1 codes, the
// first 0 and the last chunk_total; range i is [cuts[i], cuts[i+1]). Cut i is the chunk boundary
// nearest to i/parts of the total weight (a tie takes the lower), so a range may be empty (a
// heavy chunk, or more parts than weighted chunks). Deterministic integer arithmetic;
// O(weights + parts).
std::vector<std::uint64_t> balanced_chunk_cuts(std::span<const ChunkWeight> weights,
                                               std::uint32_t parts, std::uint64_t chunk_total);

// The default grid cube of a mesh: min corner of its bounds, size = largest extent (1 when the
// mesh is a single point). kEmpty for a mesh without triangles. O(triangles).
Result<VoxelBounds> mesh_bounding_cube(const Mesh& mesh);

// Voxelizes `mesh` chunk by chunk into `sink` (see the streaming note above). Parts of the mesh
// outside the bounds are dropped. Errors: kInvalidArgument for a bad resolution, chunk size or
// bounds (size not finite and positive); whatever Mesh::validate() reports; kInterrupted when
// progress returns false; kEmpty when no voxel results (e.g. all triangles outside the bounds
// or of zero area); the sink's error.
// Cost: O(triangle/voxel pairs + triangle/chunk pairs), one clipped piece and one color per
// triangle/voxel pair; memory as in the note above plus the mip chains (4/3 of the textures).
Result<VoxelizeStats> voxelize_stream(const Mesh& mesh, const VoxelizeSettings& settings,
                                      const ChunkSink& sink);

// voxelize_stream() collected into a normalized VoxelSet with levels = log2(resolution) (at
// least kMinLevels). Same errors, and kTooLarge past settings.max_voxels.
Result<VoxelSet> voxelize(const Mesh& mesh, const VoxelizeSettings& settings);

// load_mesh(path) then voxelize(). Same errors as both.
Result<VoxelSet> voxelize_file(const std::filesystem::path& path, const VoxelizeSettings& settings);

// Exact triangle / axis-aligned box overlap (separating axis theorem, Akenine-Möller 2001):
// true when the closed triangle v0 v1 v2 and the closed box center ± half intersect. Exposed for
// tests; allocation-free, O(1).
bool triangle_box_overlap(const std::array<double, 3>& center, const std::array<double, 3>& half,
                          const std::array<std::array<double, 3>, 3>& v);

}  // namespace voxdag
