// Streaming build of a mesh file (private to the scene module): the voxelizer's chunks go
// straight into the build's SceneStreamBuilder (stream_build.hpp), so the voxel list of the whole
// scene is never held in memory, only the unique DAG nodes and the color stream (spilled to a
// temporary file under a memory budget).
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include "scene/stream_build.hpp"
#include "voxdag/dag.hpp"
#include "voxdag/metadata.hpp"
#include "voxdag/partition.hpp"
#include "voxdag/scene.hpp"
#include "voxdag/voxelize.hpp"

namespace voxdag::detail {

struct StreamedMesh {
  std::optional<SceneStreamBuilder::Built> built;     // the DAG and the color stream
  std::optional<SceneStreamBuilder::BuiltPart> part;  // instead, for a part (stream_mesh's part)
  VoxelizeStats stats;
  std::uint32_t chunk_size = 0;
  double load_seconds = 0;        // reading and decoding the model and its textures
  double dag_finish_seconds = 0;  // the levels above the chunks and the layout
  std::uint64_t peak_rss_after_load = 0, peak_rss_after_voxelize = 0;  // bytes (peak so far)
  std::vector<std::string> warnings;  // the mesh loader's (Mesh::warnings)
};

// Loads the mesh and streams it through voxelize_stream at settings.resolution (1024 when 0)
// with sub-volumes of chunk_size cells per axis (0: min(resolution, 64)). Under
// settings.memory_budget the color stream spills to a file in settings.spill_dir once the
// resident memory reaches the budget (checked at the first chunk and whenever the stream has
// grown by a block). Errors: load_mesh's, voxelize_stream's (named with the file), kTooLarge when
// the in-memory color stream would exceed settings.import.max_memory (when set), kIo from the
// temporary file, kInvalidArgument when a codec that cannot stream would need a spilled stream.
// With `part` (partition.hpp): voxelizes that part's chunk range only (stats.chunk_first /
// chunk_end) and sets `part` instead of `built`.
Result<StreamedMesh> stream_mesh(const std::filesystem::path& input, const BuildSettings& settings,
                                 std::uint32_t chunk_size,
                                 std::optional<PartId> part = std::nullopt);

// The input-specific META entries of a streamed mesh build (source, chunk_size, up_axis,
// warnings, blend_cutoff, seconds, peak memory after load and voxelize).
VdagMetadata streamed_mesh_meta(const std::filesystem::path& input, const StreamedMesh& m,
                                const BuildSettings& settings);

}  // namespace voxdag::detail
