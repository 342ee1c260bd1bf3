// .vdag v1 reader: container checks (header, table, checksums) and section parsing.
//
// Order of checks (docs/format.md, "Validation"): magic, header size, version, file size, table
// bounds, table checksum, header flags, table entries (bounds, alignment, overlap, padding),
// section checksums, section tags, then the sections' contents, Dag::from_parts, color count.
// Nothing is allocated before the sizes it depends on have been checked against the input.
// Each step is a function returning what it read (read_header, read_section_table,
// check_section_checksums = read_vdag_layout; find_v1_sections, read_dag_header,
// check_array_sections, check_counts, read_level_tables, read_meta, read_color_section, load_dag
// = parse), and every check is one Input::require(cond, code, offset, message...).
#include <fmt/format.h>
#define XXH_STATIC_LINKING_ONLY  // XXH3_state_t on the stack
#include <xxhash.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <nlohmann/json.hpp>

#include "format/vdag_layout.hpp"
#include "format/vdag_variant.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/format.hpp"
#include "voxdag/io.hpp"
#include "voxdag/node_layout.hpp"

namespace voxdag {

namespace vdag {

bool is_json_object(std::string_view text) {
  std::size_t i = 0;
  while (i < text.size() &&
         (text[i] == ' ' || text[i] == '\t' || text[i] == '\n' || text[i] == '\r'))
    ++i;
  if (i == text.size() || text[i] != '{') return false;
  return nlohmann::json::accept(text.begin(), text.end());
}

std::uint64_t table_checksum(const std::uint8_t* file, std::uint32_t section_count) {
  XXH3_state_t state;
  XXH3_INITSTATE(&state);
  XXH3_64bits_reset(&state);
  XXH3_64bits_update(&state, file, offsetof(FileHeader, table_checksum));
  XXH3_64bits_update(&state, file + sizeof(FileHeader),
                     std::size_t{section_count} * sizeof(SectionEntry));
  return XXH3_64bits_digest(&state);
}

}  // namespace vdag

namespace {

using namespace vdag;

// A tag as text for messages: the four characters, or \xNN for bytes that are not printable.
std::string tag_text(std::string_view tag) {
  std::string out;
  for (unsigned char c : tag) {
    if (c >= 0x20 && c < 0x7f && c != '\'' && c != '\\')
      out += static_cast<char>(c);
    else
      out += fmt::format("\\x{:02x}", c);
  }
  return out;
}

// Offset of a field of section-table entry `i`.
std::int64_t entry_field(std::size_t i, std::size_t field) {
  return static_cast<std::int64_t>(sizeof(FileHeader) + i * sizeof(SectionEntry) + field);
}

std::int64_t at(std::uint64_t base, std::uint64_t field = 0) {
  return static_cast<std::int64_t>(base + field);
}

}  // namespace

std::uint64_t vdag_checksum(std::span<const std::uint8_t> bytes) {
  return XXH3_64bits(bytes.data(), bytes.size());
}

namespace {

// The bytes being read and their name for messages, with the one check every step uses.
struct Input {
  std::span<const std::uint8_t> bytes;
  std::string name;
  // A copy of bytes [held_at, held_at + held.size()) of the input (FileBytes::hold: an opened
  // file's NODE, BRCK and BIGC), read instead of the input for the sections inside it; empty
  // when none. `held_owner` keeps it alive.
  std::span<const std::uint8_t> held{};
  std::uint64_t held_at = 0;
  std::shared_ptr<const void> held_owner{};

  const std::uint8_t* base() const { return bytes.data(); }
  std::uint64_t size() const { return bytes.size(); }
  bool in_held(const VdagSection& s) const {
    return !held.empty() && s.offset >= held_at && s.offset + s.size <= held_at + held.size();
  }
  // The bytes of section `s` (bounds checked by read_section_table): from the copy when held.
  std::span<const std::uint8_t> section(const VdagSection& s) const {
    return in_held(s) ? held.subspan(s.offset - held_at, s.size) : bytes.subspan(s.offset, s.size);
  }

