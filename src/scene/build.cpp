// build_contents / build_from_file: the build pipeline with per-stage timings in the metadata;
// meshes are streamed (scene/mesh_build.hpp).
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <optional>

#include <tbb/global_control.h>
#include <nlohmann/json.hpp>

#include "scene/color_quality.hpp"
#include "scene/mesh_build.hpp"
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

namespace {

// The settings and counts every build records.
void describe_build(nlohmann::json& meta, const Dag& dag, const BuildSettings& settings,
                    std::uint64_t color_count) {
  meta["generator"] = "voxdag 0.1.0";
  meta["resolution"] = dag.resolution();
  meta["settings"] = {{"index", index_variant_name(settings.index)},
                      {"mips", settings.mips},
                      {"codec", settings.codec},
                      {"requested_resolution", settings.resolution}};
  meta["voxel_count"] = dag.voxel_count();
  meta["node_count"] = dag.node_count();
  meta["color_count"] = color_count;
}

// The part of a build after the DAG and the color stream exist: encoding, quality, metadata.
// `meta` comes with the stage-specific entries (source, "seconds" so far, ...).
Result<VdagContents> finish_contents(Dag dag, const std::vector<Rgb8>& stream,
                                     const BuildSettings& settings, nlohmann::json meta) {
  auto t0 = Clock::now();
  if (!report(settings.progress, "colors", 1, 2))
    return fail(ErrorCode::kInterrupted, "interrupted");
  auto payload = encode_colors(stream, settings.codec, slot_codes_of(dag));
  if (!payload) return tl::unexpected(payload.error());
  meta["seconds"]["color_encode"] = seconds_since(t0);
  report(settings.progress, "colors", 2, 2);

  VdagContents c;
  c.codec = parse_codec_spec(settings.codec).name;
  c.color_count = stream.size();
  c.color_payload = std::move(*payload);
  describe_build(meta, dag, settings, c.color_count);
  auto quality = color_quality_json(stream, c.codec, c.color_payload, "exact", slot_codes_of(dag));
  if (!quality) return tl::unexpected(quality.error());
  meta["color_quality"] = std::move(*quality);
  meta["peak_rss_bytes"] = peak_rss_bytes();
  c.metadata_json = meta.dump();
  c.dag = std::move(dag);
  return c;
}

// finish_contents for a streamed mesh build: the stream (in memory blocks or spilled) is encoded
// block by block (encode_color_stream), its error measured on the way, and the payload left
// where it is: the stream itself for raw, temporary files when the build spilled, else one
// buffer.
Result<VdagContents> finish_streamed_contents(Dag dag, std::shared_ptr<const ColorStream> stream,
                                              const BuildSettings& settings, nlohmann::json meta,
                                              std::uint64_t spilled_after_colors) {
  auto t0 = Clock::now();
  const std::uint64_t count = stream->size();
  if (!report(settings.progress, "colors", 0, count))
    return fail(ErrorCode::kInterrupted, "interrupted");
  StreamEncodeSettings es;
  es.spec = settings.codec;
  es.spill_dir = settings.spill_dir;
  es.codes = slot_codes_of(dag);
  // The payload goes to temporary files with the stream, or when holding it (at most about a
  // byte per color for vbr and bc1) would pass the budget.
  es.spill = stream->spilled() || (settings.memory_budget &&
                                   detail::current_rss_bytes() + count > settings.memory_budget);
  ColorQualityAccumulator quality;
  std::uint64_t done = 0;
  es.compare = [&](std::span<const Rgb8> exact, std::span<const Rgb8> decoded) -> Result<void> {
    if (auto r = quality.add(exact, decoded); !r) return r;
    done += exact.size();
    if (!report(settings.progress, "colors", done, count))
      return fail(ErrorCode::kInterrupted, "interrupted");
    return {};
  };
  auto payload = encode_color_stream(stream, es);
  if (!payload) return tl::unexpected(payload.error());
  meta["seconds"]["color_encode"] = seconds_since(t0);

  VdagContents c;
  c.codec = parse_codec_spec(settings.codec).name;
  c.color_count = count;
  describe_build(meta, dag, settings, count);
  meta["color_quality"] = quality.json("exact", payload->size());
  meta["memory"] = {{"budget_bytes", settings.memory_budget},
                    {"spilled_bytes",
                     payload->spilled_bytes() + (c.codec == "raw" ? 0 : stream->spilled_bytes())},
                    {"spilled_after_colors", spilled_after_colors}};
  meta["peak_rss_bytes"] = peak_rss_bytes();
  c.metadata_json = meta.dump();
  if (auto buffer = payload->take_buffer()) {
    c.color_payload = std::move(*buffer);
  } else {
    c.payload_source = std::make_shared<const EncodedPayload>(std::move(*payload));
  }
  c.dag = std::move(dag);
  return c;
}

}  // namespace

