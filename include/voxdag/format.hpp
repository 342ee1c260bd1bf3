// voxdag/format.hpp — reading and writing .vdag files (format v1, spec in docs/format.md).
//
// A .vdag holds one Dag, one encoded color stream, and JSON metadata. Writers go through a
// temporary file in the target folder that is synced and renamed, so a failed or interrupted write
// never leaves a half-written file. Readers check every size, offset and checksum before use and
// fail with an Error naming the file, the problem and the byte offset; open_vdag maps the file
// and leaves the color payload's checksum for later (verify_vdag_colors).
//
// Layout in one line: a 40-byte header, a table of 32-byte section entries, then the sections
// META (JSON), DAGH (DAG header), NODE (u32 words), BRCK (u64 masks), BIGC (u64 escaped counts) and
// COLR (codec name + payload), each 8-byte aligned, zero padded, little-endian, XXH3-64
// checksummed.
//
// Thread safety: every function here is reentrant; none keeps state between calls.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "voxdag/dag.hpp"
#include "voxdag/error.hpp"
#include "voxdag/io.hpp"
#include "voxdag/packed_dag.hpp"

namespace voxdag {

inline constexpr std::uint32_t kVdagVersion = 1;

struct VdagContents {
  Dag dag;
  std::string codec;                        // codec name, e.g. "raw"
  std::uint64_t color_count = 0;            // == dag.slot_count()
  std::vector<std::uint8_t> color_payload;  // the codec's payload
  std::string metadata_json = "{}";         // a JSON object: source, settings, counts, timings
  // Set instead of color_payload (which is then empty) where the payload is not one owned
  // buffer: a spilled build's temporary files, a raw payload that is the color stream itself,
  // or (open_vdag) the payload borrowed from the file's mapping, which the source keeps alive
  // (ByteSource::contiguous() gives its bytes). Writers stream it from there; parse_vdag never
  // sets it.
  std::shared_ptr<const ByteSource> payload_source;
  // The DAG variant the file stores (section DVAR: ssvdag or psvdag), of the same voxels and
  // color mode as `dag`; null for a plain (svdag) file. Writers store it instead of the plain
  // node arrays (NODE, BRCK and BIGC are then empty); readers decode it, check it and expand it
  // into `dag` (PackedDag::to_dag with DAGH's index variant).
  std::shared_ptr<const PackedDag> variant;

