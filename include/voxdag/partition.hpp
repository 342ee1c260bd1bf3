// voxdag/partition.hpp — partitioned builds: parts that any scheduler runs, merged exactly.
//
// `voxdag build SCENE --part I/N` builds part I (0-based) of N: a contiguous range of the grid's
// chunks (aligned cubes of --chunk cells, 64³ by default) in Morton order, balanced by the voxels
// estimated per chunk from the binned triangles (voxel files: the voxels counted per chunk), not
// by volume. A part holds its sub-DAG (DagPartial: the unique nodes at and below the chunk level
// and the chunk roots) and its slice of the color stream, the part's voxels' colors in Morton
// order. `voxdag merge` hash-conses the sub-DAGs in part order level by level (dag_partial.hpp),
// which gives the single-process DAG byte for byte, and appends the slices, which is the
// single-process color stream; then it encodes the stream with the build's codec exactly as a
// single build does, so the merged .vdag is byte-identical to `voxdag build SCENE` (META aside).
//
// Why the slices are kept unencoded: a codec block (vbr's 16 384-color macro blocks, bc1's 16)
// starts at a fixed index of the whole stream, and a part does not know its first color's index
// until the parts before it are voxelized. Codecs that cannot stream (capabilities().streams
// false: image, one 2D image of the whole stream; palette, one global palette) would make the
// merge hold every color, and are refused by build_part with kInvalidArgument. So are --mips builds
// (a mip color above the chunk level averages voxels of several parts, and its slot falls between
// slices).
//
// The merge reads the parts' colors in place (ColorStream::borrow over the mapped COLS sections):
// no temporary copy of the stream. Encoding the blocks where the colors are needs per codec
// (ColorCodec::range_unit / encode_range): raw, nothing (the payload is the stream); bc1, nothing
// (fixed 16-color blocks, a header and the blocks); vbr, nothing without psnr= (standalone
// 16384-color payloads stitch, block_stitch.hpp), but vbr:psnr= searches its threshold on the
// whole stream; block, the per-file context table (and with psnr= the step) from a sample of every
// blocks/256-th block, gathered before any block is coded; image and palette, impossible (one
// image, one palette of the whole stream). The MPI engine does this (mpi_build.hpp); `merge`
// encodes on one machine, the codecs' encoders using every core (TBB) over the blocks.
//
// The part file (.vdagp, spec in docs/format.md "Partial files") has its own header naming the
// scene (a hash of the input file), the settings (a hash of their canonical JSON), N, I and the
// version, and XXH3-64 checksums of the header and every section.
//
// Thread safety: reentrant; each call uses up to settings.threads TBB threads.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "voxdag/color_stream.hpp"
#include "voxdag/dag_partial.hpp"
#include "voxdag/error.hpp"
#include "voxdag/io.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {

inline constexpr std::uint32_t kPartVersion = 1;

// Which part: index in [0, count), count in [1, 65536].
struct PartId {
  std::uint32_t index = 0, count = 1;
};
// Parses "I/N" (0 <= I < N <= 65536); kInvalidArgument with the reason otherwise.
Result<PartId> parse_part_id(std::string_view text);

// The fixed fields of a part file's header (docs/format.md).
struct PartHeader {
  std::uint32_t version = kPartVersion;
  PartId part;
  // XXH3-64 of the input file's bytes (a .gltf: with the external buffers and images it names)
  std::uint64_t scene_id = 0;
  std::uint64_t settings_id = 0;  // XXH3-64 of settings_json
  std::uint32_t levels = 0, chunk_bits = 0;
  std::uint64_t chunk_first = 0, chunk_end = 0;  // chunk codes [first, end)
  std::uint64_t voxel_count = 0, color_count = 0;
};

// One part in memory (build_part's result, or read_part's without the colors).
struct PartContents {
  PartHeader header;
  // The META section: {"settings": the canonical settings (partition_settings_json), "input":
  // the input-specific metadata of a build (source, up_axis, warnings, ...), "part": figures of
  // this part (seconds, peak memory, estimated voxels)}.
  std::string meta_json = "{}";
  DagPartial dag;
  std::shared_ptr<const ColorStream> colors;  // color_count colors, in memory or spilled
};

// The settings that change a build's output, as canonical JSON (sorted keys): requested
// resolution, index, mips, codec spec, chunk size, blend cutoff, up axis. Parts must agree on it.
std::string partition_settings_json(const BuildSettings& settings);

