// Part files (.vdagp, docs/format.md "Partial files"): writer and checked reader.
#include <cstring>

#include <fmt/format.h>
#include <xxhash.h>

#include "core/bytes.hpp"
#include "format/vdag_layout.hpp"
#include "voxdag/partition.hpp"

namespace voxdag {
namespace {

using bytes::load_le;
using bytes::store_le;
using vdag::align8;

constexpr std::uint32_t kPartMagic = 0x50474456;  // "VDGP"
constexpr std::size_t kSectionsAt = 72;           // 3 entries of 32 bytes
constexpr std::size_t kChecksumAt = 168;
constexpr std::size_t kHeaderBytes = 176;
constexpr const char* kTags[3] = {"META", "DAGP", "COLS"};

}  // namespace

// The DAGP section (docs/format.md).
std::vector<std::uint8_t> serialize_dag_partial(const DagPartial& d) {
  std::vector<std::uint8_t> out;
  auto put64 = [&](std::uint64_t v) {
    const std::size_t at = out.size();
    out.resize(at + 8);
    store_le<std::uint64_t>(out.data() + at, v);
  };
  auto put32 = [&](std::uint32_t v) {
    const std::size_t at = out.size();
    out.resize(at + 4);
    store_le<std::uint32_t>(out.data() + at, v);
  };
  auto pad = [&] { out.resize(align8(out.size()), 0); };
  put32(d.levels);
  put32(d.chunk_bits);
  put64(d.voxel_count);
  put64(d.bricks.size());
  for (const std::uint64_t b : d.bricks) put64(b);
  put32(static_cast<std::uint32_t>(d.levels_nodes.size()));
  put32(0);
  for (const auto& level : d.levels_nodes) {
    put64(level.size());
    for (const std::uint32_t w : level) put32(w);
    pad();
  }
  put64(d.top_cells.size());
  for (const std::uint64_t c : d.top_cells) put64(c);
  for (const std::uint32_t i : d.top_ids) put32(i);
  pad();
  return out;
}

Result<DagPartial> parse_dag_partial(std::span<const std::uint8_t> s, std::uint64_t base,
                                     const std::string& name) {
  DagPartial d;
  std::uint64_t at = 0;
  auto need = [&](std::uint64_t count, std::uint64_t width) -> Result<void> {
    if (count > (s.size() - at) / width)
      return fail(
          ErrorCode::kTruncated,
          fmt::format("DAGP section: {} entries of {} bytes run past its end", count, width), name,
          static_cast<std::int64_t>(base + at));
    return {};
  };
  auto get64 = [&] {
    const auto v = load_le<std::uint64_t>(s.data() + at);
    at += 8;
    return v;
  };
  auto get32 = [&] {
    const auto v = load_le<std::uint32_t>(s.data() + at);
    at += 4;
    return v;
  };
  VOXDAG_RETURN_IF_ERROR(need(2, 8));
  d.levels = get32();
  d.chunk_bits = get32();
  d.voxel_count = get64();
  if (d.levels < kMinLevels || d.levels > kMaxLevels || d.chunk_bits < 2 || d.chunk_bits > d.levels)
    return fail(ErrorCode::kCorrupt, "DAGP section: levels or chunk bits out of range", name,
                static_cast<std::int64_t>(base));
  VOXDAG_RETURN_IF_ERROR(need(1, 8));
  const std::uint64_t bricks = get64();
  VOXDAG_RETURN_IF_ERROR(need(bricks, 8));
  d.bricks.resize(bricks);
  for (auto& b : d.bricks) b = get64();
  VOXDAG_RETURN_IF_ERROR(need(1, 8));
  const std::uint32_t levels = get32();
  at += 4;
  if (levels != d.chunk_bits - 2)
    return fail(ErrorCode::kCorrupt,
                fmt::format("DAGP section: {} inner levels, expected {} for {} levels and chunks "
                            "of 2^{} cells",
                            levels, d.chunk_bits - 2, d.levels, d.chunk_bits),
                name, static_cast<std::int64_t>(base + at - 8));
  d.levels_nodes.resize(levels);
  for (auto& level : d.levels_nodes) {
    VOXDAG_RETURN_IF_ERROR(need(1, 8));
    const std::uint64_t words = get64();
    VOXDAG_RETURN_IF_ERROR(need(words, 4));
    level.resize(words);
    for (auto& w : level) w = get32();
    at = std::min<std::uint64_t>(align8(at), s.size());
  }
  VOXDAG_RETURN_IF_ERROR(need(1, 8));
  const std::uint64_t roots = get64();
  VOXDAG_RETURN_IF_ERROR(need(roots, 12));
  d.top_cells.resize(roots);
  d.top_ids.resize(roots);
  for (auto& c : d.top_cells) c = get64();
  for (auto& i : d.top_ids) i = get32();
  if (align8(at) != s.size())
    return fail(ErrorCode::kCorrupt, "DAGP section: bytes after the chunk roots", name,
                static_cast<std::int64_t>(base + at));
  return d;
}

namespace {

struct Layout {
  std::vector<std::uint8_t> prefix;  // header, META, DAGP, padding: everything before COLS
  std::uint64_t colors_bytes = 0;
};

Result<Layout> layout_part(const PartContents& p) {
  const PartHeader& h = p.header;
  if (!p.colors || p.colors->size() != h.color_count)
    return fail(ErrorCode::kInvalidArgument, "part: color stream missing or of the wrong size");
  // COLS checksum: one pass over the colors.
  XXH3_state_t* state = XXH3_createState();
  XXH3_64bits_reset(state);
  auto r = p.colors->for_each_block([&](std::uint64_t, std::span<const Rgb8> c) -> Result<void> {
    XXH3_64bits_update(state, c.data(), c.size() * sizeof(Rgb8));
    return {};
  });
  const std::uint64_t colors_sum = XXH3_64bits_digest(state);
  XXH3_freeState(state);
  VOXDAG_RETURN_IF_ERROR(r);

  const std::vector<std::uint8_t> dag = serialize_dag_partial(p.dag);
  Layout out;
  out.colors_bytes = h.color_count * sizeof(Rgb8);
  const std::uint64_t meta_at = kHeaderBytes;
  const std::uint64_t dag_at = align8(meta_at + p.meta_json.size());
  const std::uint64_t colors_at = align8(dag_at + dag.size());
  std::vector<std::uint8_t>& b = out.prefix;
  b.assign(colors_at, 0);
  std::uint8_t* q = b.data();
  store_le<std::uint32_t>(q, kPartMagic);
  store_le<std::uint32_t>(q + 4, h.version);
  store_le<std::uint32_t>(q + 8, h.part.index);
  store_le<std::uint32_t>(q + 12, h.part.count);
  store_le<std::uint64_t>(q + 16, h.scene_id);
  store_le<std::uint64_t>(q + 24, h.settings_id);
  store_le<std::uint32_t>(q + 32, h.levels);
  store_le<std::uint32_t>(q + 36, h.chunk_bits);
  store_le<std::uint64_t>(q + 40, h.chunk_first);
  store_le<std::uint64_t>(q + 48, h.chunk_end);
  store_le<std::uint64_t>(q + 56, h.voxel_count);
  store_le<std::uint64_t>(q + 64, h.color_count);
  std::memcpy(q + meta_at, p.meta_json.data(), p.meta_json.size());
  std::memcpy(q + dag_at, dag.data(), dag.size());
  const std::uint64_t offsets[3] = {meta_at, dag_at, colors_at};
  const std::uint64_t sizes[3] = {p.meta_json.size(), dag.size(), out.colors_bytes};
  const std::uint64_t sums[3] = {XXH3_64bits(q + meta_at, sizes[0]),
                                 XXH3_64bits(q + dag_at, sizes[1]), colors_sum};
  for (int i = 0; i < 3; ++i) {
    std::uint8_t* e = q + kSectionsAt + 32 * i;
    std::memcpy(e, kTags[i], 4);
    store_le<std::uint64_t>(e + 8, offsets[i]);
    store_le<std::uint64_t>(e + 16, sizes[i]);
    store_le<std::uint64_t>(e + 24, sums[i]);
  }
  store_le<std::uint64_t>(q + kChecksumAt, XXH3_64bits(q, kChecksumAt));
  return out;
}

Result<void> write_layout(const Layout& l, const PartContents& p, const ByteSink& sink) {
  if (auto r = sink(l.prefix); !r) return r;
  auto r = p.colors->for_each_block([&](std::uint64_t, std::span<const Rgb8> c) {
    return sink({reinterpret_cast<const std::uint8_t*>(c.data()), c.size() * sizeof(Rgb8)});
  });
  if (!r) return r;
  const std::uint8_t zeros[8] = {};
  return sink({zeros, align8(l.colors_bytes) - l.colors_bytes});
}

}  // namespace

Result<PartId> parse_part_id(std::string_view text) {
  const auto slash = text.find('/');
  auto number = [](std::string_view s, std::uint32_t& v) {
    if (s.empty() || s.size() > 5) return false;
    v = 0;
    for (char c : s) {
      if (c < '0' || c > '9') return false;
      v = v * 10 + static_cast<std::uint32_t>(c - '0');
    }
    return true;
  };
  PartId id;
  if (slash == std::string_view::npos || !number(text.substr(0, slash), id.index) ||
      !number(text.substr(slash + 1), id.count) || id.count == 0 || id.count > 65536 ||
      id.index >= id.count)
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("--part '{}': expected I/N with 0 <= I < N <= 65536 (parts are "
                            "numbered from 0)",
                            text));
  return id;
}

