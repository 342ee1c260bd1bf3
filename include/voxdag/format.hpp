// voxdag/format.hpp — reading and writing .vdag files (format v1, spec in docs/format.md).
//
// A .vdag holds one Dag, one encoded color stream, and JSON metadata. Writers go through a
// temporary file in the target folder that is synced and renamed, so a failed or interrupted write
// never leaves a half-written file. Readers check every size, offset and checksum before use and
// fail with an Error naming the file, the problem and the byte offset.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "voxdag/dag.hpp"
#include "voxdag/error.hpp"

namespace voxdag {

inline constexpr std::uint32_t kVdagVersion = 1;

struct VdagContents {
  Dag dag;
  std::string codec;                        // codec name, e.g. "raw"
  std::uint64_t color_count = 0;            // == dag.slot_count()
  std::vector<std::uint8_t> color_payload;  // the codec's payload
  std::string metadata_json = "{}";         // a JSON object: source, settings, counts, timings
};

// Serializes to bytes (deterministic: the same contents give the same bytes).
Result<std::vector<std::uint8_t>> serialize_vdag(const VdagContents& contents);

// Parses bytes; `name` is used in error messages. Validates the DAG (Dag::from_parts) and that the
// color count matches; does not decode colors.
Result<VdagContents> parse_vdag(std::span<const std::uint8_t> bytes, std::string_view name);

// Writes atomically (temporary file in the same folder, fsync, rename). kIo on failure, with the
// temporary removed.
Result<void> write_vdag(const std::filesystem::path& path, const VdagContents& contents);

// Reads and parses a file.
Result<VdagContents> read_vdag(const std::filesystem::path& path);

}  // namespace voxdag