  // Bytes of the payload, wherever it is.
  std::uint64_t payload_size() const {
    return payload_source ? payload_source->size() : color_payload.size();
  }
  // Moves payload_source's bytes into color_payload (cost: one read of the source, allocates
  // its size). kIo from the source.
  Result<void> load_payload();
};

// Serializes to bytes (deterministic: the same contents give the same bytes). Cost O(file size)
// time, one allocation of the file size. Errors (kInvalidArgument): metadata_json is not a JSON
// object, the codec name is empty, longer than 255 bytes or not printable ASCII, color_count
// differs from dag.slot_count(), or the Dag's level arrays do not have levels-1 / levels-2 entries.
Result<std::vector<std::uint8_t>> serialize_vdag(const VdagContents& contents);

// Parses bytes; `name` is used in error messages. Validates the DAG (Dag::from_parts) and that the
// color count matches; does not decode colors. Cost O(file size) time (checksums, copies);
// allocates about the file size for the arrays, never more than the input justifies. Errors:
// kBadMagic, kTruncated, kUnsupported (newer version, unknown required section or flag), kChecksum,
// kCorrupt, kTooLarge; each names `name` and the byte offset of the offending field.
Result<VdagContents> parse_vdag(std::span<const std::uint8_t> bytes, std::string_view name);

// Writes atomically (temporary file in the same folder, fsync, rename). kIo on failure, with the
// temporary removed; the serialize_vdag errors otherwise. Cost: serialize_vdag plus one write.
// A payload_source is read twice (checksum, then the write), in bounded pieces, never whole.
Result<void> write_vdag(const std::filesystem::path& path, const VdagContents& contents);

// Reads and parses a file: read_file_bytes then parse_vdag (every checksum checked, the payload
// copied into color_payload). kIo when it cannot be read.
Result<VdagContents> read_vdag(const std::filesystem::path& path);

struct VdagOpenSettings {
  // Check the COLR section's checksum at open (reads every payload byte). Off, it is checked
  // only by verify_vdag_colors (voxdag --verify); the codec's open still checks the payload's
  // structure, so an unverified corrupt payload gives wrong colors, never an out-of-bounds read.
  bool verify_colors = false;
  // Map the file (FileBytes); false, or a file that cannot be mapped (a pipe), reads it.
  bool map = true;
};

// Opens a file for reading in place: maps it (FileBytes::open), runs every check of parse_vdag
// except the COLR checksum unless settings.verify_colors (header, table, padding, the checksums
// of META, DAGH, NODE, BRCK and BIGC, section contents, Dag::from_parts, the color count), copies
// the metadata out and reads NODE, BRCK and BIGC into memory of their own (FileBytes::hold: a
// pread into transparent huge pages, cheaper than faulting the mapping in page by page), which
// the Dag's arrays borrow (DagParts, dag_array.hpp; on a big-endian machine they are copied,
// byte-swapped); payload_source borrows the payload in the mapping (contiguous() is its bytes)
// and keeps the mapping alive. Cost: O(DAG) reads (the copy, checksums and Dag::validate, on all
// threads of the TBB arena); memory the DAG (rounded up to 2 MiB) plus validation's scratch
// (vdag_open_memory); the payload's pages are read only when decoded. Errors as parse_vdag,
// naming the path; kIo when the file cannot be opened or read. The mapping's guarantees:
// FileBytes (a file truncated in place by another program while open can raise SIGBUS on a
// later color access).
Result<VdagContents> open_vdag(const std::filesystem::path& path,
                               const VdagOpenSettings& settings = {});

// The memory open_vdag(path) and opening its colors hold, estimated from the header, the section
// table, DAGH and COLR's header alone (a few pages of the file; no section checksum, no
// validation): the DAG's arrays (the copy of NODE + BRCK + BIGC; a DAG variant file: 3x its
// DVAR, for the section and the Dag it expands to), validation's scratch (2 bytes per brick, 16
// bytes per 64 words of each inner level, two arrays of 8 bytes per node of the largest level
// with at most 10 levels below it and two of 16 per node of the largest above), each block of
// 256 KiB or more rounded up to 2 MiB as on huge pages, and the codec's needs: 3 bytes per color
// for a codec that decodes at open (or one this program does not know: `voxdag` knows only the
// codecs in core), else the tables of its decoder, opened on the payload in place (what
// ColorDecoder::memory_bytes() counts beyond the payload; nothing when that open fails, which the
// real open then reports). The payload itself stays in the mapping: it costs address space, not
// memory. What the CLI's --max-memory checks. Errors: those of parse_vdag's steps 1-8, 10-13 and
// 15, naming the path; kIo when the file cannot be opened. Cost: O(sections + levels) plus the
// decoder's open (raw O(1); vbr reads its macro-block headers).
Result<std::uint64_t> vdag_open_memory(const std::filesystem::path& path);

// The COLR checksum of contents from open_vdag without verify_colors, checked now: kChecksum
// naming the file and the section's offset on a mismatch. Success without work for any other
// contents (their payload was checked when read, or built). Cost O(payload), no allocation.
// Thread-safe.
Result<void> verify_vdag_colors(const VdagContents& contents);

// ---- Lower level: the container, for tools (voxdag info), tests and fuzzers --------------------

// One entry of the section table, as found in a file.
struct VdagSection {
  std::array<char, 4> tag{};   // e.g. {'N','O','D','E'}
  std::uint32_t flags = 0;     // bit 0: optional (readers may skip it when they do not know it)
  std::uint64_t offset = 0;    // byte offset of the section in the file
  std::uint64_t size = 0;      // bytes, without the padding that follows
  std::uint64_t checksum = 0;  // XXH3-64 (seed 0) of the section bytes

  std::string_view tag_view() const { return {tag.data(), tag.size()}; }
};

// Header fields and section table of a file.
struct VdagLayout {
  std::uint32_t version = 0;
  std::uint64_t file_size = 0;
  std::vector<VdagSection> sections;  // in table (= file) order
};

// Checks the header and the section table (magic, version, sizes, table checksum, alignment,
// overlaps, padding, section checksums) without interpreting any section. Cost O(file size) for the
// checksums; allocates the table only. Errors as parse_vdag.
Result<VdagLayout> read_vdag_layout(std::span<const std::uint8_t> bytes, std::string_view name);

// The checksum the format uses everywhere: XXH3_64bits with seed 0. Cost O(bytes), no allocation.
std::uint64_t vdag_checksum(std::span<const std::uint8_t> bytes);

// Recomputes every section checksum and then the table checksum of a file in place, leaving all
// other bytes as they are. For tests and fuzzers that edit a file and still want to reach the
// checks behind the checksums. Needs a readable header and table inside `bytes` (kTruncated /
// kBadMagic / kCorrupt otherwise); sections that lie outside the buffer are left alone. No
// allocation.
Result<void> reseal_vdag_checksums(std::span<std::uint8_t> bytes);

}  // namespace voxdag
