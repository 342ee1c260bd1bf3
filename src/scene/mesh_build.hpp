// Streaming build of a mesh file (private to the scene module): the voxelizer's chunks go
// straight into a DagBuilder and a ColorStreamBuilder, so the voxel list of the whole scene is
// never held in memory, only the unique DAG nodes and the color stream.
#pragma once

#include <filesystem>
#include <optional>
#include <vector>

#include "voxdag/dag.hpp"
#include "voxdag/scene.hpp"
#include "voxdag/voxelize.hpp"

namespace voxdag::detail {

struct StreamedMesh {
  std::optional<Dag> dag;
  std::vector<Rgb8> stream;  // leaf or mip colors, as build_color_stream would give
  VoxelizeStats stats;
  std::uint32_t chunk_size = 0;
  double load_seconds = 0;        // reading and decoding the model and its textures
  double dag_finish_seconds = 0;  // the levels above the chunks and the layout
  std::uint64_t peak_rss_after_load = 0, peak_rss_after_voxelize = 0;  // bytes (peak so far)
};

// Loads the mesh and streams it through voxelize_stream at settings.resolution (1024 when 0)
// with sub-volumes of chunk_size cells per axis (0: min(resolution, 64)). Errors: load_mesh's,
// voxelize_stream's (named with the file), kTooLarge when the color stream would exceed
// settings.import.max_memory (when set).
Result<StreamedMesh> stream_mesh(const std::filesystem::path& input, const BuildSettings& settings,
                                 std::uint32_t chunk_size);

}  // namespace voxdag::detail
