// Internal: the on-disk structures of .vdag v1 (docs/format.md is the normative spec).
//
// The structs below mirror the bytes field by field; they are never memcpy'd to or from a file.
// encode_*/decode_* store every field little-endian at offsetof(field), so the static_asserts on
// size and offsets are the single place that ties the code to the spec.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string_view>
#include <vector>

namespace voxdag::vdag {

// "VDAG\r\n\x1a\n": CR LF catches line-ending conversion, 0x1a stops DOS `type`, LF catches the
// reverse conversion (the PNG trick).
inline constexpr std::uint8_t kMagic[8] = {'V', 'D', 'A', 'G', '\r', '\n', 0x1a, '\n'};
inline constexpr std::uint32_t kVersion = 1;
inline constexpr std::uint32_t kMaxSections = 1024;
inline constexpr std::uint32_t kSectionOptional = 1u;
inline constexpr std::uint32_t kDagFlagMips = 1u;
inline constexpr std::uint32_t kMaxCodecName = 255;

struct FileHeader {
  std::uint8_t magic[8];
  std::uint32_t version;
  std::uint32_t flags;  // 0 in v1
  std::uint32_t section_count;
  std::uint32_t reserved;        // 0
  std::uint64_t file_size;       // total bytes, a multiple of 8
  std::uint64_t table_checksum;  // XXH3-64 of header bytes [0, 32) followed by the section table
};
static_assert(sizeof(FileHeader) == 40);
static_assert(offsetof(FileHeader, version) == 8 && offsetof(FileHeader, flags) == 12);
static_assert(offsetof(FileHeader, section_count) == 16 && offsetof(FileHeader, reserved) == 20);
static_assert(offsetof(FileHeader, file_size) == 24 && offsetof(FileHeader, table_checksum) == 32);

struct SectionEntry {
  std::uint8_t tag[4];
  std::uint32_t flags;  // bit 0 optional, other bits 0
  std::uint64_t offset;
  std::uint64_t size;
  std::uint64_t checksum;  // XXH3-64 of the section bytes
};
static_assert(sizeof(SectionEntry) == 32);
static_assert(offsetof(SectionEntry, flags) == 4 && offsetof(SectionEntry, offset) == 8);
static_assert(offsetof(SectionEntry, size) == 16 && offsetof(SectionEntry, checksum) == 24);

// DAGH: this fixed part, then u64 level_nodes[levels-1], then u64 level_starts[levels-2].
struct DagHeader {
  std::uint32_t levels;
  std::uint32_t index_variant;  // 0 counts, 1 prefix
  std::uint32_t flags;          // bit 0 mips
  std::uint32_t reserved;       // 0
  std::uint64_t voxel_count;
  std::uint64_t slot_count;
  std::uint64_t word_count;       // NODE size / 4
  std::uint64_t brick_count;      // BRCK size / 8
  std::uint64_t big_count_count;  // BIGC size / 8
};
static_assert(sizeof(DagHeader) == 56);
static_assert(offsetof(DagHeader, index_variant) == 4 && offsetof(DagHeader, flags) == 8);
static_assert(offsetof(DagHeader, reserved) == 12 && offsetof(DagHeader, voxel_count) == 16);
static_assert(offsetof(DagHeader, slot_count) == 24 && offsetof(DagHeader, word_count) == 32);
static_assert(offsetof(DagHeader, brick_count) == 40);
static_assert(offsetof(DagHeader, big_count_count) == 48);

// COLR: this fixed part, the codec name padded with zeros to a multiple of 8, then the payload.
struct ColorHeader {
  std::uint64_t color_count;
  std::uint64_t payload_size;
  std::uint32_t codec_name_size;  // 1..255
  std::uint32_t reserved;         // 0
};
static_assert(sizeof(ColorHeader) == 24);
static_assert(offsetof(ColorHeader, payload_size) == 8);
static_assert(offsetof(ColorHeader, codec_name_size) == 16);
static_assert(offsetof(ColorHeader, reserved) == 20);

// The v1 sections, in their required order.
inline constexpr std::string_view kTagMeta = "META";
inline constexpr std::string_view kTagDagHeader = "DAGH";
inline constexpr std::string_view kTagNodes = "NODE";
inline constexpr std::string_view kTagBricks = "BRCK";
inline constexpr std::string_view kTagBigCounts = "BIGC";
inline constexpr std::string_view kTagColors = "COLR";
inline constexpr std::string_view kV1Tags[] = {kTagMeta,   kTagDagHeader, kTagNodes,
                                               kTagBricks, kTagBigCounts, kTagColors};
inline constexpr std::size_t kV1SectionCount = std::size(kV1Tags);

inline constexpr std::uint64_t align8(std::uint64_t v) {
  return (v + 7) & ~std::uint64_t{7};
}

// Little-endian loads and stores at unaligned addresses.
template <class T>
inline T load_le(const std::uint8_t* p) {
  T v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<T>(T{p[i]} << (8 * i));
  return v;
}
template <class T>
inline void store_le(std::uint8_t* p, T v) {
  for (std::size_t i = 0; i < sizeof(T); ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

#define VOXDAG_VDAG_LOAD(p, S, f) (load_le<decltype(S::f)>((p) + offsetof(S, f)))
#define VOXDAG_VDAG_STORE(p, S, f, v) (store_le<decltype(S::f)>((p) + offsetof(S, f), (v)))

inline FileHeader decode_file_header(const std::uint8_t* p) {
  FileHeader h{};
  std::memcpy(h.magic, p, 8);
  h.version = VOXDAG_VDAG_LOAD(p, FileHeader, version);
  h.flags = VOXDAG_VDAG_LOAD(p, FileHeader, flags);
  h.section_count = VOXDAG_VDAG_LOAD(p, FileHeader, section_count);
  h.reserved = VOXDAG_VDAG_LOAD(p, FileHeader, reserved);
  h.file_size = VOXDAG_VDAG_LOAD(p, FileHeader, file_size);
  h.table_checksum = VOXDAG_VDAG_LOAD(p, FileHeader, table_checksum);
  return h;
}
inline void encode_file_header(std::uint8_t* p, const FileHeader& h) {
  std::memcpy(p, h.magic, 8);
  VOXDAG_VDAG_STORE(p, FileHeader, version, h.version);
  VOXDAG_VDAG_STORE(p, FileHeader, flags, h.flags);
  VOXDAG_VDAG_STORE(p, FileHeader, section_count, h.section_count);
  VOXDAG_VDAG_STORE(p, FileHeader, reserved, h.reserved);
  VOXDAG_VDAG_STORE(p, FileHeader, file_size, h.file_size);
  VOXDAG_VDAG_STORE(p, FileHeader, table_checksum, h.table_checksum);
}

inline SectionEntry decode_section_entry(const std::uint8_t* p) {
  SectionEntry e{};
  std::memcpy(e.tag, p, 4);
  e.flags = VOXDAG_VDAG_LOAD(p, SectionEntry, flags);
  e.offset = VOXDAG_VDAG_LOAD(p, SectionEntry, offset);
  e.size = VOXDAG_VDAG_LOAD(p, SectionEntry, size);
  e.checksum = VOXDAG_VDAG_LOAD(p, SectionEntry, checksum);
  return e;
}
inline void encode_section_entry(std::uint8_t* p, const SectionEntry& e) {
  std::memcpy(p, e.tag, 4);
  VOXDAG_VDAG_STORE(p, SectionEntry, flags, e.flags);
  VOXDAG_VDAG_STORE(p, SectionEntry, offset, e.offset);
  VOXDAG_VDAG_STORE(p, SectionEntry, size, e.size);
  VOXDAG_VDAG_STORE(p, SectionEntry, checksum, e.checksum);
}

inline DagHeader decode_dag_header(const std::uint8_t* p) {
  DagHeader h{};
  h.levels = VOXDAG_VDAG_LOAD(p, DagHeader, levels);
  h.index_variant = VOXDAG_VDAG_LOAD(p, DagHeader, index_variant);
  h.flags = VOXDAG_VDAG_LOAD(p, DagHeader, flags);
  h.reserved = VOXDAG_VDAG_LOAD(p, DagHeader, reserved);
  h.voxel_count = VOXDAG_VDAG_LOAD(p, DagHeader, voxel_count);
  h.slot_count = VOXDAG_VDAG_LOAD(p, DagHeader, slot_count);
  h.word_count = VOXDAG_VDAG_LOAD(p, DagHeader, word_count);
  h.brick_count = VOXDAG_VDAG_LOAD(p, DagHeader, brick_count);
  h.big_count_count = VOXDAG_VDAG_LOAD(p, DagHeader, big_count_count);
  return h;
}
inline void encode_dag_header(std::uint8_t* p, const DagHeader& h) {
  VOXDAG_VDAG_STORE(p, DagHeader, levels, h.levels);
  VOXDAG_VDAG_STORE(p, DagHeader, index_variant, h.index_variant);
  VOXDAG_VDAG_STORE(p, DagHeader, flags, h.flags);
  VOXDAG_VDAG_STORE(p, DagHeader, reserved, h.reserved);
  VOXDAG_VDAG_STORE(p, DagHeader, voxel_count, h.voxel_count);
  VOXDAG_VDAG_STORE(p, DagHeader, slot_count, h.slot_count);
  VOXDAG_VDAG_STORE(p, DagHeader, word_count, h.word_count);
  VOXDAG_VDAG_STORE(p, DagHeader, brick_count, h.brick_count);
  VOXDAG_VDAG_STORE(p, DagHeader, big_count_count, h.big_count_count);
}

inline ColorHeader decode_color_header(const std::uint8_t* p) {
  ColorHeader h{};
  h.color_count = VOXDAG_VDAG_LOAD(p, ColorHeader, color_count);
  h.payload_size = VOXDAG_VDAG_LOAD(p, ColorHeader, payload_size);
  h.codec_name_size = VOXDAG_VDAG_LOAD(p, ColorHeader, codec_name_size);
  h.reserved = VOXDAG_VDAG_LOAD(p, ColorHeader, reserved);
  return h;
}
inline void encode_color_header(std::uint8_t* p, const ColorHeader& h) {
  VOXDAG_VDAG_STORE(p, ColorHeader, color_count, h.color_count);
  VOXDAG_VDAG_STORE(p, ColorHeader, payload_size, h.payload_size);
  VOXDAG_VDAG_STORE(p, ColorHeader, codec_name_size, h.codec_name_size);
  VOXDAG_VDAG_STORE(p, ColorHeader, reserved, h.reserved);
}

#undef VOXDAG_VDAG_LOAD
#undef VOXDAG_VDAG_STORE

// Copies little-endian elements into host integers (memcpy on little-endian hosts).
template <class T>
inline void load_array_le(const std::uint8_t* p, std::span<T> out) {
  if constexpr (std::endian::native == std::endian::little) {
    if (!out.empty()) std::memcpy(out.data(), p, out.size_bytes());
  } else {
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = load_le<T>(p + i * sizeof(T));
  }
}
// A vector of n little-endian values read from p, copied once (no zero fill first) when the
// host is little-endian and p is aligned for T.
template <class T>
inline std::vector<T> load_vector_le(const std::uint8_t* p, std::uint64_t n) {
  if constexpr (std::endian::native == std::endian::little) {
    if (reinterpret_cast<std::uintptr_t>(p) % alignof(T) == 0) {
      const T* first = reinterpret_cast<const T*>(p);
      return std::vector<T>(first, first + n);
    }
  }
  std::vector<T> out(static_cast<std::size_t>(n));
  load_array_le<T>(p, out);
  return out;
}
template <class T>
inline void store_array_le(std::uint8_t* p, std::span<const T> in) {
  if constexpr (std::endian::native == std::endian::little) {
    if (!in.empty()) std::memcpy(p, in.data(), in.size_bytes());
  } else {
    for (std::size_t i = 0; i < in.size(); ++i) store_le<T>(p + i * sizeof(T), in[i]);
  }
}

// True for a codec name the format accepts: 1..255 bytes of printable ASCII (0x21..0x7e).
inline bool valid_codec_name(std::string_view s) {
  if (s.empty() || s.size() > kMaxCodecName) return false;
  for (char c : s)
    if (c < 0x21 || c > 0x7e) return false;
  return true;
}

}  // namespace voxdag::vdag

namespace voxdag::vdag {
// True when `text` is valid JSON (RFC 8259, UTF-8) whose top-level value is an object. Uses a
// validating parse that builds no DOM (vdag_read.cpp).
bool is_json_object(std::string_view text);

// XXH3-64 of header bytes [0, 32) followed by the `section_count` table entries at `file` + 40.
// Precondition: the buffer holds 40 + 32 * section_count bytes.
std::uint64_t table_checksum(const std::uint8_t* file, std::uint32_t section_count);
}  // namespace voxdag::vdag