  // Ok when `ok`; else the error `code` at byte `offset` of the file, with the message formatted
  // (only then) from `message` and `args`. The arguments are evaluated either way: they must be
  // valid when the check passes.
  template <class... A>
  Result<void> require(bool ok, ErrorCode code, std::int64_t offset,
                       fmt::format_string<A...> message, A&&... args) const {
    if (ok) return {};
    return fail(code, fmt::format(message, std::forward<A>(args)...), name, offset);
  }
};

// Magic, header size, version, file size, table bounds, table checksum, header flags.
Result<FileHeader> read_header(const Input& in) {
  const std::uint64_t n = in.size();
  const std::uint8_t* base = in.base();
  const std::size_t magic_len = static_cast<std::size_t>(std::min<std::uint64_t>(n, 8));
  VOXDAG_RETURN_IF_ERROR(in.require(n != 0, ErrorCode::kTruncated, 0, "file is empty"));
  if (std::memcmp(base, kMagic, magic_len) != 0) {
    VOXDAG_RETURN_IF_ERROR(
        in.require(magic_len < 4 || std::memcmp(base, kMagic, 4) != 0, ErrorCode::kBadMagic, 4,
                   "bad magic: bytes 4..7 should be 0d 0a 1a 0a (line endings converted by a "
                   "text-mode transfer?)"));
    return fail(ErrorCode::kBadMagic, "bad magic: not a .vdag file", in.name, 0);
  }
  VOXDAG_RETURN_IF_ERROR(in.require(n >= sizeof(FileHeader), ErrorCode::kTruncated, at(n),
                                    "truncated header: file is {} bytes, the header needs {}", n,
                                    sizeof(FileHeader)));

  const FileHeader h = decode_file_header(base);
  VOXDAG_RETURN_IF_ERROR(in.require(h.version != 0, ErrorCode::kCorrupt,
                                    offsetof(FileHeader, version), "format version 0 is invalid"));
  VOXDAG_RETURN_IF_ERROR(
      in.require(h.version <= kVersion, ErrorCode::kUnsupported, offsetof(FileHeader, version),
                 "format version {} is newer than this reader (version {})", h.version, kVersion));
  VOXDAG_RETURN_IF_ERROR(in.require(h.file_size <= n, ErrorCode::kTruncated, at(n),
                                    "file is truncated: {} bytes, but its header declares {}", n,
                                    h.file_size));
  VOXDAG_RETURN_IF_ERROR(in.require(h.file_size >= n, ErrorCode::kCorrupt, at(h.file_size),
                                    "{} bytes follow the declared end of the file at byte {}",
                                    n - h.file_size, h.file_size));
  VOXDAG_RETURN_IF_ERROR(in.require(
      h.section_count <= kMaxSections, ErrorCode::kTooLarge, offsetof(FileHeader, section_count),
      "section count {} exceeds the limit of {}", h.section_count, kMaxSections));
  const std::uint64_t table_end =
      sizeof(FileHeader) + std::uint64_t{h.section_count} * sizeof(SectionEntry);
  VOXDAG_RETURN_IF_ERROR(
      in.require(table_end <= n, ErrorCode::kTruncated, at(n),
                 "section table of {} entries ends at byte {}, past the end of the {}-byte file",
                 h.section_count, table_end, n));
  const std::uint64_t table_sum = table_checksum(base, h.section_count);
  VOXDAG_RETURN_IF_ERROR(in.require(
      table_sum == h.table_checksum, ErrorCode::kChecksum, offsetof(FileHeader, table_checksum),
      "header/section table checksum mismatch: stored {:016x}, computed {:016x}", h.table_checksum,
      table_sum));
  VOXDAG_RETURN_IF_ERROR(in.require(h.flags == 0, ErrorCode::kUnsupported,
                                    offsetof(FileHeader, flags), "unknown header flags 0x{:x}",
                                    h.flags));
  VOXDAG_RETURN_IF_ERROR(in.require(h.reserved == 0, ErrorCode::kCorrupt,
                                    offsetof(FileHeader, reserved),
                                    "reserved header field is {}, must be 0", h.reserved));
  VOXDAG_RETURN_IF_ERROR(in.require(h.file_size % 8 == 0, ErrorCode::kCorrupt,
                                    offsetof(FileHeader, file_size),
                                    "file size {} is not a multiple of 8", h.file_size));
  return h;
}

// Bytes [from, to) are zero (padding).
Result<void> require_zero(const Input& in, std::uint64_t from, std::uint64_t to) {
  for (std::uint64_t i = from; i < to; ++i)
    VOXDAG_RETURN_IF_ERROR(in.require(in.base()[i] == 0, ErrorCode::kCorrupt, at(i),
                                      "padding byte is 0x{:02x}, must be 0", in.base()[i]));
  return {};
}

// The table entries in file order: flags, bounds, alignment, no overlap, no gap, zero padding
// between the sections and after the last one.
Result<std::vector<VdagSection>> read_section_table(const Input& in, const FileHeader& h) {
  const std::uint64_t n = in.size();
  std::vector<VdagSection> sections;
  sections.reserve(h.section_count);
  std::uint64_t prev_end =
      sizeof(FileHeader) + std::uint64_t{h.section_count} * sizeof(SectionEntry);
  std::string prev_what = "the section table";
  for (std::uint32_t i = 0; i < h.section_count; ++i) {
    const SectionEntry e = decode_section_entry(in.base() + entry_field(i, 0));
    VdagSection s;
    std::memcpy(s.tag.data(), e.tag, 4);
    s.flags = e.flags;
    s.offset = e.offset;
    s.size = e.size;
    s.checksum = e.checksum;
    const std::string tag = tag_text(s.tag_view());
    const std::int64_t flags_at = entry_field(i, offsetof(SectionEntry, flags));
    const std::int64_t offset_at = entry_field(i, offsetof(SectionEntry, offset));
    VOXDAG_RETURN_IF_ERROR(in.require((e.flags & ~kSectionOptional) == 0, ErrorCode::kUnsupported,
                                      flags_at, "section '{}' has unknown flags 0x{:x}", tag,
                                      e.flags));
    VOXDAG_RETURN_IF_ERROR(in.require(e.offset <= n, ErrorCode::kCorrupt, offset_at,
                                      "section '{}' offset {} is outside the {}-byte file", tag,
                                      e.offset, n));
    VOXDAG_RETURN_IF_ERROR(in.require(
        e.size <= n - e.offset, ErrorCode::kTooLarge, entry_field(i, offsetof(SectionEntry, size)),
        "section '{}' at byte {} declares {} bytes, past the end of the {}-byte file", tag,
        e.offset, e.size, n));
    VOXDAG_RETURN_IF_ERROR(in.require(e.offset % 8 == 0, ErrorCode::kCorrupt, offset_at,
                                      "section '{}' offset {} is not 8-byte aligned", tag,
                                      e.offset));
    VOXDAG_RETURN_IF_ERROR(in.require(e.offset >= prev_end, ErrorCode::kCorrupt, offset_at,
                                      "section '{}' at byte {} overlaps {}, which ends at byte {}",
                                      tag, e.offset, prev_what, prev_end));
    VOXDAG_RETURN_IF_ERROR(
        in.require(e.offset == align8(prev_end), ErrorCode::kCorrupt, offset_at,
                   "section '{}' at byte {} leaves a gap after {} (expected byte {})", tag,
                   e.offset, prev_what, align8(prev_end)));
    VOXDAG_RETURN_IF_ERROR(require_zero(in, prev_end, e.offset));
    prev_end = e.offset + e.size;
    prev_what = fmt::format("section '{}'", tag);
    sections.push_back(s);
  }
  VOXDAG_RETURN_IF_ERROR(in.require(align8(prev_end) == n, ErrorCode::kCorrupt,
                                    at(align8(prev_end)),
                                    "{} unused bytes follow {} (the file should end at byte {})",
                                    n - align8(prev_end), prev_what, align8(prev_end)));
  VOXDAG_RETURN_IF_ERROR(require_zero(in, prev_end, n));
  return sections;
}

// Every section's checksum; COLR's only when `check_colors`.
Result<void> check_section_checksums(const Input& in, std::span<const VdagSection> sections,
                                     bool check_colors) {
  for (const VdagSection& s : sections) {
    if (!check_colors && s.tag_view() == kTagColors) continue;
    const std::uint64_t sum = vdag_checksum(in.section(s));
    VOXDAG_RETURN_IF_ERROR(
        in.require(sum == s.checksum, ErrorCode::kChecksum, at(s.offset),
                   "section '{}' checksum mismatch: stored {:016x}, computed {:016x}",
                   tag_text(s.tag_view()), s.checksum, sum));
  }
  return {};
}

// The sections an open copies out of the mapping (FileBytes::hold): from the first section tagged
// NODE to the end of the first tagged BIGC after it, when both are there (a variant file's are
// empty); the checks that follow name whatever else is wrong. Sets in.held.
Result<void> hold_dag_sections(Input& in, std::span<const VdagSection> sections,
                               const FileBytes& file) {
  auto tagged = [&](std::string_view tag, std::size_t from) {
    for (std::size_t i = from; i < sections.size(); ++i)
      if (sections[i].tag_view() == tag) return i;
    return sections.size();
  };
  const std::size_t nodes = tagged(kTagNodes, 0);
  const std::size_t big = nodes < sections.size() ? tagged(kTagBigCounts, nodes) : nodes;
  if (big >= sections.size()) return {};
  const std::uint64_t begin = sections[nodes].offset;
  const std::uint64_t end = sections[big].offset + sections[big].size;
  if (end <= begin) return {};
  VOXDAG_ASSIGN_OR_RETURN(FileBytes::Held h, file.hold(begin, end - begin));
  in.held = h.bytes;
  in.held_at = begin;
  in.held_owner = std::move(h.owner);
  return {};
}

// read_vdag_layout; the COLR section's checksum is checked only when `check_colors`; NODE, BRCK
// and BIGC read from a copy (hold_dag_sections) when `file` is given.
Result<VdagLayout> read_layout(Input& in, bool check_colors, const FileBytes* file = nullptr) {
  VOXDAG_ASSIGN_OR_RETURN(const FileHeader h, read_header(in));
  VdagLayout layout;
  layout.version = h.version;
  layout.file_size = h.file_size;
  VOXDAG_ASSIGN_OR_RETURN(layout.sections, read_section_table(in, h));
  if (file) VOXDAG_RETURN_IF_ERROR(hold_dag_sections(in, layout.sections, *file));
  VOXDAG_RETURN_IF_ERROR(check_section_checksums(in, layout.sections, check_colors));
  return layout;
}

}  // namespace

Result<VdagLayout> read_vdag_layout(std::span<const std::uint8_t> bytes, std::string_view name) {
  Input in{.bytes = bytes, .name = std::string(name)};
  return read_layout(in, true);
}

Result<void> reseal_vdag_checksums(std::span<std::uint8_t> bytes) {
  const std::uint64_t n = bytes.size();
  std::uint8_t* base = bytes.data();
  if (n < sizeof(FileHeader))
    return fail(ErrorCode::kTruncated, "truncated header", {}, static_cast<std::int64_t>(n));
  if (std::memcmp(base, kMagic, 8) != 0) return fail(ErrorCode::kBadMagic, "bad magic", {}, 0);
  const FileHeader h = decode_file_header(base);
  if (h.section_count > kMaxSections)
    return fail(ErrorCode::kCorrupt, "section count over the limit", {},
                offsetof(FileHeader, section_count));
  if (sizeof(FileHeader) + std::uint64_t{h.section_count} * sizeof(SectionEntry) > n)
    return fail(ErrorCode::kTruncated, "section table runs past the buffer", {},
                static_cast<std::int64_t>(n));
  for (std::uint32_t i = 0; i < h.section_count; ++i) {
    std::uint8_t* ep = base + entry_field(i, 0);
    SectionEntry e = decode_section_entry(ep);
    if (e.offset > n || e.size > n - e.offset) continue;
    e.checksum = vdag_checksum({base + e.offset, static_cast<std::size_t>(e.size)});
    encode_section_entry(ep, e);
  }
  store_le<std::uint64_t>(base + offsetof(FileHeader, table_checksum),
                          table_checksum(base, h.section_count));
  return {};
}

namespace {

// The six v1 sections, found in the table in their order.
struct V1Sections {
  const VdagSection *meta, *dag_header, *nodes, *bricks, *big_counts, *colors;
  const VdagSection* variant = nullptr;  // a DAG variant file's DVAR (vdag_variant.hpp)
};

// Tags: each v1 section once, in order; unknown optional sections skipped.
Result<V1Sections> find_v1_sections(const Input& in, const VdagLayout& layout) {
  const VdagSection* found[kV1SectionCount] = {};
  std::size_t next = 0;               // index into kV1Tags of the next section expected
  const VdagSection* dvar = nullptr;  // a DAG variant file's DVAR (vdag_variant.hpp)
  for (std::size_t i = 0; i < layout.sections.size(); ++i) {
    const VdagSection& s = layout.sections[i];
    if (s.tag_view() == kTagVariant) {
      if (s.flags != 0 || dvar || next != kV1SectionCount - 1)
        return fail(ErrorCode::kCorrupt,
                    "section 'DVAR' must be required, single, and between 'BIGC' and 'COLR'",
                    in.name, entry_field(i, 0));
      dvar = &s;
      continue;
    }
    const auto it = std::find(std::begin(kV1Tags), std::end(kV1Tags), s.tag_view());
    if (it == std::end(kV1Tags)) {
      if (s.flags & kSectionOptional) continue;
      return fail(ErrorCode::kUnsupported,
                  fmt::format("unknown required section '{}'", tag_text(s.tag_view())), in.name,
                  entry_field(i, 0));
    }
    const std::size_t k = static_cast<std::size_t>(it - std::begin(kV1Tags));
    // v1 sections are required; one file, one encoding
    VOXDAG_RETURN_IF_ERROR(
        in.require(s.flags == 0, ErrorCode::kCorrupt, entry_field(i, offsetof(SectionEntry, flags)),
                   "section '{}' is marked optional, but v1 requires it", kV1Tags[k]));
    VOXDAG_RETURN_IF_ERROR(in.require(!found[k], ErrorCode::kCorrupt, entry_field(i, 0),
                                      "duplicate section '{}'", kV1Tags[k]));
    if (k < next)  // next >= 1 here
      return fail(ErrorCode::kCorrupt,
                  fmt::format("section '{}' is out of order: it must come before '{}'", kV1Tags[k],
                              kV1Tags[next - 1]),
                  in.name, entry_field(i, 0));
    found[k] = &s;
    next = k + 1;
  }
  for (std::size_t k = 0; k < kV1SectionCount; ++k)
    VOXDAG_RETURN_IF_ERROR(in.require(found[k] != nullptr, ErrorCode::kCorrupt,
                                      offsetof(FileHeader, section_count),
                                      "required section '{}' is missing", kV1Tags[k]));
  return V1Sections{found[0], found[1], found[2], found[3], found[4], found[5], dvar};
}

// DAGH's fixed part and where its two level tables lie.
struct DagHeaderRead {
  DagHeader header;
  std::uint64_t offset = 0;           // of the section
  std::uint64_t level_nodes_at = 0;   // byte offset of the nodes-per-level table (levels - 1)
  std::uint64_t level_starts_at = 0;  // byte offset of the level-start table (levels - 2)
  bool mips() const { return (header.flags & kDagFlagMips) != 0; }
  IndexVariant index() const { return static_cast<IndexVariant>(header.index_variant); }
  std::int64_t field(std::size_t field_offset) const { return at(offset, field_offset); }
};

// DAGH: size of the fixed part, levels, index variant, flags, reserved, size of the tables.
Result<DagHeaderRead> read_dag_header(const Input& in, const VdagSection& dagh) {
  VOXDAG_RETURN_IF_ERROR(in.require(dagh.size >= sizeof(DagHeader), ErrorCode::kCorrupt,
                                    at(dagh.offset),
                                    "DAGH section is {} bytes, shorter than its {}-byte fixed part",
                                    dagh.size, sizeof(DagHeader)));
  DagHeaderRead r;
  r.header = decode_dag_header(in.base() + dagh.offset);
  r.offset = dagh.offset;
  const DagHeader& dh = r.header;
  VOXDAG_RETURN_IF_ERROR(in.require(dh.levels >= kMinLevels && dh.levels <= kMaxLevels,
                                    ErrorCode::kCorrupt, r.field(offsetof(DagHeader, levels)),
                                    "DAG levels {} outside {}..{}", dh.levels, kMinLevels,
                                    kMaxLevels));
  VOXDAG_RETURN_IF_ERROR(
      in.require(dh.index_variant <= static_cast<std::uint32_t>(IndexVariant::kPrefix),
                 ErrorCode::kUnsupported, r.field(offsetof(DagHeader, index_variant)),
                 "unknown index variant {}", dh.index_variant));
  VOXDAG_RETURN_IF_ERROR(in.require((dh.flags & ~kDagFlagMips) == 0, ErrorCode::kUnsupported,
                                    r.field(offsetof(DagHeader, flags)), "unknown DAG flags 0x{:x}",
                                    dh.flags));
  VOXDAG_RETURN_IF_ERROR(in.require(dh.reserved == 0, ErrorCode::kCorrupt,
                                    r.field(offsetof(DagHeader, reserved)),
                                    "reserved DAGH field is {}, must be 0", dh.reserved));
  const std::uint32_t L = dh.levels;
  const std::uint64_t expected = sizeof(DagHeader) + 8 * std::uint64_t{(L - 1) + (L - 2)};
  VOXDAG_RETURN_IF_ERROR(in.require(dagh.size == expected, ErrorCode::kCorrupt, at(dagh.offset),
                                    "DAGH section is {} bytes, expected {} for {} levels",
                                    dagh.size, expected, L));
  r.level_nodes_at = dagh.offset + sizeof(DagHeader);
  r.level_starts_at = r.level_nodes_at + 8 * std::uint64_t{L - 1};
  return r;
}

// NODE, BRCK and BIGC: whole elements, as many as DAGH declares; BIGC empty for prefix DAGs.
Result<void> check_array_sections(const Input& in, const V1Sections& v1, const DagHeaderRead& d) {
  struct ArrayCheck {
    const VdagSection& s;
    std::uint64_t elem;
    std::uint64_t declared;
    const char* what;
    std::size_t field;
  };
  const DagHeader& dh = d.header;
  const ArrayCheck arrays[] = {
      {*v1.nodes, 4, dh.word_count, "u32 words", offsetof(DagHeader, word_count)},
      {*v1.bricks, 8, dh.brick_count, "u64 brick masks", offsetof(DagHeader, brick_count)},
      {*v1.big_counts, 8, dh.big_count_count, "u64 escaped counts",
       offsetof(DagHeader, big_count_count)},
  };
  for (const ArrayCheck& a : arrays) {
    VOXDAG_RETURN_IF_ERROR(in.require(a.s.size % a.elem == 0, ErrorCode::kCorrupt, at(a.s.offset),
                                      "{} section size {} is not a multiple of {} ({})",
                                      tag_text(a.s.tag_view()), a.s.size, a.elem, a.what));
    VOXDAG_RETURN_IF_ERROR(
        in.require(a.s.size / a.elem == a.declared, ErrorCode::kCorrupt, d.field(a.field),
                   "{} section holds {} {} but DAGH declares {}", tag_text(a.s.tag_view()),
                   a.s.size / a.elem, a.what, a.declared));
  }
  return in.require(d.index() != IndexVariant::kPrefix || dh.big_count_count == 0,
                    ErrorCode::kCorrupt, d.field(offsetof(DagHeader, big_count_count)),
                    "prefix-variant DAG has {} escaped counts; only the counts variant uses BIGC",
                    dh.big_count_count);
}

// Voxel and slot counts against the grid and each other.
Result<void> check_counts(const Input& in, const DagHeaderRead& d) {
  const DagHeader& dh = d.header;
  const std::uint64_t cells = std::uint64_t{1} << (3 * dh.levels);
  VOXDAG_RETURN_IF_ERROR(in.require(
      dh.voxel_count <= cells, ErrorCode::kCorrupt, d.field(offsetof(DagHeader, voxel_count)),
      "voxel count {} exceeds the {} cells of a {}-level grid", dh.voxel_count, cells, dh.levels));
  const std::int64_t slots_at = d.field(offsetof(DagHeader, slot_count));
  VOXDAG_RETURN_IF_ERROR(
      in.require(d.mips() || dh.slot_count == dh.voxel_count, ErrorCode::kCorrupt, slots_at,
                 "slot count {} does not add up: with leaf colors it must equal the voxel count {}",
                 dh.slot_count, dh.voxel_count));
  return in.require(
      !d.mips() || dh.slot_count >= dh.voxel_count, ErrorCode::kCorrupt, slots_at,
      "slot count {} does not add up: with mips it must be at least the voxel count {}",
      dh.slot_count, dh.voxel_count);
}

// DagParts with DAGH's scalars and its two level tables, checked: nodes per level within the
// level's cells, the brick level as many as BRCK's bricks, enough words for the inner nodes,
// level starts in order. The arrays are not loaded yet.
Result<DagParts> read_level_tables(const Input& in, const DagHeaderRead& d) {
  const DagHeader& dh = d.header;
  const std::uint32_t L = dh.levels;
  DagParts parts;
  parts.levels = L;
  parts.index = d.index();
  parts.mips = d.mips();
  parts.voxel_count = dh.voxel_count;
  parts.slot_count = dh.slot_count;
  parts.level_nodes.resize(L - 1);
  parts.level_starts.resize(L - 2);
  load_array_le<std::uint64_t>(in.base() + d.level_nodes_at, parts.level_nodes);
  load_array_le<std::uint64_t>(in.base() + d.level_starts_at, parts.level_starts);

  std::uint64_t inner_nodes = 0;
  for (std::uint32_t level = 0; level + 1 < L; ++level) {
    const std::uint64_t limit = std::uint64_t{1} << (3 * level);
    VOXDAG_RETURN_IF_ERROR(in.require(parts.level_nodes[level] <= limit, ErrorCode::kCorrupt,
                                      at(d.level_nodes_at, 8 * level),
                                      "level {} declares {} nodes, more than its {} cells", level,
                                      parts.level_nodes[level], limit));
    if (level + 2 < L) inner_nodes += parts.level_nodes[level];
  }
  VOXDAG_RETURN_IF_ERROR(
      in.require(parts.level_nodes[L - 2] == dh.brick_count, ErrorCode::kCorrupt,
                 at(d.level_nodes_at, 8 * std::uint64_t{L - 2}),
                 "node count does not add up: the brick level declares {} nodes but BRCK holds "
                 "{} bricks",
                 parts.level_nodes[L - 2], dh.brick_count));
  VOXDAG_RETURN_IF_ERROR(
      in.require(inner_nodes <= dh.word_count / node_layout::kMinNodeWords, ErrorCode::kCorrupt,
                 d.field(offsetof(DagHeader, word_count)),
                 "node count does not add up: {} inner nodes need at least {} words, NODE holds {}",
                 inner_nodes, node_layout::kMinNodeWords * inner_nodes, dh.word_count));
  for (std::uint32_t level = 0; level + 2 < L; ++level) {
    const std::uint64_t s = parts.level_starts[level];
    const std::uint64_t prev = level == 0 ? 0 : parts.level_starts[level - 1];
    VOXDAG_RETURN_IF_ERROR(in.require(
        !((level == 0 && s != 0) || s < prev || s > dh.word_count), ErrorCode::kCorrupt,
        at(d.level_starts_at, 8 * level),
        "level {} starts at word {}, not in order within the {} words", level, s, dh.word_count));
  }
  return parts;
}

// META: a JSON object (its text, in the input).
Result<std::string_view> read_meta(const Input& in, const VdagSection& meta) {
  const std::string_view text(reinterpret_cast<const char*>(in.base() + meta.offset),
                              static_cast<std::size_t>(meta.size));
  VOXDAG_RETURN_IF_ERROR(in.require(is_json_object(text), ErrorCode::kCorrupt, at(meta.offset),
                                    "META section is not a UTF-8 JSON object"));
  return text;
}

// COLR's header and codec name, and where its payload lies in the input.
struct ColorSection {
  ColorHeader header;
  std::string codec;
  std::span<const std::uint8_t> payload;
};

// COLR: fixed part, codec name (length, printable, zero padding), payload size.
Result<ColorSection> read_color_section(const Input& in, const VdagSection& colr) {
  auto field = [&](std::uint64_t f) { return at(colr.offset, f); };
  VOXDAG_RETURN_IF_ERROR(in.require(colr.size >= sizeof(ColorHeader), ErrorCode::kCorrupt,
                                    at(colr.offset),
                                    "COLR section is {} bytes, shorter than its {}-byte fixed part",
                                    colr.size, sizeof(ColorHeader)));
  ColorSection c;
  c.header = decode_color_header(in.base() + colr.offset);
  const ColorHeader& ch = c.header;
  VOXDAG_RETURN_IF_ERROR(
      in.require(ch.codec_name_size != 0 && ch.codec_name_size <= kMaxCodecName,
                 ErrorCode::kCorrupt, field(offsetof(ColorHeader, codec_name_size)),
                 "codec name length {} outside 1..{}", ch.codec_name_size, kMaxCodecName));
  VOXDAG_RETURN_IF_ERROR(in.require(ch.reserved == 0, ErrorCode::kCorrupt,
                                    field(offsetof(ColorHeader, reserved)),
                                    "reserved COLR field is {}, must be 0", ch.reserved));
  const std::uint64_t name_padded = align8(ch.codec_name_size);
  const std::uint64_t payload_off = sizeof(ColorHeader) + name_padded;
  VOXDAG_RETURN_IF_ERROR(
      in.require(payload_off <= colr.size && ch.payload_size == colr.size - payload_off,
                 ErrorCode::kCorrupt, field(offsetof(ColorHeader, payload_size)),
                 "COLR payload size {} does not match the section size {} (codec name of {} bytes)",
                 ch.payload_size, colr.size, ch.codec_name_size));
  const std::uint8_t* np = in.base() + colr.offset + sizeof(ColorHeader);
  c.codec.assign(reinterpret_cast<const char*>(np), ch.codec_name_size);
  VOXDAG_RETURN_IF_ERROR(in.require(valid_codec_name(c.codec), ErrorCode::kCorrupt,
                                    field(sizeof(ColorHeader)),
                                    "codec name is not printable ASCII"));
  for (std::uint64_t i = ch.codec_name_size; i < name_padded; ++i)
    VOXDAG_RETURN_IF_ERROR(in.require(np[i] == 0, ErrorCode::kCorrupt,
                                      field(sizeof(ColorHeader) + i),
                                      "codec name padding is not zero"));
  c.payload = in.bytes.subspan(colr.offset + payload_off, ch.payload_size);
  return c;
}

// The DAG of the file and, for a DAG variant file, the variant it was expanded from.
struct LoadedDag {
  Dag dag;
  std::shared_ptr<const PackedDag> variant;
};

// Array section `s` of `n` elements: borrowed from the copy of an opened file's DAG sections
// (in.held) or from the input when `owner` keeps the input's bytes alive, on a little-endian
// machine (the file's byte order; sections are 8-byte aligned, and so are a page-aligned
// mapping, a huge-page copy starting at NODE, and a new[]-aligned buffer), else copied.
template <class T>
DagArray<T> array_section(const Input& in, const VdagSection& s, std::uint64_t n,
                          const std::shared_ptr<const void>& owner) {
  const std::uint8_t* bytes = in.section(s).data();
  if constexpr (std::endian::native == std::endian::little) {
    const std::shared_ptr<const void>& keep = in.in_held(s) ? in.held_owner : owner;
    if (keep) {
      const auto* p = reinterpret_cast<const T*>(bytes);
      return DagArray<T>::borrow({p, static_cast<std::size_t>(n)}, keep);
    }
  }
  return load_vector_le<T>(bytes, n);
}

// NODE, BRCK and BIGC into `parts` (their sizes were checked against the input; borrowed when
// `owner` keeps the input alive, see array_section) and Dag::from_parts, whose errors name the
// file and, when they name no word, NODE's start; a variant file's DVAR read and expanded
// instead (vdag_variant.hpp).
Result<LoadedDag> load_dag(const Input& in, const V1Sections& v1, const DagHeaderRead& dagh,
                           DagParts parts, const std::shared_ptr<const void>& owner) {
  const DagHeader& dh = dagh.header;
  std::shared_ptr<const PackedDag> variant;
  Result<Dag> dag = Dag();
  if (v1.variant) {
    auto v = read_variant_section(in.bytes, v1.variant->offset, v1.variant->size, dh, dagh.offset,
                                  in.name);
    VOXDAG_RETURN_IF_ERROR(v);
    variant = std::move(v->variant);
    dag = std::move(v->dag);
  } else {
    parts.words = array_section<std::uint32_t>(in, *v1.nodes, dh.word_count, owner);
    parts.bricks = array_section<std::uint64_t>(in, *v1.bricks, dh.brick_count, owner);
    parts.big_counts = array_section<std::uint64_t>(in, *v1.big_counts, dh.big_count_count, owner);
    dag = Dag::from_parts(std::move(parts));
  }
  if (!dag) {
    Error e = dag.error();  // "dag: ..." naming the word offset; the byte offset is NODE's start
    e.file = in.name;
    if (e.offset < 0) e.offset = at(v1.nodes->offset);
    return tl::unexpected(std::move(e));
  }
  return LoadedDag{std::move(*dag), std::move(variant)};
}

// A parsed file whose payload is still in the input bytes.
struct Parsed {
  VdagContents contents;  // without the payload
  std::span<const std::uint8_t> payload;
  VdagSection colors;  // the COLR section's table entry
};

// parse_vdag without copying the payload; COLR's checksum checked only when `check_colors`; with
// `file` (whose bytes `bytes` are), the DAG's arrays are a copy held apart (hold_dag_sections),
// else borrowed from `bytes` when `owner` (non-null) keeps them alive, else copied.
// The steps in docs/format.md's order: layout, section order, DAGH, arrays, counts, level
// tables, META, COLR, the DAG itself, the color count.
Result<Parsed> parse(std::span<const std::uint8_t> bytes, std::string_view name, bool check_colors,
                     const std::shared_ptr<const void>& owner, const FileBytes* file = nullptr) {
  Input in{.bytes = bytes, .name = std::string(name)};
  VOXDAG_ASSIGN_OR_RETURN(const VdagLayout layout, read_layout(in, check_colors, file));
  VOXDAG_ASSIGN_OR_RETURN(const V1Sections v1, find_v1_sections(in, layout));
  VOXDAG_ASSIGN_OR_RETURN(const DagHeaderRead dagh, read_dag_header(in, *v1.dag_header));
  VOXDAG_RETURN_IF_ERROR(check_array_sections(in, v1, dagh));
  VOXDAG_RETURN_IF_ERROR(check_counts(in, dagh));
  VOXDAG_ASSIGN_OR_RETURN(DagParts parts, read_level_tables(in, dagh));
  VOXDAG_ASSIGN_OR_RETURN(const std::string_view meta, read_meta(in, *v1.meta));
  VOXDAG_ASSIGN_OR_RETURN(ColorSection colors, read_color_section(in, *v1.colors));
  VOXDAG_ASSIGN_OR_RETURN(LoadedDag loaded, load_dag(in, v1, dagh, std::move(parts), owner));
  const Dag& dag = loaded.dag;
  VOXDAG_RETURN_IF_ERROR(in.require(colors.header.color_count == dag.slot_count(),
                                    ErrorCode::kCorrupt,
                                    at(v1.colors->offset, offsetof(ColorHeader, color_count)),
                                    "color count {} does not match the DAG's {} color slots",
                                    colors.header.color_count, dag.slot_count()));
  Parsed out;
  out.contents.dag = std::move(loaded.dag);
  out.contents.variant = std::move(loaded.variant);
  out.contents.codec = std::move(colors.codec);
  out.contents.color_count = colors.header.color_count;
  out.contents.metadata_json.assign(meta);
  out.payload = colors.payload;
  out.colors = *v1.colors;
  return out;
}

// The color payload of an opened file, borrowed from the file's bytes (a mapping or a read).
class FilePayload final : public ByteSource {
 public:
  FilePayload(std::shared_ptr<const FileBytes> file, std::span<const std::uint8_t> payload,
              VdagSection colors, std::string name, bool verified)
      : file_(std::move(file)),
        payload_(payload),
        colors_(colors),
        name_(std::move(name)),
        verified_(verified) {}
  std::uint64_t size() const override { return payload_.size(); }
  Result<void> read(const ByteSink& sink) const override {
    constexpr std::size_t kPiece = 4 << 20;
    for (std::size_t at = 0; at < payload_.size(); at += kPiece) {
      auto r = sink(payload_.subspan(at, std::min(kPiece, payload_.size() - at)));
      if (!r) return r;
    }
    return {};
  }
  std::optional<std::span<const std::uint8_t>> contiguous() const override { return payload_; }
  Result<void> verify() const {
    if (verified_) return {};
    const std::uint64_t sum = vdag_checksum(file_->bytes().subspan(colors_.offset, colors_.size));
    if (sum != colors_.checksum)
      return fail(ErrorCode::kChecksum,
                  fmt::format("section 'COLR' checksum mismatch: stored {:016x}, computed {:016x}",
                              colors_.checksum, sum),
                  name_, at(colors_.offset));
    return {};
  }

