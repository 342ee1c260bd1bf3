// stream_build.hpp (private) — the one build path of the scene module: voxels handed over chunk
// by chunk (a mesh's voxelizer chunks, or a voxel file's voxel set cut into chunks) go into a
// DagBuilder and a ColorStreamBuilder; under a memory budget the color stream spills to a
// temporary file once the process's resident memory reaches it. finish_contents() then encodes
// the stream with its codec's streaming encoder, measures the color error on the way and writes
// the metadata.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>

#include "color/color_quality.hpp"
#include "voxdag/dag.hpp"
#include "voxdag/metadata.hpp"
#include "voxdag/scene.hpp"

namespace voxdag::detail {

class SceneStreamBuilder {
 public:
  // Checks settings.codec names a known codec (kInvalidArgument otherwise).
  static Result<SceneStreamBuilder> create(const BuildSettings& settings);

  // Creates the builders for a grid of `levels` levels and chunks of 2^chunk_bits cells per
  // axis; once, before add_chunk. Errors: DagBuilder::create's.
  Result<void> start(std::uint32_t levels, std::uint32_t chunk_bits);
  bool started() const { return dag_.has_value(); }

  // Adds the voxels of one chunk (DagBuilder::add_chunk's order rules), then applies the memory
  // budget (checked whenever the stream has grown by a block): spills the stream, or fails with
  // kInvalidArgument when the codec cannot stream. kTooLarge when the in-memory stream passes
  // settings.import.max_memory; kIo from the temporary file.
  Result<void> add_chunk(std::uint64_t chunk_code, std::span<const std::uint64_t> codes,
                         std::span<const Rgb8> colors);

  struct Built {
    Dag dag;
    std::shared_ptr<const ColorStream> stream;  // as build_color_stream gives it
    std::uint64_t spilled_after_colors = 0;     // stream size when it spilled, 0 if it did not
    double dag_seconds = 0, color_stream_seconds = 0;
  };
  // Lays out the DAG and closes the stream; the builder is spent. Precondition: started().
  Result<Built> finish();

  // For a part of a partitioned build (voxdag/partition.hpp): the sub-DAG up to the chunk roots
  // (DagBuilder::take_partial) and the closed stream; the builder is spent. Precondition:
  // started(). kIo from a spilled stream.
  struct BuiltPart {
    DagPartial dag;
    std::shared_ptr<const ColorStream> stream;
    std::uint64_t spilled_after_colors = 0;
  };
  Result<BuiltPart> finish_part();

 private:
  explicit SceneStreamBuilder(const BuildSettings& settings, bool can_spill)
      : settings_(&settings), can_spill_(can_spill) {}
  const BuildSettings* settings_;
  bool can_spill_;
  std::optional<DagBuilder> dag_;
  std::optional<ColorStreamBuilder> colors_;
  std::uint64_t next_check_ = 0, spilled_after_ = 0;
  double dag_seconds_ = 0, color_seconds_ = 0;
};

// The voxels of a normalized set through a SceneStreamBuilder, in chunks of 64^3 cells (or the
// whole grid when smaller). Errors: the builder's.
Result<SceneStreamBuilder::Built> stream_voxels(const VoxelSet& voxels,
                                                const BuildSettings& settings);

// The chunk edge stream_voxels uses for a grid of `levels` levels, in bits.
inline std::uint32_t voxel_set_chunk_bits(std::uint32_t levels) {
  return levels < 6 ? levels : 6;
}

// The chunks of `voxels` in [chunk_first, chunk_end) (chunk codes at voxel_set_chunk_bits)
// into `builder`, which is started here. Errors: the builder's, kInterrupted.
Result<void> add_voxel_chunks(SceneStreamBuilder& builder, const VoxelSet& voxels,
                              const BuildSettings& settings, std::uint64_t chunk_first,
                              std::uint64_t chunk_end);

// The part of every build after the DAG and the color stream exist: the stream encoded by its
// codec's encode_stream (payload to temporary files when the stream spilled or holding it would
// pass the budget), color_quality measured block by block, settings, counts, memory and peak
// memory added to `meta` (which comes with the input-specific entries and seconds).
// The payload stays where it is: the stream itself for raw, temporary files, or one buffer.
Result<VdagContents> finish_contents(SceneStreamBuilder::Built built, const BuildSettings& settings,
                                     VdagMetadata meta);

// finish_contents' second half, for a payload encoded elsewhere (MPI ranks, encode_range): the
// contents of `dag` with `payload` of `count` colors (spec settings.codec) and the error
// `quality` measured on its ranges. Stream bytes spilled: none on this process.
Result<VdagContents> contents_with_payload(Dag dag, const BuildSettings& settings,
                                           VdagMetadata meta, EncodedPayload payload,
                                           const ColorQualityAccumulator& quality,
                                           std::uint64_t count);

}  // namespace voxdag::detail
