// build_contents / build_from_file: the build pipeline with per-stage timings in the metadata.
// Voxel sets and meshes take the same streaming path (scene/stream_build.hpp).
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <optional>

#include <tbb/global_control.h>
#include <nlohmann/json.hpp>

#include "scene/mesh_build.hpp"
#include "scene/stream_build.hpp"
#include "voxdag/io.hpp"
#include "voxdag/scene.hpp"
#include "voxdag/voxelize.hpp"

namespace voxdag {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

std::uint64_t peak_rss_bytes() {
  rusage u{};
  if (getrusage(RUSAGE_SELF, &u) != 0) return 0;
  return static_cast<std::uint64_t>(u.ru_maxrss) * 1024;  // Linux reports KiB
}

Result<VdagContents> build_contents(const VoxelSet& voxels, const BuildSettings& settings,
                                    const std::string& source, double import_seconds) {
  // settings.threads bounds every stage (DAG build, color encoding), not only the DAG.
  std::optional<tbb::global_control> threads;
  if (settings.threads > 0) {
    threads.emplace(tbb::global_control::max_allowed_parallelism, settings.threads);
  }
  // The same path as meshes (scene/stream_build.hpp): the set goes in chunk by chunk, so that a
  // memory budget spills the color stream and payload of voxel files too.
  auto built = detail::stream_voxels(voxels, settings);
  if (!built) return tl::unexpected(built.error());
  nlohmann::json meta;
  meta["source"] = source;
  meta["seconds"] = {{"import", import_seconds}, {"dag", built->dag_seconds}};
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

Result<VdagContents> build_from_file(const std::filesystem::path& input,
                                     const BuildSettings& settings) {
  std::optional<tbb::global_control> threads;
  if (settings.threads > 0) {
    threads.emplace(tbb::global_control::max_allowed_parallelism, settings.threads);
  }
  if (is_mesh_file(input)) {
    // Streamed: the scene's voxel list never exists as a whole (see scene/mesh_build.hpp).
    auto m = detail::stream_mesh(input, settings, settings.chunk_size);
    if (!m) return tl::unexpected(m.error());
    nlohmann::json meta = detail::streamed_mesh_meta(input, *m, settings);
    return detail::finish_contents(std::move(*m->built), settings, std::move(meta));
  }
  const auto t0 = Clock::now();
  auto voxels = load_voxels(input, settings);
  if (!voxels) return tl::unexpected(voxels.error());
  return build_contents(*voxels, settings, input.filename().string(), seconds_since(t0));
}

namespace detail {

nlohmann::json streamed_mesh_meta(const std::filesystem::path& input, const StreamedMesh& m,
                                  const BuildSettings& settings) {
  nlohmann::json meta;
  meta["source"] = input.filename().string();
  meta["chunk_size"] = m.chunk_size;
  meta["triangle_chunk_pairs"] = m.stats.triangle_chunk_pairs;
  // glTF's +Y is up (OBJ's by convention); the renderer's views read this.
  const std::string ext = lower_extension(input);
  if (ext == ".gltf" || ext == ".glb" || ext == ".obj") meta["up_axis"] = "y";
  // What the loader worked around (a missing texture leaves a white model): kept in the file.
  if (!m.warnings.empty()) meta["warnings"] = m.warnings;
  meta["blend_cutoff"] = settings.blend_cutoff;
  meta["seconds"] = {{"load", m.load_seconds},
                     {"bin", m.stats.bin_seconds},
                     {"voxelize", m.stats.voxelize_seconds},
                     {"dag_finish", m.dag_finish_seconds}};
  meta["peak_rss_bytes_after"] = {{"load", m.peak_rss_after_load},
                                  {"voxelize", m.peak_rss_after_voxelize}};
  return meta;
}

}  // namespace detail

}  // namespace voxdag
