// block_stitch.hpp (private) — the streaming encoder shared by block codecs (vbr, bc1): every
// block of a ColorStream is encoded as a standalone payload with the codec's encode(), and a
// codec-specific Stitcher appends that payload's sections to the sections of the whole payload.
// The result is byte-identical to encode() on the whole stream, when the stream's blocks are
// whole codec blocks (ColorStream::kBlockColors is a multiple of 16384).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <vector>

#include "voxdag/color_stream.hpp"

namespace voxdag::detail {

// A growing section of a payload: in memory, or appended to a temporary file through a bounded
// buffer (4 MiB) when the policy spills.
class PayloadSection {
 public:
  // Creates the temporary file when `spill`. kIo as SpillFile::create.
  Result<void> open(bool spill, const std::filesystem::path& dir);
  Result<void> append(const std::uint8_t* p, std::size_t n);
  // Writes the buffered bytes to the file (no-op in memory). kIo.
  Result<void> flush();
  std::vector<std::uint8_t>& memory() { return buf_; }
  std::shared_ptr<SpillFile> file() const { return file_; }

 private:
  static constexpr std::size_t kFlush = 4 << 20;
  std::vector<std::uint8_t> buf_;
  std::shared_ptr<SpillFile> file_;
};

// Adds standalone payloads, in stream order, to the sections of the whole payload.
class Stitcher {
 public:
  virtual ~Stitcher() = default;
  // Opens the sections (temporary files when `spill`).
  virtual Result<void> open(bool spill, const std::filesystem::path& dir) = 0;
  // One standalone payload of `colors` colors, as encode() wrote it (already validated).
  virtual Result<void> add(std::span<const std::uint8_t> part, std::uint64_t colors) = 0;
  // The whole payload's header for `count` colors, and its sections in payload order (flushed).
  virtual Result<void> finish(std::uint64_t count, std::vector<std::uint8_t>& header,
                              std::vector<PayloadSection*>& sections) = 0;
};

// The streaming encoder of a block codec: encodes `colors` block by block with codec.encode(),
// stitches with `stitcher`, calls settings.compare with each block's decoded colors, and returns
// one in-memory piece, or (settings.spill) the header followed by the sections' temporary files.
// kInvalidArgument when the stream's blocks are not whole vbr macro blocks; the codec's errors;
// kIo from the temporary files.
Result<EncodedPayload> encode_blocks_stitched(const ColorCodec& codec,
                                              std::shared_ptr<const ColorStream> colors,
                                              std::string_view options,
                                              const StreamEncodeSettings& settings,
                                              Stitcher& stitcher);

// The stitcher's whole payload for `count` colors: one in-memory piece, or (spill) the header
// followed by the sections' temporary files. kIo.
Result<EncodedPayload> finish_stitched(Stitcher& stitcher, std::uint64_t count, bool spill);

// A payload's bytes in one vector. kIo reading its temporary files.
Result<std::vector<std::uint8_t>> payload_bytes(const EncodedPayload& payload);

// ColorCodec::encode_range of a block codec whose standalone payloads stitch: each process
// encodes its range with encode_stream and sends that payload to the root, which stitches them
// in process order with `stitcher` (a fresh one). Empty ranges send nothing. Bytes sent: the
// range's payload plus 8. Errors: encode_stream's, the collective's, kCorrupt when the ranges'
// colors do not add up to `total`.
Result<EncodedPayload> encode_range_stitched(const ColorCodec& codec,
                                             std::shared_ptr<const ColorStream> range,
                                             std::uint64_t total, std::string_view options,
                                             const StreamEncodeSettings& settings,
                                             const RangeCollective& collective, Stitcher& stitcher);

}  // namespace voxdag::detail
