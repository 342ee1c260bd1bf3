// stream_mesh: mesh → voxelize_stream → SceneStreamBuilder (see mesh_build.hpp).
#include "scene/mesh_build.hpp"

#include <bit>
#include <chrono>
#include <optional>

#include "voxdag/mesh.hpp"

namespace voxdag::detail {

Result<StreamedMesh> stream_mesh(const std::filesystem::path& input, const BuildSettings& settings,
                                 std::uint32_t chunk_size, std::optional<PartId> part) {
  using Clock = std::chrono::steady_clock;
  auto t0 = Clock::now();
  StreamedMesh out;
  if (!report(settings.progress, "import", 0, 1)) {
    return fail(ErrorCode::kInterrupted, "interrupted");
  }
  auto mesh = load_mesh(input);
  if (!mesh) return tl::unexpected(with_file(mesh.error(), input.string()));
  out.load_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  out.warnings = mesh->warnings;
  out.peak_rss_after_load = peak_rss_bytes();
  if (!report(settings.progress, "import", 1, 1)) {
    return fail(ErrorCode::kInterrupted, "interrupted");
  }

  VoxelizeSettings vs;
  vs.resolution = settings.resolution ? settings.resolution : 1024;
  vs.threads = settings.threads;
  vs.blend_cutoff = settings.blend_cutoff;
  vs.progress = settings.progress;
  vs.chunk_size = chunk_size;
  if (part) {
    vs.part_index = part->index;
    vs.part_count = part->count;
  }
  // The builders take the grid and chunk sizes voxelize_stream settled on, from its first chunk.
  auto builder = SceneStreamBuilder::create(settings);
  VOXDAG_RETURN_IF_ERROR(builder);
  auto stats = voxelize_stream(*mesh, vs, [&](const VoxelChunk& c) -> Result<void> {
    if (!builder->started()) {
      const auto bits = static_cast<std::uint32_t>(std::countr_zero(c.chunk_size));
      if (auto r = builder->start(c.levels, bits); !r) return r;
      out.chunk_size = c.chunk_size;
    }
    return builder->add_chunk(c.chunk_code, c.codes, c.colors);
  });
  if (!stats) return tl::unexpected(with_file(stats.error(), input.string()));
  out.stats = *stats;
  mesh = {};  // the triangles and textures are no longer needed

  t0 = Clock::now();
  if (!builder->started()) {  // no chunk at all: an empty grid at the requested resolution
    const auto levels = static_cast<std::uint32_t>(std::countr_zero(std::bit_ceil(vs.resolution)));
    // A part without voxels keeps the chunk size of the others.
    const std::uint32_t chunk = chunk_size ? chunk_size : std::min(vs.resolution, 64u);
    const auto bits = part ? static_cast<std::uint32_t>(std::countr_zero(chunk)) : 2;
    VOXDAG_RETURN_IF_ERROR(builder->start(std::max(levels, kMinLevels), bits));
    if (part) out.chunk_size = chunk;
  }
  if (part) {
    auto built = builder->finish_part();
    if (!built) return tl::unexpected(with_file(built.error(), input.string()));
    out.part = std::move(*built);
    out.peak_rss_after_voxelize = peak_rss_bytes();
    return out;
  }
  auto built = builder->finish();
  if (!built) return tl::unexpected(with_file(built.error(), input.string()));
  out.built = std::move(*built);
  out.dag_finish_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  out.peak_rss_after_voxelize = peak_rss_bytes();
  return out;
}

}  // namespace voxdag::detail
