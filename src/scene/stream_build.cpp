// SceneStreamBuilder, stream_voxels and finish_contents: the one build path (stream_build.hpp).
#include "scene/stream_build.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>

#include <fmt/format.h>

#include "color/auto_codec.hpp"
#include "color/color_quality.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/process_stats.hpp"

namespace voxdag::detail {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

Result<void> interrupted() {
  return fail(ErrorCode::kInterrupted, "interrupted");
}

// The settings and counts every build records.
void describe_build(VdagMetadata& meta, const Dag& dag, const BuildSettings& settings,
                    std::uint64_t color_count) {
  meta.generator = "voxdag 0.1.0";
  meta.resolution = dag.resolution();
  MetaSettings& s = meta.settings.emplace();
  s.index = std::string(index_variant_name(settings.index));
  s.mips = settings.mips;
  s.codec = settings.codec;
  s.requested_resolution = settings.resolution;
  meta.voxel_count = dag.voxel_count();
  meta.node_count = dag.node_count();
  meta.color_count = color_count;
  // build --up: the user's word over the format's convention (set by the mesh path).
  if (settings.up_axis && *settings.up_axis < 3) meta.up_axis = *settings.up_axis;
}

}  // namespace

Result<SceneStreamBuilder> SceneStreamBuilder::create(const BuildSettings& settings) {
  auto request = parse_auto_spec(settings.codec);
  VOXDAG_RETURN_IF_ERROR(request);
  // auto: the stream may spill; candidates that cannot stream then refuse it (auto_codec.hpp).
  if (*request) return SceneStreamBuilder(settings, true);
  auto codec = find_codec(parse_codec_spec(settings.codec).name);
  VOXDAG_RETURN_IF_ERROR(codec);
  return SceneStreamBuilder(settings, (*codec)->capabilities().streams);
}

Result<void> SceneStreamBuilder::start(std::uint32_t levels, std::uint32_t chunk_bits) {
  DagBuildSettings ds;
  ds.index = settings_->index;
  ds.mips = settings_->mips;
  ds.threads = settings_->threads;
  auto b = DagBuilder::create(levels, chunk_bits, ds);
  VOXDAG_RETURN_IF_ERROR(b);
  dag_.emplace(std::move(*b));
  colors_.emplace(levels, settings_->mips);
  return {};
}

Result<void> SceneStreamBuilder::add_chunk(std::uint64_t chunk_code,
                                           std::span<const std::uint64_t> codes,
                                           std::span<const Rgb8> colors) {
  auto t0 = Clock::now();
  if (auto r = dag_->add_chunk(chunk_code, codes); !r) return r;
  auto t1 = Clock::now();
  dag_seconds_ += std::chrono::duration<double>(t1 - t0).count();
  if (auto r = colors_->add(codes, colors); !r) return r;
  color_seconds_ += seconds_since(t1);
  const std::uint64_t budget = settings_->memory_budget;
  if (budget && !colors_->spilled() && colors_->size() >= next_check_) {
    next_check_ = colors_->size() + ColorStream::kBlockColors;
    if (current_rss_bytes() >= budget) {
      if (!can_spill_) {
        return fail(ErrorCode::kInvalidArgument,
                    fmt::format("the memory budget of {} bytes was reached after {} colors, and "
                                "the {} codec needs the whole color stream in memory; use raw, vbr "
                                "or bc1, or raise --memory",
                                budget, colors_->size(), parse_codec_spec(settings_->codec).name));
      }
      if (auto r = colors_->spill(settings_->spill_dir); !r) return r;
      spilled_after_ = colors_->size();
    }
  }
  const std::uint64_t max_bytes = settings_->import.max_memory;
  if (max_bytes && !colors_->spilled() && colors_->size() * sizeof(Rgb8) > max_bytes) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("the color stream passed {} bytes, the --max-memory limit, after {} "
                            "voxels; lower the resolution, or give --memory to let it spill to "
                            "disk",
                            max_bytes, dag_->voxel_count()));
  }
  return {};
}

Result<SceneStreamBuilder::Built> SceneStreamBuilder::finish() {
  auto t0 = Clock::now();
  auto dag = dag_->finish();
  VOXDAG_RETURN_IF_ERROR(dag);
  auto t1 = Clock::now();
  auto stream = colors_->finish_stream();
  VOXDAG_RETURN_IF_ERROR(stream);
  return Built{std::move(*dag), std::make_shared<const ColorStream>(std::move(*stream)),
               spilled_after_, dag_seconds_ + std::chrono::duration<double>(t1 - t0).count(),
               color_seconds_ + seconds_since(t1)};
}

Result<SceneStreamBuilder::BuiltPart> SceneStreamBuilder::finish_part() {
  auto stream = colors_->finish_stream();
  VOXDAG_RETURN_IF_ERROR(stream);
  return BuiltPart{dag_->take_partial(), std::make_shared<const ColorStream>(std::move(*stream)),
                   spilled_after_};
}

