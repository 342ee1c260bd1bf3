// .vdag v1 writer: deterministic bytes, atomic file writes.
#include <fmt/format.h>

#include <cstring>

#include <xxhash.h>

#include "format/vdag_layout.hpp"
#include "format/vdag_variant.hpp"
#include "voxdag/format.hpp"
#include "voxdag/io.hpp"

namespace voxdag {
namespace {

using namespace vdag;

struct PendingSection {
  std::string_view tag;
  std::uint64_t size = 0;
  std::uint64_t offset = 0;
};

Result<void> check_contents(const VdagContents& c) {
  const DagParts& p = c.dag.parts();
  if (p.levels < kMinLevels || p.levels > kMaxLevels)
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("DAG has {} levels, outside {}..{}", p.levels, kMinLevels, kMaxLevels));
  if (p.level_nodes.size() != p.levels - 1)
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("DAG has {} per-level node counts, expected {} for {} levels",
                            p.level_nodes.size(), p.levels - 1, p.levels));
  if (p.level_starts.size() != p.levels - 2)
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("DAG has {} level starts, expected {} for {} levels",
                            p.level_starts.size(), p.levels - 2, p.levels));
  if (p.index != IndexVariant::kCounts && p.index != IndexVariant::kPrefix)
    return fail(ErrorCode::kInvalidArgument, "DAG has an unknown index variant");
  if (c.color_count != p.slot_count)
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("color count {} does not match the DAG's {} color slots", c.color_count,
                            p.slot_count));
  if (!valid_codec_name(c.codec))
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("codec name '{}' must be 1..{} printable ASCII characters", c.codec,
                            kMaxCodecName));
  if (!is_json_object(c.metadata_json))
    return fail(ErrorCode::kInvalidArgument, "metadata is not a JSON object");
  return check_variant(c);
}

// The file up to the color payload: header, section table, every section before COLR, and
// COLR's header and padded codec name; all checksums set (COLR's over its header, name and the
// payload, hashed in place). The payload and then `padding` zero bytes complete the file.
struct Prefix {
  std::vector<std::uint8_t> bytes;
  std::uint64_t padding = 0;
};

