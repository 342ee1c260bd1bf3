// build_contents / build_from_file: the build pipeline with per-stage timings in the metadata.
// Voxel sets and meshes take the same streaming path (scene/stream_build.hpp).
#include <algorithm>
#include <chrono>
#include <optional>

#include "core/threads.hpp"
#include "scene/mesh_build.hpp"
#include "scene/stream_build.hpp"
#include "voxdag/io.hpp"
#include "voxdag/metadata.hpp"
#include "voxdag/scene.hpp"
#include "voxdag/voxelize.hpp"

namespace voxdag {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

// build_contents and build_from_file within the thread bound their caller set.
static Result<VdagContents> build_contents_unbounded(const VoxelSet& voxels,
                                                     const BuildSettings& settings,
                                                     const std::string& source,
                                                     double import_seconds) {
  // The same path as meshes (scene/stream_build.hpp): the set goes in chunk by chunk, so that a
  // memory budget spills the color stream and payload of voxel files too.
  auto built = detail::stream_voxels(voxels, settings);
  VOXDAG_RETURN_IF_ERROR(built);
  VdagMetadata meta;
  meta.source = source;
  meta.seconds = {{"import", import_seconds}, {"dag", built->dag_seconds}};
  return detail::finish_contents(std::move(*built), settings, std::move(meta));
}

Result<VoxelSet> load_voxels(const std::filesystem::path& input, const BuildSettings& settings) {
  Result<VoxelSet> voxels = [&]() -> Result<VoxelSet> {
    if (is_mesh_file(input)) {
      VoxelizeSettings vs;
      vs.resolution = settings.resolution ? settings.resolution : 1024;
      vs.threads = settings.threads;
      vs.blend_cutoff = settings.blend_cutoff;
      vs.progress = settings.progress;
      if (settings.import.max_memory) {  // 11 bytes per collected voxel (voxelize.hpp)
        vs.max_voxels = std::min<std::uint64_t>(vs.max_voxels, settings.import.max_memory / 11);
      }
      return voxelize_file(input, vs);
    }
    ImportSettings is = settings.import;
    is.resolution = settings.resolution;
    return import_file(input, is);
  }();
  if (!voxels) return tl::unexpected(with_file(voxels.error(), input.string()));
  return voxels;
}

static Result<VdagContents> build_from_file_unbounded(const std::filesystem::path& input,
                                                      const BuildSettings& settings) {
  if (is_mesh_file(input)) {
    // Streamed: the scene's voxel list never exists as a whole (see scene/mesh_build.hpp).
    auto m = detail::stream_mesh(input, settings, settings.chunk_size);
    VOXDAG_RETURN_IF_ERROR(m);
    VdagMetadata meta = detail::streamed_mesh_meta(input, *m, settings);
    return detail::finish_contents(std::move(*m->built), settings, std::move(meta));
  }
  const auto t0 = Clock::now();
  auto voxels = load_voxels(input, settings);
  VOXDAG_RETURN_IF_ERROR(voxels);
  return build_contents_unbounded(*voxels, settings, input.filename().string(), seconds_since(t0));
}

// settings.threads bounds every stage (voxelizing, DAG build, color encoding), not only the DAG.
Result<VdagContents> build_contents(const VoxelSet& voxels, const BuildSettings& settings,
                                    const std::string& source, double import_seconds) {
  return detail::with_thread_bound(settings.threads, [&] {
    return build_contents_unbounded(voxels, settings, source, import_seconds);
  });
}

Result<VdagContents> build_from_file(const std::filesystem::path& input,
                                     const BuildSettings& settings) {
  return detail::with_thread_bound(settings.threads,
                                   [&] { return build_from_file_unbounded(input, settings); });
}

namespace detail {

VdagMetadata streamed_mesh_meta(const std::filesystem::path& input, const StreamedMesh& m,
                                const BuildSettings& settings) {
  VdagMetadata meta;
  meta.source = input.filename().string();
  meta.chunk_size = m.chunk_size;
  meta.triangle_chunk_pairs = m.stats.triangle_chunk_pairs;
  // glTF's +Y is up (OBJ's by convention); the renderer's views read this.
  const std::string ext = lower_extension(input);
  if (ext == ".gltf" || ext == ".glb" || ext == ".obj") meta.up_axis = 1;
  // What the loader worked around (a missing texture leaves a white model): kept in the file.
  meta.warnings = m.warnings;
  meta.blend_cutoff = settings.blend_cutoff;
  meta.seconds = {{"load", m.load_seconds},
                  {"bin", m.stats.bin_seconds},
                  {"voxelize", m.stats.voxelize_seconds},
                  {"dag_finish", m.dag_finish_seconds}};
  meta.peak_rss_bytes_after = {{"load", m.peak_rss_after_load},
                               {"voxelize", m.peak_rss_after_voxelize}};
  return meta;
}

}  // namespace detail

}  // namespace voxdag