// Builds part `part` of `input` (mesh or voxel file) under settings (memory budget, spill
// folder, threads as for build_from_file; the colors spill under the budget). Errors:
// build_from_file's; kInvalidArgument for --mips or a codec that cannot stream (see above), or a
// part index out of range. A part without voxels is valid. Cost: binning the whole mesh, then
// voxelizing the part's chunks; memory: the mesh, the part's unique nodes and its colors.
Result<PartContents> build_part(const std::filesystem::path& input, const BuildSettings& settings,
                                PartId part);

// Writes a part file atomically (temporary file, rename); the colors are read twice (checksum,
// write) in bounded pieces. kIo on failure.
Result<void> write_part(const std::filesystem::path& path, const PartContents& part);

// The part file's bytes as one buffer (for MPI messages and tests). kIo from a spilled stream.
Result<std::vector<std::uint8_t>> serialize_part(const PartContents& part);

// A sub-DAG as bytes (the DAGP section of a part file, docs/format.md; also the MPI engine's
// message). Cost O(nodes); allocates the result.
std::vector<std::uint8_t> serialize_dag_partial(const DagPartial& dag);
// Parses serialize_dag_partial's bytes; `base` (the bytes' offset in their file) and `name` for
// messages. kTruncated / kCorrupt naming the offset. DagBuilder::add_partial checks the rest
// (child ids, masks, chunk order, the voxel count).
Result<DagPartial> parse_dag_partial(std::span<const std::uint8_t> bytes, std::uint64_t base,
                                     const std::string& name);

// An opened part file: header, META and DAG read and checked (magic, version, header checksum,
// sizes against the file size, META and DAGP checksums, the DAG's shape); the colors stay in the
// file and are checked against their checksum when read (PartFile::colors_in_place).
class PartFile {
 public:
  // Opens `path`. kIo, kBadMagic, kUnsupported (version), kTruncated, kChecksum, kCorrupt, each
  // naming the file and the byte offset.
  static Result<PartFile> open(const std::filesystem::path& path);
  // Parses a part held in memory (a serialize_part buffer); `name` for messages. Same errors.
  static Result<PartFile> parse(std::vector<std::uint8_t> bytes, std::string name);
  const PartHeader& header() const { return header_; }
  const std::string& meta_json() const { return meta_; }
  const std::string& name() const { return name_; }
  // Moves the DAG out (once).
  DagPartial take_dag() { return std::move(dag_); }
  // The COLS section in place, for ColorStream::borrow (which checks its checksum on every pass
  // and releases the mapped pages it has read). The range keeps the file open. O(1), no copy.
  ColorStream::Borrowed colors_in_place() const;

 private:
  static Result<PartFile> from(std::shared_ptr<const FileBytes> file,
                               std::vector<std::uint8_t> bytes, std::string name);
  std::span<const std::uint8_t> bytes() const { return file_ ? file_->bytes() : *bytes_; }
  PartHeader header_;
  std::string meta_, name_;
  DagPartial dag_;
  std::shared_ptr<const FileBytes> file_;                   // open(): the mapped file
  std::shared_ptr<const std::vector<std::uint8_t>> bytes_;  // parse(): the whole part
  std::uint64_t colors_offset_ = 0, colors_checksum_ = 0;
};

struct MergeSettings {
  std::uint64_t memory_budget = 0;  // as BuildSettings::memory_budget for the encoding
  std::filesystem::path spill_dir;  // the payload's temporary files (MPI: the received stream's)
  unsigned threads = 0;             // 0: all cores
  ProgressFn progress;              // stages "merge", "colors"
};

// Merges parts (in any order on input; sorted by index) into .vdag contents: checks that they
// are parts 0..N-1 of one scene, one settings and one version, each exactly once (kInvalidArgument
// naming the differing, missing or duplicated part), that their chunk ranges follow each other
// (kCorrupt), merges the sub-DAGs, and encodes the parts' colors with the build's codec reading
// them in place from the parts' COLS sections (ColorStream::borrow: no temporary copy of the
// stream, never all in memory; every COLS checksum checked on every pass).
// The result's DAG and payload are the single-process build's; META records "parts".
Result<VdagContents> merge_parts(std::vector<PartFile> parts, const MergeSettings& settings);

// Opens `paths`, merge_parts, write_vdag to `output` (temporary file + rename: a failed or
// interrupted merge leaves no output).
Result<void> merge_part_files(std::span<const std::filesystem::path> paths,
                              const std::filesystem::path& output, const MergeSettings& settings);

}  // namespace voxdag