Result<void> write_part(const std::filesystem::path& path, const PartContents& part) {
  auto l = layout_part(part);
  VOXDAG_RETURN_IF_ERROR(l);
  return write_file_atomic_stream(
      path, [&](const ByteSink& sink) { return write_layout(*l, part, sink); });
}

Result<std::vector<std::uint8_t>> serialize_part(const PartContents& part) {
  auto l = layout_part(part);
  VOXDAG_RETURN_IF_ERROR(l);
  std::vector<std::uint8_t> out;
  out.reserve(l->prefix.size() + align8(l->colors_bytes));
  auto r = write_layout(*l, part, [&](std::span<const std::uint8_t> b) -> Result<void> {
    out.insert(out.end(), b.begin(), b.end());
    return {};
  });
  VOXDAG_RETURN_IF_ERROR(r);
  return out;
}

Result<PartFile> PartFile::open(const std::filesystem::path& path) {
  auto f = FileBytes::open(path);
  VOXDAG_RETURN_IF_ERROR(f);
  return from(std::move(*f), {}, path.string());
}

Result<PartFile> PartFile::parse(std::vector<std::uint8_t> bytes, std::string name) {
  return from(nullptr, std::move(bytes), std::move(name));
}

Result<PartFile> PartFile::from(std::shared_ptr<const FileBytes> file,
                                std::vector<std::uint8_t> bytes, std::string name) {
  PartFile pf;
  pf.file_ = std::move(file);
  pf.bytes_ = std::make_shared<const std::vector<std::uint8_t>>(std::move(bytes));
  pf.name_ = std::move(name);
  const std::span<const std::uint8_t> b = pf.bytes();
  const std::uint8_t* q = b.data();
  auto bad = [&](ErrorCode code, std::string what, std::uint64_t at) {
    return fail(code, std::move(what), pf.name_, static_cast<std::int64_t>(at));
  };
  if (b.size() < 4 || load_le<std::uint32_t>(q) != kPartMagic) {
    return bad(b.size() < 4 ? ErrorCode::kTruncated : ErrorCode::kBadMagic,
               "not a voxdag part file (.vdagp: magic \"VDGP\")", 0);
  }
  if (b.size() < kHeaderBytes)
    return bad(
        ErrorCode::kTruncated,
        fmt::format("part file truncated: {} bytes, its header needs {}", b.size(), kHeaderBytes),
        b.size());
  PartHeader& h = pf.header_;
  h.version = load_le<std::uint32_t>(q + 4);
  if (h.version != kPartVersion)
    return bad(
        ErrorCode::kUnsupported,
        fmt::format("part file version {}, this voxdag reads version {}", h.version, kPartVersion),
        4);
  if (load_le<std::uint64_t>(q + kChecksumAt) != XXH3_64bits(q, kChecksumAt))
    return bad(ErrorCode::kChecksum, "part file header checksum mismatch", kChecksumAt);
  h.part.index = load_le<std::uint32_t>(q + 8);
  h.part.count = load_le<std::uint32_t>(q + 12);
  h.scene_id = load_le<std::uint64_t>(q + 16);
  h.settings_id = load_le<std::uint64_t>(q + 24);
  h.levels = load_le<std::uint32_t>(q + 32);
  h.chunk_bits = load_le<std::uint32_t>(q + 36);
  h.chunk_first = load_le<std::uint64_t>(q + 40);
  h.chunk_end = load_le<std::uint64_t>(q + 48);
  h.voxel_count = load_le<std::uint64_t>(q + 56);
  h.color_count = load_le<std::uint64_t>(q + 64);
  if (h.part.count == 0 || h.part.index >= h.part.count || h.levels < kMinLevels ||
      h.levels > kMaxLevels || h.chunk_bits < 2 || h.chunk_bits > h.levels ||
      h.chunk_first > h.chunk_end ||
      h.chunk_end > (std::uint64_t{1} << 3 * (h.levels - h.chunk_bits)))
    return bad(ErrorCode::kCorrupt, "part file header: part, levels or chunk range out of range",
               8);
  std::uint64_t offset[3], size[3], sum[3];
  std::uint64_t end = kHeaderBytes;
  for (int i = 0; i < 3; ++i) {
    const std::uint8_t* e = q + kSectionsAt + 32 * i;
    offset[i] = load_le<std::uint64_t>(e + 8);
    size[i] = load_le<std::uint64_t>(e + 16);
    sum[i] = load_le<std::uint64_t>(e + 24);
    if (std::memcmp(e, kTags[i], 4) != 0 || load_le<std::uint32_t>(e + 4) != 0 ||
        offset[i] != align8(end) || size[i] > (std::uint64_t{1} << 56))
      return bad(ErrorCode::kCorrupt,
                 fmt::format("part file: section entry {} ({}) is invalid", i, kTags[i]),
                 kSectionsAt + 32 * i);
    end = offset[i] + size[i];
  }
  if (size[2] != h.color_count * sizeof(Rgb8) || h.color_count != h.voxel_count)
    return bad(ErrorCode::kCorrupt, "part file: COLS size does not match the color count",
               kSectionsAt + 64 + 16);
  if (b.size() < align8(end))
    return bad(ErrorCode::kTruncated,
               fmt::format("part file truncated: {} bytes, its sections end at byte {}", b.size(),
                           align8(end)),
               b.size());
  if (b.size() > align8(end))
    return bad(ErrorCode::kCorrupt, "part file: bytes after the COLS section", align8(end));
  for (int i = 0; i < 2; ++i) {
    if (XXH3_64bits(q + offset[i], size[i]) != sum[i])
      return bad(ErrorCode::kChecksum,
                 fmt::format("part file: {} section checksum mismatch", kTags[i]), offset[i]);
  }
  pf.meta_.assign(reinterpret_cast<const char*>(q + offset[0]), size[0]);
  if (!vdag::is_json_object(pf.meta_))
    return bad(ErrorCode::kCorrupt, "part file: META is not a JSON object", offset[0]);
  // Parts hold leaf colors only (build_part refuses --mips).
  auto dag = parse_dag_partial(b.subspan(offset[1], align8(offset[1] + size[1]) - offset[1]),
                               offset[1], pf.name_);
  VOXDAG_RETURN_IF_ERROR(dag);
  if (dag->levels != h.levels || dag->chunk_bits != h.chunk_bits ||
      dag->voxel_count != h.voxel_count)
    return bad(ErrorCode::kCorrupt, "part file: DAGP disagrees with the header (grid or voxels)",
               offset[1]);
  pf.dag_ = std::move(*dag);
  pf.colors_offset_ = offset[2];
  pf.colors_checksum_ = sum[2];
  return pf;
}

ColorStream::Borrowed PartFile::colors_in_place() const {
  ColorStream::Borrowed b;
  b.bytes = bytes().subspan(colors_offset_, 3 * header_.color_count);
  if (file_) {
    b.owner = file_;
    b.file = file_.get();
  } else {
    b.owner = bytes_;
  }
  b.checksum = colors_checksum_;
  b.name = name_;
  b.what = "part file: COLS section";
  b.offset = colors_offset_;
  return b;
}

}  // namespace voxdag