Result<Prefix> serialize_prefix(const VdagContents& c) {
  VOXDAG_RETURN_IF_ERROR(check_contents(c));
  const DagParts& p = c.dag.parts();
  const std::uint64_t payload_size = c.payload_size();

  const std::uint64_t dagh_size =
      sizeof(DagHeader) + 8 * (p.level_nodes.size() + p.level_starts.size());
  const std::uint64_t name_padded = align8(c.codec.size());
  // A DAG variant file stores its nodes in DVAR (before COLR) and none in NODE, BRCK, BIGC.
  const bool plain = !c.variant;
  const std::vector<std::uint8_t> dvar =
      plain ? std::vector<std::uint8_t>{} : encode_dvar(*c.variant);
  std::vector<PendingSection> sections = {
      {kTagMeta, c.metadata_json.size()},
      {kTagDagHeader, dagh_size},
      {kTagNodes, plain ? 4 * std::uint64_t{p.words.size()} : 0},
      {kTagBricks, plain ? 8 * std::uint64_t{p.bricks.size()} : 0},
      {kTagBigCounts, plain ? 8 * std::uint64_t{p.big_counts.size()} : 0},
  };
  if (!plain) sections.push_back({kTagVariant, dvar.size()});
  sections.push_back({kTagColors, sizeof(ColorHeader) + name_padded + payload_size});
  std::uint64_t pos = sizeof(FileHeader) + sections.size() * sizeof(SectionEntry);
  for (auto& s : sections) {
    s.offset = pos;
    pos = align8(pos + s.size);
  }
  const std::uint64_t file_size = pos;
  const std::size_t kColors = sections.size() - 1;  // COLR is last
  const std::uint64_t prefix_size = sections[kColors].offset + sizeof(ColorHeader) + name_padded;

  Prefix out;
  out.bytes.assign(prefix_size, 0);  // zero fill = the padding
  out.padding = file_size - prefix_size - payload_size;
  std::uint8_t* base = out.bytes.data();

  // META
  std::memcpy(base + sections[0].offset, c.metadata_json.data(), c.metadata_json.size());
  // DAGH
  {
    std::uint8_t* d = base + sections[1].offset;
    DagHeader h{};
    h.levels = p.levels;
    h.index_variant = static_cast<std::uint32_t>(p.index);
    h.flags = p.mips ? kDagFlagMips : 0;
    h.reserved = 0;
    h.voxel_count = p.voxel_count;
    h.slot_count = p.slot_count;
    h.word_count = plain ? p.words.size() : 0;
    h.brick_count = plain ? p.bricks.size() : 0;
    h.big_count_count = plain ? p.big_counts.size() : 0;
    encode_dag_header(d, h);
    d += sizeof(DagHeader);
    if (plain) {  // a variant file leaves the level arrays zero
      store_array_le<std::uint64_t>(d, p.level_nodes);
      d += 8 * p.level_nodes.size();
      store_array_le<std::uint64_t>(d, p.level_starts);
    }
  }
  if (plain) {
    store_array_le<std::uint32_t>(base + sections[2].offset, p.words);
    store_array_le<std::uint64_t>(base + sections[3].offset, p.bricks);
    store_array_le<std::uint64_t>(base + sections[4].offset, p.big_counts);
  } else {
    std::memcpy(base + sections[5].offset, dvar.data(), dvar.size());
  }
  // COLR header and codec name
  {
    std::uint8_t* d = base + sections[kColors].offset;
    ColorHeader h{};
    h.color_count = c.color_count;
    h.payload_size = payload_size;
    h.codec_name_size = static_cast<std::uint32_t>(c.codec.size());
    h.reserved = 0;
    encode_color_header(d, h);
    std::memcpy(d + sizeof(ColorHeader), c.codec.data(), c.codec.size());
  }

  // Table, then the header with the checksum over header[0, 32) and the table.
  for (std::size_t i = 0; i < sections.size(); ++i) {
    SectionEntry e{};
    std::memcpy(e.tag, sections[i].tag.data(), 4);
    e.flags = 0;  // every v1 section is required
    e.offset = sections[i].offset;
    e.size = sections[i].size;
    if (i == kColors) {
      XXH3_state_t* state = XXH3_createState();
      XXH3_64bits_reset(state);
      XXH3_64bits_update(state, base + e.offset, prefix_size - e.offset);
      Result<void> hashed = {};
      if (c.payload_source) {
        hashed = c.payload_source->read([&](std::span<const std::uint8_t> b) -> Result<void> {
          XXH3_64bits_update(state, b.data(), b.size());
          return {};
        });
      } else {
        XXH3_64bits_update(state, c.color_payload.data(), c.color_payload.size());
      }
      e.checksum = XXH3_64bits_digest(state);
      XXH3_freeState(state);
      VOXDAG_RETURN_IF_ERROR(hashed);
    } else {
      e.checksum = vdag_checksum({base + e.offset, static_cast<std::size_t>(e.size)});
    }
    encode_section_entry(base + sizeof(FileHeader) + i * sizeof(SectionEntry), e);
  }
  FileHeader fh{};
  std::memcpy(fh.magic, kMagic, 8);
  fh.version = kVersion;
  fh.flags = 0;
  fh.section_count = static_cast<std::uint32_t>(sections.size());
  fh.reserved = 0;
  fh.file_size = file_size;
  fh.table_checksum = 0;
  encode_file_header(base, fh);
  fh.table_checksum = table_checksum(base, fh.section_count);
  encode_file_header(base, fh);
  return out;
}

}  // namespace

Result<void> VdagContents::load_payload() {
  if (!payload_source) return {};
  std::vector<std::uint8_t> bytes;
  bytes.reserve(payload_source->size());
  auto r = payload_source->read([&](std::span<const std::uint8_t> b) -> Result<void> {
    bytes.insert(bytes.end(), b.begin(), b.end());
    return {};
  });
  if (!r) return r;
  color_payload = std::move(bytes);
  payload_source.reset();
  return {};
}

Result<std::vector<std::uint8_t>> serialize_vdag(const VdagContents& c) {
  auto prefix = serialize_prefix(c);
  VOXDAG_RETURN_IF_ERROR(prefix);
  std::vector<std::uint8_t> out = std::move(prefix->bytes);
  out.reserve(out.size() + c.payload_size() + prefix->padding);
  if (c.payload_source) {
    auto r = c.payload_source->read([&](std::span<const std::uint8_t> b) -> Result<void> {
      out.insert(out.end(), b.begin(), b.end());
      return {};
    });
    VOXDAG_RETURN_IF_ERROR(r);
  } else {
    out.insert(out.end(), c.color_payload.begin(), c.color_payload.end());
  }
  out.resize(out.size() + prefix->padding, 0);
  return out;
}

Result<void> write_vdag(const std::filesystem::path& path, const VdagContents& contents) {
  // Streamed: the payload (most of a large file) is written from where it is, not copied.
  auto prefix = serialize_prefix(contents);
  if (!prefix) return tl::unexpected(with_file(prefix.error(), path.string()));
  return write_file_atomic_stream(path, [&](const ByteSink& sink) -> Result<void> {
    if (auto r = sink(prefix->bytes); !r) return r;
    if (contents.payload_source) {
      if (auto r = contents.payload_source->read(sink); !r) return r;
    } else if (auto r = sink(contents.color_payload); !r) {
      return r;
    }
    const std::uint8_t zeros[8] = {};
    return sink(std::span<const std::uint8_t>(zeros, prefix->padding));
  });
}

}  // namespace voxdag
