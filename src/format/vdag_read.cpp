// .vdag v1 reader: container checks (header, table, checksums) and section parsing.
//
// Order of checks (docs/format.md, "Validation"): magic, header size, version, file size, table
// bounds, table checksum, header flags, table entries (bounds, alignment, overlap, padding),
// section checksums, section tags, then the sections' contents, Dag::from_parts, color count.
// Nothing is allocated before the sizes it depends on have been checked against the input.
#include <fmt/format.h>
#define XXH_STATIC_LINKING_ONLY  // XXH3_state_t on the stack
#include <xxhash.h>

#include <algorithm>
#include <cstring>
#include <nlohmann/json.hpp>

#include "format/vdag_layout.hpp"
#include "format/vdag_variant.hpp"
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

// read_vdag_layout; the COLR section's checksum is checked only when `check_colors`.
Result<VdagLayout> read_layout(std::span<const std::uint8_t> bytes, std::string_view name_sv,
                               bool check_colors) {
  const std::string name(name_sv);
  const std::uint64_t n = bytes.size();
  const std::uint8_t* base = bytes.data();

  const std::size_t magic_len = static_cast<std::size_t>(std::min<std::uint64_t>(n, 8));
  if (n == 0) return fail(ErrorCode::kTruncated, "file is empty", name, 0);
  if (std::memcmp(base, kMagic, magic_len) != 0) {
    if (magic_len >= 4 && std::memcmp(base, kMagic, 4) == 0)
      return fail(ErrorCode::kBadMagic,
                  "bad magic: bytes 4..7 should be 0d 0a 1a 0a (line endings converted by a "
                  "text-mode transfer?)",
                  name, 4);
    return fail(ErrorCode::kBadMagic, "bad magic: not a .vdag file", name, 0);
  }
  if (n < sizeof(FileHeader))
    return fail(ErrorCode::kTruncated,
                fmt::format("truncated header: file is {} bytes, the header needs {}", n,
                            sizeof(FileHeader)),
                name, at(n));

  const FileHeader h = decode_file_header(base);
  if (h.version == 0)
    return fail(ErrorCode::kCorrupt, "format version 0 is invalid", name,
                offsetof(FileHeader, version));
  if (h.version > kVersion)
    return fail(ErrorCode::kUnsupported,
                fmt::format("format version {} is newer than this reader (version {})", h.version,
                            kVersion),
                name, offsetof(FileHeader, version));
  if (h.file_size > n)
    return fail(
        ErrorCode::kTruncated,
        fmt::format("file is truncated: {} bytes, but its header declares {}", n, h.file_size),
        name, at(n));
  if (h.file_size < n)
    return fail(ErrorCode::kCorrupt,
                fmt::format("{} bytes follow the declared end of the file at byte {}",
                            n - h.file_size, h.file_size),
                name, at(h.file_size));
  if (h.section_count > kMaxSections)
    return fail(
        ErrorCode::kTooLarge,
        fmt::format("section count {} exceeds the limit of {}", h.section_count, kMaxSections),
        name, offsetof(FileHeader, section_count));
  const std::uint64_t table_end =
      sizeof(FileHeader) + std::uint64_t{h.section_count} * sizeof(SectionEntry);
  if (table_end > n)
    return fail(ErrorCode::kTruncated,
                fmt::format("section table of {} entries ends at byte {}, past the end of the "
                            "{}-byte file",
                            h.section_count, table_end, n),
                name, at(n));
  const std::uint64_t table_sum = table_checksum(base, h.section_count);
  if (table_sum != h.table_checksum)
    return fail(ErrorCode::kChecksum,
                fmt::format("header/section table checksum mismatch: stored {:016x}, computed "
                            "{:016x}",
                            h.table_checksum, table_sum),
                name, offsetof(FileHeader, table_checksum));
  if (h.flags != 0)
    return fail(ErrorCode::kUnsupported, fmt::format("unknown header flags 0x{:x}", h.flags), name,
                offsetof(FileHeader, flags));
  if (h.reserved != 0)
    return fail(ErrorCode::kCorrupt,
                fmt::format("reserved header field is {}, must be 0", h.reserved), name,
                offsetof(FileHeader, reserved));
  if (h.file_size % 8 != 0)
    return fail(ErrorCode::kCorrupt,
                fmt::format("file size {} is not a multiple of 8", h.file_size), name,
                offsetof(FileHeader, file_size));

  VdagLayout layout;
  layout.version = h.version;
  layout.file_size = h.file_size;
  layout.sections.reserve(h.section_count);

  auto check_zero = [&](std::uint64_t from, std::uint64_t to) -> Result<void> {
    for (std::uint64_t i = from; i < to; ++i)
      if (base[i] != 0)
        return fail(ErrorCode::kCorrupt,
                    fmt::format("padding byte is 0x{:02x}, must be 0", base[i]), name, at(i));
    return {};
  };

  std::uint64_t prev_end = table_end;
  std::string prev_what = "the section table";
  for (std::uint32_t i = 0; i < h.section_count; ++i) {
    const SectionEntry e = decode_section_entry(base + entry_field(i, 0));
    VdagSection s;
    std::memcpy(s.tag.data(), e.tag, 4);
    s.flags = e.flags;
    s.offset = e.offset;
    s.size = e.size;
    s.checksum = e.checksum;
    const std::string tag = tag_text(s.tag_view());
    if (e.flags & ~kSectionOptional)
      return fail(ErrorCode::kUnsupported,
                  fmt::format("section '{}' has unknown flags 0x{:x}", tag, e.flags), name,
                  entry_field(i, offsetof(SectionEntry, flags)));
    if (e.offset > n)
      return fail(
          ErrorCode::kCorrupt,
          fmt::format("section '{}' offset {} is outside the {}-byte file", tag, e.offset, n), name,
          entry_field(i, offsetof(SectionEntry, offset)));
    if (e.size > n - e.offset)
      return fail(ErrorCode::kTooLarge,
                  fmt::format("section '{}' at byte {} declares {} bytes, past the end of the "
                              "{}-byte file",
                              tag, e.offset, e.size, n),
                  name, entry_field(i, offsetof(SectionEntry, size)));
    if (e.offset % 8 != 0)
      return fail(ErrorCode::kCorrupt,
                  fmt::format("section '{}' offset {} is not 8-byte aligned", tag, e.offset), name,
                  entry_field(i, offsetof(SectionEntry, offset)));
    if (e.offset < prev_end)
      return fail(ErrorCode::kCorrupt,
                  fmt::format("section '{}' at byte {} overlaps {}, which ends at byte {}", tag,
                              e.offset, prev_what, prev_end),
                  name, entry_field(i, offsetof(SectionEntry, offset)));
    if (e.offset != align8(prev_end))
      return fail(ErrorCode::kCorrupt,
                  fmt::format("section '{}' at byte {} leaves a gap after {} (expected byte {})",
                              tag, e.offset, prev_what, align8(prev_end)),
                  name, entry_field(i, offsetof(SectionEntry, offset)));
    if (auto z = check_zero(prev_end, e.offset); !z) return tl::unexpected(z.error());
    prev_end = e.offset + e.size;
    prev_what = fmt::format("section '{}'", tag);
    layout.sections.push_back(s);
  }
  if (align8(prev_end) != n)
    return fail(ErrorCode::kCorrupt,
                fmt::format("{} unused bytes follow {} (the file should end at byte {})",
                            n - align8(prev_end), prev_what, align8(prev_end)),
                name, at(align8(prev_end)));
  if (auto z = check_zero(prev_end, n); !z) return tl::unexpected(z.error());

  for (const VdagSection& s : layout.sections) {
    if (!check_colors && s.tag_view() == kTagColors) continue;
    const std::uint64_t sum = vdag_checksum(bytes.subspan(s.offset, s.size));
    if (sum != s.checksum)
      return fail(ErrorCode::kChecksum,
                  fmt::format("section '{}' checksum mismatch: stored {:016x}, computed {:016x}",
                              tag_text(s.tag_view()), s.checksum, sum),
                  name, at(s.offset));
  }
  return layout;
}

}  // namespace

