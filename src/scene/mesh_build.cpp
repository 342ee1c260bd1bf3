// stream_mesh: mesh → voxelize_stream → DagBuilder + ColorStreamBuilder (see mesh_build.hpp).
#include "scene/mesh_build.hpp"

#include <unistd.h>

#include <bit>
#include <chrono>
#include <cstdio>
#include <optional>

#include <fmt/format.h>

#include "voxdag/mesh.hpp"

namespace voxdag::detail {

std::uint64_t current_rss_bytes() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return 0;
  unsigned long long size = 0, resident = 0;
  const int n = std::fscanf(f, "%llu %llu", &size, &resident);
  std::fclose(f);
  if (n != 2) return 0;
  return resident * static_cast<std::uint64_t>(::sysconf(_SC_PAGESIZE));
}

Result<StreamedMesh> stream_mesh(const std::filesystem::path& input, const BuildSettings& settings,
                                 std::uint32_t chunk_size) {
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
  DagBuildSettings ds;
  ds.index = settings.index;
  ds.mips = settings.mips;
  ds.threads = settings.threads;
  const std::uint64_t max_bytes = settings.import.max_memory;
  // Both builders take the grid and chunk sizes voxelize_stream settled on, from its first chunk.
  std::optional<DagBuilder> builder;
  std::optional<ColorStreamBuilder> colors;
  const std::uint64_t budget = settings.memory_budget;
  const bool can_spill = parse_codec_spec(settings.codec).name != "image";
  std::uint64_t next_check = 0;  // stream size at which the budget is checked next

  auto stats = voxelize_stream(*mesh, vs, [&](const VoxelChunk& c) -> Result<void> {
    if (!builder) {
      auto b = DagBuilder::create(c.levels,
                                  static_cast<std::uint32_t>(std::countr_zero(c.chunk_size)), ds);
      if (!b) return tl::unexpected(b.error());
      builder.emplace(std::move(*b));
      colors.emplace(c.levels, settings.mips);
      out.chunk_size = c.chunk_size;
    }
    if (auto r = builder->add_chunk(c.chunk_code, c.codes); !r) return r;
    if (auto r = colors->add(c.codes, c.colors); !r) return r;
    if (budget && !colors->spilled() && colors->size() >= next_check) {
      next_check = colors->size() + ColorStream::kBlockColors;
      if (current_rss_bytes() >= budget) {
        if (!can_spill) {
          return fail(ErrorCode::kInvalidArgument,
                      fmt::format("the memory budget of {} bytes was reached after {} colors, and "
                                  "the image codec needs the whole color stream in memory; use "
                                  "raw, vbr or bc1, or raise --memory",
                                  budget, colors->size()));
        }
        if (auto r = colors->spill(settings.spill_dir); !r) return r;
        out.spilled_after_colors = colors->size();
      }
    }
    if (max_bytes && !colors->spilled() && colors->size() * sizeof(Rgb8) > max_bytes) {
      return fail(
          ErrorCode::kTooLarge,
          fmt::format("the color stream passed {} bytes, the --max-memory limit, after {} "
                      "voxels; lower the resolution, or give --memory to let it spill to disk",
                      max_bytes, builder->voxel_count()));
    }
    return {};
  });
  if (!stats) return tl::unexpected(with_file(stats.error(), input.string()));
  out.stats = *stats;
  mesh = {};  // the triangles and textures are no longer needed

  t0 = Clock::now();
  auto dag = builder->finish();
  if (!dag) return tl::unexpected(with_file(dag.error(), input.string()));
  out.dag = std::move(*dag);
  auto stream = colors->finish_stream();
  if (!stream) return tl::unexpected(stream.error());
  out.stream = std::make_shared<const ColorStream>(std::move(*stream));
  out.dag_finish_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  out.peak_rss_after_voxelize = peak_rss_bytes();
  return out;
}

}  // namespace voxdag::detail