Result<void> add_voxel_chunks(SceneStreamBuilder& b, const VoxelSet& voxels,
                              const BuildSettings& settings, std::uint64_t chunk_first,
                              std::uint64_t chunk_end) {
  const std::uint32_t chunk_bits = voxel_set_chunk_bits(voxels.levels);
  if (auto r = b.start(voxels.levels, chunk_bits); !r) return r;
  // A chunk is the run of codes that share the bits above the chunk's 3 * chunk_bits.
  const unsigned shift = 3 * chunk_bits;
  const std::span<const std::uint64_t> codes(voxels.codes);
  const std::span<const Rgb8> colors(voxels.colors);
  for (std::size_t first = 0; first < codes.size();) {
    const std::uint64_t chunk = shift >= 64 ? 0 : codes[first] >> shift;
    std::size_t end = first + 1;
    while (end < codes.size() && (shift >= 64 ? 0 : codes[end] >> shift) == chunk) ++end;
    if (chunk >= chunk_first && chunk < chunk_end) {
      auto r =
          b.add_chunk(chunk, codes.subspan(first, end - first), colors.subspan(first, end - first));
      if (!r) return r;
    }
    if (!report(settings.progress, "dag", end, codes.size())) return interrupted();
    first = end;
  }
  return {};
}

Result<SceneStreamBuilder::Built> stream_voxels(const VoxelSet& voxels,
                                                const BuildSettings& settings) {
  if (!voxels.is_normalized()) {
    return fail(ErrorCode::kInvalidArgument,
                "voxel set is not normalized (sorted, unique, in grid)");
  }
  auto b = SceneStreamBuilder::create(settings);
  VOXDAG_RETURN_IF_ERROR(b);
  VOXDAG_RETURN_IF_ERROR(add_voxel_chunks(*b, voxels, settings, 0, ~std::uint64_t{0}));
  return b->finish();
}

namespace {

// The contents of `dag` and an encoded payload: the codec, the metadata (build settings,
// counts, the auto choice, the color error, memory), the payload in one buffer or its pieces.
Result<VdagContents> assemble(Dag dag, const BuildSettings& settings, VdagMetadata meta,
                              MeasuredPayload measured, std::uint64_t count,
                              std::uint64_t stream_file, std::uint64_t spilled_after_colors) {
  EncodedPayload* payload = &measured.payload;
  VdagContents c;
  c.codec = parse_codec_spec(measured.spec).name;
  c.color_count = count;
  describe_build(meta, dag, settings, count);
  if (measured.auto_record) {  // the spec chosen, the one asked for, the candidates measured
    meta.settings->codec = measured.spec;
    meta.settings->requested_codec = settings.codec;
    meta.auto_choice = std::move(measured.auto_record);
  }
  meta.color_quality = measured.quality.result("exact", payload->size());
  meta.memory = MetaMemory{.budget_bytes = settings.memory_budget,
                           .spilled_bytes = payload->spilled_bytes() + stream_file,
                           .spilled_after_colors = spilled_after_colors};
  meta.peak_rss_bytes = peak_rss_bytes();
  c.metadata_json = to_json(meta);
  if (auto buffer = payload->take_buffer()) {
    c.color_payload = std::move(*buffer);
  } else {
    c.payload_source = std::make_shared<const EncodedPayload>(std::move(*payload));
  }
  c.dag = std::move(dag);
  return c;
}

}  // namespace

Result<VdagContents> finish_contents(SceneStreamBuilder::Built built, const BuildSettings& settings,
                                     VdagMetadata meta) {
  const std::shared_ptr<const ColorStream> stream = std::move(built.stream);
  meta.seconds["color_stream"] = built.color_stream_seconds;
  auto t0 = Clock::now();
  const std::uint64_t count = stream->size();
  if (!report(settings.progress, "colors", 0, count)) return tl::unexpected(interrupted().error());
  StreamEncodeSettings es;
  es.spill_dir = settings.spill_dir;
  es.codes = slot_codes_of(built.dag);
  // The payload goes to temporary files with a spilled stream, or when holding it (at most about
  // a byte per color for vbr and bc1) would pass the budget. A stream borrowed from part files
  // (a merge) counts as one in memory: its payload stays in memory unless the budget says not,
  // so that a merge without --memory needs disk for the parts and the output only.
  es.spill = stream->spilled() ||
             (settings.memory_budget && current_rss_bytes() + count > settings.memory_budget);
  // A plain spec is encoded by its codec; an auto spec by each candidate (auto_codec.hpp).
  auto measured = encode_measured(stream, settings.codec, es,
                                  [&](std::uint64_t done, std::uint64_t total) -> Result<void> {
                                    if (!report(settings.progress, "colors", done, total))
                                      return interrupted();
                                    return {};
                                  });
  VOXDAG_RETURN_IF_ERROR(measured);
  meta.seconds["color_encode"] = seconds_since(t0);
  // A payload that borrows the spilled stream (raw) counts its file once.
  const std::uint64_t stream_file =
      measured->payload.borrows(*stream) ? 0 : stream->spilled_bytes();
  return assemble(std::move(built.dag), settings, std::move(meta), std::move(*measured), count,
                  stream_file, built.spilled_after_colors);
}

Result<VdagContents> contents_with_payload(Dag dag, const BuildSettings& settings,
                                           VdagMetadata meta, EncodedPayload payload,
                                           const ColorQualityAccumulator& quality,
                                           std::uint64_t count) {
  MeasuredPayload m;
  m.spec = settings.codec;
  m.payload = std::move(payload);
  m.quality = quality;
  return assemble(std::move(dag), settings, std::move(meta), std::move(m), count, 0, 0);
}

}  // namespace voxdag::detail