 private:
  std::shared_ptr<const FileBytes> file_;
  std::span<const std::uint8_t> payload_;
  VdagSection colors_;
  std::string name_;
  bool verified_;
};

}  // namespace

Result<VdagContents> parse_vdag(std::span<const std::uint8_t> bytes, std::string_view name) {
  VOXDAG_ASSIGN_OR_RETURN(Parsed p, parse(bytes, name, true, nullptr));
  p.contents.color_payload.assign(p.payload.begin(), p.payload.end());
  return std::move(p.contents);
}

Result<VdagContents> read_vdag(const std::filesystem::path& path) {
  VOXDAG_ASSIGN_OR_RETURN(const auto bytes, read_file_bytes(path));
  return parse_vdag(bytes, path.string());
}

Result<VdagContents> open_vdag(const std::filesystem::path& path,
                               const VdagOpenSettings& settings) {
  VOXDAG_ASSIGN_OR_RETURN(auto file, FileBytes::open(path, settings.map));
  // The DAG's arrays borrow the mapping (or the read buffer), which they keep alive.
  VOXDAG_ASSIGN_OR_RETURN(
      Parsed p, parse(file->bytes(), path.string(), settings.verify_colors, file, file.get()));
  p.contents.payload_source = std::make_shared<const FilePayload>(
      file, p.payload, p.colors, path.string(), settings.verify_colors);
  return std::move(p.contents);
}

Result<std::uint64_t> vdag_open_memory(const std::filesystem::path& path) {
  VOXDAG_ASSIGN_OR_RETURN(auto file, FileBytes::open(path));
  const Input in{.bytes = file->bytes(), .name = path.string()};
  VOXDAG_ASSIGN_OR_RETURN(const FileHeader h, read_header(in));
  VdagLayout layout;
  VOXDAG_ASSIGN_OR_RETURN(layout.sections, read_section_table(in, h));
  VOXDAG_ASSIGN_OR_RETURN(const V1Sections v1, find_v1_sections(in, layout));
  VOXDAG_ASSIGN_OR_RETURN(const DagHeaderRead dagh, read_dag_header(in, *v1.dag_header));
  VOXDAG_ASSIGN_OR_RETURN(const ColorSection colors, read_color_section(in, *v1.colors));
  VOXDAG_RETURN_IF_ERROR(check_array_sections(in, v1, dagh));
  VOXDAG_RETURN_IF_ERROR(check_counts(in, dagh));
  // Bounded now: level_nodes[d] <= 8^d, the level starts and arrays within the file.
  VOXDAG_ASSIGN_OR_RETURN(const DagParts p, read_level_tables(in, dagh));
  // A block as HugePageAllocator allocates it: from 256 KiB on, whole 2 MiB pages.
  auto block = [](std::uint64_t n) {
    constexpr std::uint64_t kHuge = std::uint64_t{2} << 20;
    return n < kHuge / 8 ? n : (n + kHuge - 1) / kHuge * kHuge;
  };
  std::uint64_t bytes = 0;
  if (v1.variant) {
    bytes = 3 * v1.variant->size;
  } else {
    const DagHeader& dh = dagh.header;
    bytes = block(v1.nodes->size + v1.bricks->size + v1.big_counts->size);  // the held copy
    // dag_validate.cpp: brick counts, per inner level its node starts (16 bytes per 64 words),
    // and two per-node arrays of 8 bytes (levels with at most 10 below) or 16 (the others).
    bytes += block(2 * dh.brick_count);
    const std::uint32_t L = dh.levels;
    std::uint64_t narrow_nodes = 0, wide_nodes = 0;
    for (std::uint32_t d = 0; d + 2 < L; ++d) {
      const std::uint64_t end = d + 3 == L ? dh.word_count : p.level_starts[d + 1];
      bytes += block(16 * ((end - p.level_starts[d] + 63) / 64));
      std::uint64_t& n = L - d <= 10 ? narrow_nodes : wide_nodes;
      n = std::max(n, p.level_nodes[d]);
    }
    bytes += 2 * block(8 * narrow_nodes) + 2 * block(16 * wide_nodes);
  }
  auto codec = find_codec(colors.codec);
  if (!codec || (*codec)->capabilities().decodes_at_open) {
    // color_count: at most slot_count (checked against the DAG at open), which a valid DAG
    // bounds by 8^L * 8/7; saturated here, where nothing has checked it yet.
    return bytes + 3 * std::min<std::uint64_t>(colors.header.color_count, std::uint64_t{1} << 61);
  }
  // A decoder that reads the payload in place: its tables, what memory_bytes() counts beyond the
  // borrowed payload (raw none; vbr its buckets). Opening one reads only its headers.
  auto decoder = (*codec)->open(colors.payload, colors.header.color_count);
  if (decoder) {
    const std::uint64_t held = (*decoder)->memory_bytes();
    bytes += held - std::min<std::uint64_t>(held, colors.payload.size());
  }  // else the open fails the same way and the command reports it
  return bytes;
}

Result<void> verify_vdag_colors(const VdagContents& contents) {
  const auto* file = dynamic_cast<const FilePayload*>(contents.payload_source.get());
  return file ? file->verify() : Result<void>{};
}

}  // namespace voxdag