Result<VdagContents> build_contents(const VoxelSet& voxels, const BuildSettings& settings,
                                    const std::string& source, double import_seconds) {
  // settings.threads bounds every stage (DAG build, color encoding), not only the DAG.
  std::optional<tbb::global_control> threads;
  if (settings.threads > 0) {
    threads.emplace(tbb::global_control::max_allowed_parallelism, settings.threads);
  }
  DagBuildSettings ds;
  ds.index = settings.index;
  ds.mips = settings.mips;
  ds.threads = settings.threads;
  ds.progress = settings.progress;
  auto t0 = Clock::now();
  auto dag = Dag::build(voxels, ds);
  if (!dag) return tl::unexpected(dag.error());
  const double dag_s = seconds_since(t0);

  t0 = Clock::now();
  if (!report(settings.progress, "colors", 0, 2))
    return fail(ErrorCode::kInterrupted, "interrupted");
  const std::vector<Rgb8> stream = build_color_stream(voxels, settings.mips);
  nlohmann::json meta;
  meta["source"] = source;
  meta["seconds"] = {
      {"import", import_seconds}, {"dag", dag_s}, {"color_stream", seconds_since(t0)}};
  return finish_contents(std::move(*dag), stream, settings, std::move(meta));
}

Result<VoxelSet> load_voxels(const std::filesystem::path& input, const BuildSettings& settings) {
  Result<VoxelSet> voxels = [&]() -> Result<VoxelSet> {
    if (is_mesh_file(input)) {
      VoxelizeSettings vs;
      vs.resolution = settings.resolution ? settings.resolution : 1024;
      vs.threads = settings.threads;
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
    nlohmann::json meta;
    meta["source"] = input.filename().string();
    meta["chunk_size"] = m->chunk_size;
    meta["triangle_chunk_pairs"] = m->stats.triangle_chunk_pairs;
    // glTF's +Y is up (OBJ's by convention); the renderer's views read this.
    const std::string ext = lower_extension(input);
    if (ext == ".gltf" || ext == ".glb" || ext == ".obj") meta["up_axis"] = "y";
    meta["seconds"] = {{"load", m->load_seconds},
                       {"bin", m->stats.bin_seconds},
                       {"voxelize", m->stats.voxelize_seconds},
                       {"dag_finish", m->dag_finish_seconds}};
    meta["peak_rss_bytes_after"] = {{"load", m->peak_rss_after_load},
                                    {"voxelize", m->peak_rss_after_voxelize}};
    return finish_streamed_contents(std::move(*m->dag), std::move(m->stream), settings,
                                    std::move(meta), m->spilled_after_colors);
  }
  const auto t0 = Clock::now();
  auto voxels = load_voxels(input, settings);
  if (!voxels) return tl::unexpected(voxels.error());
  return build_contents(*voxels, settings, input.filename().string(), seconds_since(t0));
}

}  // namespace voxdag