Result<VdagLayout> read_vdag_layout(std::span<const std::uint8_t> bytes, std::string_view name) {
  return read_layout(bytes, name, true);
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

// A parsed file whose payload is still in the input bytes.
struct Parsed {
  VdagContents contents;  // without the payload
  std::span<const std::uint8_t> payload;
  VdagSection colors;  // the COLR section's table entry
};

// parse_vdag without copying the payload; COLR's checksum checked only when `check_colors`.
Result<Parsed> parse(std::span<const std::uint8_t> bytes, std::string_view name_sv,
                     bool check_colors) {
  const std::string name(name_sv);
  auto layout_or = read_layout(bytes, name, check_colors);
  if (!layout_or) return tl::unexpected(layout_or.error());
  const VdagLayout& layout = *layout_or;
  const std::uint8_t* base = bytes.data();

  // Tags: each v1 section once, in order; unknown optional sections skipped.
  const VdagSection* found[kV1SectionCount] = {};
  std::size_t next = 0;               // index into kV1Tags of the next section expected
  const VdagSection* dvar = nullptr;  // a DAG variant file's DVAR (vdag_variant.hpp)
  for (std::size_t i = 0; i < layout.sections.size(); ++i) {
    const VdagSection& s = layout.sections[i];
    if (s.tag_view() == kTagVariant) {
      if (s.flags != 0 || dvar || next != kV1SectionCount - 1)
        return fail(ErrorCode::kCorrupt,
                    "section 'DVAR' must be required, single, and between 'BIGC' and 'COLR'", name,
                    entry_field(i, 0));
      dvar = &s;
      continue;
    }
    const auto it = std::find(std::begin(kV1Tags), std::end(kV1Tags), s.tag_view());
    if (it == std::end(kV1Tags)) {
      if (s.flags & kSectionOptional) continue;
      return fail(ErrorCode::kUnsupported,
                  fmt::format("unknown required section '{}'", tag_text(s.tag_view())), name,
                  entry_field(i, 0));
    }
    const std::size_t k = static_cast<std::size_t>(it - std::begin(kV1Tags));
    if (s.flags != 0)  // v1 sections are required; one file, one encoding
      return fail(ErrorCode::kCorrupt,
                  fmt::format("section '{}' is marked optional, but v1 requires it", kV1Tags[k]),
                  name, entry_field(i, offsetof(SectionEntry, flags)));
    if (found[k])
      return fail(ErrorCode::kCorrupt, fmt::format("duplicate section '{}'", kV1Tags[k]), name,
                  entry_field(i, 0));
    if (k < next)
      return fail(ErrorCode::kCorrupt,
                  fmt::format("section '{}' is out of order: it must come before '{}'", kV1Tags[k],
                              kV1Tags[next - 1]),
                  name, entry_field(i, 0));
    found[k] = &s;
    next = k + 1;
  }
  for (std::size_t k = 0; k < kV1SectionCount; ++k)
    if (!found[k])
      return fail(ErrorCode::kCorrupt, fmt::format("required section '{}' is missing", kV1Tags[k]),
                  name, offsetof(FileHeader, section_count));
  const VdagSection& meta = *found[0];
  const VdagSection& dagh = *found[1];
  const VdagSection& node = *found[2];
  const VdagSection& brck = *found[3];
  const VdagSection& bigc = *found[4];
  const VdagSection& colr = *found[5];

  // DAGH
  if (dagh.size < sizeof(DagHeader))
    return fail(ErrorCode::kCorrupt,
                fmt::format("DAGH section is {} bytes, shorter than its {}-byte fixed part",
                            dagh.size, sizeof(DagHeader)),
                name, at(dagh.offset));
  const std::uint8_t* dp = base + dagh.offset;
  const DagHeader dh = decode_dag_header(dp);
  if (dh.levels < kMinLevels || dh.levels > kMaxLevels)
    return fail(ErrorCode::kCorrupt,
                fmt::format("DAG levels {} outside {}..{}", dh.levels, kMinLevels, kMaxLevels),
                name, at(dagh.offset, offsetof(DagHeader, levels)));
  if (dh.index_variant > static_cast<std::uint32_t>(IndexVariant::kPrefix))
    return fail(ErrorCode::kUnsupported, fmt::format("unknown index variant {}", dh.index_variant),
                name, at(dagh.offset, offsetof(DagHeader, index_variant)));
  if (dh.flags & ~kDagFlagMips)
    return fail(ErrorCode::kUnsupported, fmt::format("unknown DAG flags 0x{:x}", dh.flags), name,
                at(dagh.offset, offsetof(DagHeader, flags)));
  if (dh.reserved != 0)
    return fail(ErrorCode::kCorrupt,
                fmt::format("reserved DAGH field is {}, must be 0", dh.reserved), name,
                at(dagh.offset, offsetof(DagHeader, reserved)));
  const std::uint32_t L = dh.levels;
  const std::uint64_t dagh_expected = sizeof(DagHeader) + 8 * std::uint64_t{(L - 1) + (L - 2)};
  if (dagh.size != dagh_expected)
    return fail(ErrorCode::kCorrupt,
                fmt::format("DAGH section is {} bytes, expected {} for {} levels", dagh.size,
                            dagh_expected, L),
                name, at(dagh.offset));
  const bool mips = (dh.flags & kDagFlagMips) != 0;
  const auto index = static_cast<IndexVariant>(dh.index_variant);
  const std::uint64_t nodes_off = dagh.offset + sizeof(DagHeader);
  const std::uint64_t starts_off = nodes_off + 8 * std::uint64_t{L - 1};

  // Array sections: element multiples and agreement with DAGH.
  struct ArrayCheck {
    const VdagSection& s;
    std::uint64_t elem;
    std::uint64_t declared;
    const char* what;
    std::size_t field;
  };
  const ArrayCheck arrays[] = {
      {node, 4, dh.word_count, "u32 words", offsetof(DagHeader, word_count)},
      {brck, 8, dh.brick_count, "u64 brick masks", offsetof(DagHeader, brick_count)},
      {bigc, 8, dh.big_count_count, "u64 escaped counts", offsetof(DagHeader, big_count_count)},
  };
  for (const ArrayCheck& a : arrays) {
    if (a.s.size % a.elem != 0)
      return fail(ErrorCode::kCorrupt,
                  fmt::format("{} section size {} is not a multiple of {} ({})",
                              tag_text(a.s.tag_view()), a.s.size, a.elem, a.what),
                  name, at(a.s.offset));
    if (a.s.size / a.elem != a.declared)
      return fail(ErrorCode::kCorrupt,
                  fmt::format("{} section holds {} {} but DAGH declares {}",
                              tag_text(a.s.tag_view()), a.s.size / a.elem, a.what, a.declared),
                  name, at(dagh.offset, a.field));
  }
  if (index == IndexVariant::kPrefix && dh.big_count_count != 0)
    return fail(ErrorCode::kCorrupt,
                fmt::format("prefix-variant DAG has {} escaped counts; only the counts variant "
                            "uses BIGC",
                            dh.big_count_count),
                name, at(dagh.offset, offsetof(DagHeader, big_count_count)));

  // Counts that must add up.
  const std::uint64_t cells = std::uint64_t{1} << (3 * L);
  if (dh.voxel_count > cells)
    return fail(ErrorCode::kCorrupt,
                fmt::format("voxel count {} exceeds the {} cells of a {}-level grid",
                            dh.voxel_count, cells, L),
                name, at(dagh.offset, offsetof(DagHeader, voxel_count)));
  if (!mips && dh.slot_count != dh.voxel_count)
    return fail(ErrorCode::kCorrupt,
                fmt::format("slot count {} does not add up: with leaf colors it must equal the "
                            "voxel count {}",
                            dh.slot_count, dh.voxel_count),
                name, at(dagh.offset, offsetof(DagHeader, slot_count)));
  if (mips && dh.slot_count < dh.voxel_count)
    return fail(ErrorCode::kCorrupt,
                fmt::format("slot count {} does not add up: with mips it must be at least the "
                            "voxel count {}",
                            dh.slot_count, dh.voxel_count),
                name, at(dagh.offset, offsetof(DagHeader, slot_count)));

  DagParts parts;
  parts.levels = L;
  parts.index = index;
  parts.mips = mips;
  parts.voxel_count = dh.voxel_count;
  parts.slot_count = dh.slot_count;
  parts.level_nodes.resize(L - 1);
  parts.level_starts.resize(L - 2);
  load_array_le<std::uint64_t>(base + nodes_off, parts.level_nodes);
  load_array_le<std::uint64_t>(base + starts_off, parts.level_starts);

  std::uint64_t inner_nodes = 0;
  for (std::uint32_t d = 0; d + 1 < L; ++d) {
    const std::uint64_t limit = std::uint64_t{1} << (3 * d);
    if (parts.level_nodes[d] > limit)
      return fail(ErrorCode::kCorrupt,
                  fmt::format("level {} declares {} nodes, more than its {} cells", d,
                              parts.level_nodes[d], limit),
                  name, at(nodes_off, 8 * d));
    if (d + 2 < L) inner_nodes += parts.level_nodes[d];
  }
  if (parts.level_nodes[L - 2] != dh.brick_count)
    return fail(ErrorCode::kCorrupt,
                fmt::format("node count does not add up: the brick level declares {} nodes but "
                            "BRCK holds {} bricks",
                            parts.level_nodes[L - 2], dh.brick_count),
                name, at(nodes_off, 8 * std::uint64_t{L - 2}));
  if (inner_nodes > dh.word_count / node_layout::kMinNodeWords)
    return fail(ErrorCode::kCorrupt,
                fmt::format("node count does not add up: {} inner nodes need at least {} words, "
                            "NODE holds {}",
                            inner_nodes, node_layout::kMinNodeWords * inner_nodes, dh.word_count),
                name, at(dagh.offset, offsetof(DagHeader, word_count)));
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    const std::uint64_t s = parts.level_starts[d];
    const std::uint64_t prev = d == 0 ? 0 : parts.level_starts[d - 1];
    if ((d == 0 && s != 0) || s < prev || s > dh.word_count)
      return fail(ErrorCode::kCorrupt,
                  fmt::format("level {} starts at word {}, not in order within the {} words", d, s,
                              dh.word_count),
                  name, at(starts_off, 8 * d));
  }

  // META
  const std::string_view meta_text(reinterpret_cast<const char*>(base + meta.offset),
                                   static_cast<std::size_t>(meta.size));
  if (!is_json_object(meta_text))
    return fail(ErrorCode::kCorrupt, "META section is not a UTF-8 JSON object", name,
                at(meta.offset));

  // COLR
  if (colr.size < sizeof(ColorHeader))
    return fail(ErrorCode::kCorrupt,
                fmt::format("COLR section is {} bytes, shorter than its {}-byte fixed part",
                            colr.size, sizeof(ColorHeader)),
                name, at(colr.offset));
  const ColorHeader ch = decode_color_header(base + colr.offset);
  if (ch.codec_name_size == 0 || ch.codec_name_size > kMaxCodecName)
    return fail(
        ErrorCode::kCorrupt,
        fmt::format("codec name length {} outside 1..{}", ch.codec_name_size, kMaxCodecName), name,
        at(colr.offset, offsetof(ColorHeader, codec_name_size)));
  if (ch.reserved != 0)
    return fail(ErrorCode::kCorrupt,
                fmt::format("reserved COLR field is {}, must be 0", ch.reserved), name,
                at(colr.offset, offsetof(ColorHeader, reserved)));
  const std::uint64_t name_padded = align8(ch.codec_name_size);
  const std::uint64_t payload_off = sizeof(ColorHeader) + name_padded;
  if (payload_off > colr.size || ch.payload_size != colr.size - payload_off)
    return fail(ErrorCode::kCorrupt,
                fmt::format("COLR payload size {} does not match the section size {} (codec name "
                            "of {} bytes)",
                            ch.payload_size, colr.size, ch.codec_name_size),
                name, at(colr.offset, offsetof(ColorHeader, payload_size)));
  const std::uint8_t* np = base + colr.offset + sizeof(ColorHeader);
  const std::string codec(reinterpret_cast<const char*>(np), ch.codec_name_size);
  if (!valid_codec_name(codec))
    return fail(ErrorCode::kCorrupt, "codec name is not printable ASCII", name,
                at(colr.offset, sizeof(ColorHeader)));
  for (std::uint64_t i = ch.codec_name_size; i < name_padded; ++i)
    if (np[i] != 0)
      return fail(ErrorCode::kCorrupt, "codec name padding is not zero", name,
                  at(colr.offset, sizeof(ColorHeader) + i));

  // Arrays (sizes were checked against the input above).
  parts.words = load_vector_le<std::uint32_t>(base + node.offset, dh.word_count);
  parts.bricks = load_vector_le<std::uint64_t>(base + brck.offset, dh.brick_count);
  parts.big_counts = load_vector_le<std::uint64_t>(base + bigc.offset, dh.big_count_count);

  std::shared_ptr<const PackedDag> variant;
  Result<Dag> dag = Dag();
  if (dvar) {  // a DAG variant file: the nodes are in DVAR (vdag_variant.hpp)
    auto v = read_variant_section(bytes, dvar->offset, dvar->size, dh, dagh.offset, name);
    if (!v) return tl::unexpected(v.error());
    variant = std::move(v->variant);
    dag = std::move(v->dag);
  } else {
    dag = Dag::from_parts(std::move(parts));
  }
  if (!dag) {
    Error e = dag.error();  // "dag: ..." naming the word offset; the byte offset is NODE's start
    e.file = name;
    if (e.offset < 0) e.offset = at(node.offset);
    return tl::unexpected(std::move(e));
  }
  if (ch.color_count != dag->slot_count())
    return fail(ErrorCode::kCorrupt,
                fmt::format("color count {} does not match the DAG's {} color slots",
                            ch.color_count, dag->slot_count()),
                name, at(colr.offset, offsetof(ColorHeader, color_count)));

  Parsed out;
  out.contents.dag = std::move(*dag);
  out.contents.variant = std::move(variant);
  out.contents.codec = codec;
  out.contents.color_count = ch.color_count;
  out.contents.metadata_json.assign(meta_text);
  out.payload = bytes.subspan(colr.offset + payload_off, ch.payload_size);
  out.colors = colr;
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
  auto p = parse(bytes, name, true);
  if (!p) return tl::unexpected(p.error());
  p->contents.color_payload.assign(p->payload.begin(), p->payload.end());
  return std::move(p->contents);
}

Result<VdagContents> read_vdag(const std::filesystem::path& path) {
  auto bytes = read_file_bytes(path);
  if (!bytes) return tl::unexpected(bytes.error());
  return parse_vdag(*bytes, path.string());
}

Result<VdagContents> open_vdag(const std::filesystem::path& path,
                               const VdagOpenSettings& settings) {
  auto file = FileBytes::open(path, settings.map);
  if (!file) return tl::unexpected(file.error());
  const std::span<const std::uint8_t> bytes = (*file)->bytes();
  auto p = parse(bytes, path.string(), settings.verify_colors);
  if (!p) return tl::unexpected(p.error());
  // The DAG and META were copied out: their pages need not stay resident.
  (*file)->release(0, p->colors.offset);
  p->contents.payload_source = std::make_shared<const FilePayload>(
      *file, p->payload, p->colors, path.string(), settings.verify_colors);
  return std::move(p->contents);
}

Result<void> verify_vdag_colors(const VdagContents& contents) {
  const auto* file = dynamic_cast<const FilePayload*>(contents.payload_source.get());
  return file ? file->verify() : Result<void>{};
}

}  // namespace voxdag
