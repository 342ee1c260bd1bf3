// The DVAR section (a PackedDag in a .vdag file, docs/format.md) and the expansion of a PackedDag
// back to the plain Dag.
#include <algorithm>
#include <limits>

#include <fmt/format.h>

#include "format/vdag_layout.hpp"
#include "voxdag/dag_view.hpp"
#include "voxdag/packed_dag.hpp"

namespace voxdag {
namespace {

using vdag::load_le;
using vdag::store_le;

// Fixed part of the section; the per-level arrays follow (see docs/format.md).
inline constexpr std::uint64_t kDvarFixed = 56;
inline constexpr std::uint32_t kDvarFlagMips = 1;

// Bytes of the per-level arrays: v2 to v4 level_nodes, level_start, count_base (u64), then
// count_bits, count_derived, tag_bits, ref_formats (u8; 7 per inner level), v3 and v4 also
// node_align (8 per inner level; a <= 3 in v3, <= 5 in v4), v4 also count_short (9 per inner
// level), padded to 8; v1 level_nodes,
// level_start, then count_bits and pointer_bits (2 bytes per inner level) padded to 8.
std::uint64_t small_fields(std::uint32_t version, std::uint32_t L) {
  return (version == 1 ? 2 : version == 2 ? 7 : version == 3 ? 8 : 9) * (std::uint64_t{L} - 2);
}
std::uint64_t arrays_size(std::uint32_t version, std::uint32_t L) {
  return 8 * (std::uint64_t{L} - 1) + 8 * (std::uint64_t{L} - 2) * (version == 1 ? 1 : 2) +
         vdag::align8(small_fields(version, L));
}

}  // namespace

std::uint64_t dvar_size(const PackedDag& dag) {
  const PackedDagParts& p = dag.parts();
  return kDvarFixed + arrays_size(kDvarVersion, p.levels) + 8 * ((p.bit_count + 63) / 64) +
         8 * p.bricks.size();
}

std::vector<std::uint8_t> encode_dvar(const PackedDag& dag) {
  const PackedDagParts& p = dag.parts();
  const std::uint32_t L = p.levels;
  std::vector<std::uint8_t> out(dvar_size(dag), 0);
  std::uint8_t* b = out.data();
  store_le<std::uint32_t>(b + 0, kDvarVersion);
  store_le<std::uint32_t>(b + 4, static_cast<std::uint32_t>(dag.variant()));
  store_le<std::uint32_t>(b + 8, L);
  store_le<std::uint32_t>(b + 12, p.mips ? kDvarFlagMips : 0);
  store_le<std::uint64_t>(b + 16, p.voxel_count);
  store_le<std::uint64_t>(b + 24, p.slot_count);
  store_le<std::uint32_t>(b + 32, p.root_mirror);
  store_le<std::uint32_t>(b + 36, 0);
  store_le<std::uint64_t>(b + 40, p.bit_count);
  store_le<std::uint64_t>(b + 48, p.bricks.size());
  std::uint64_t o = kDvarFixed;
  for (std::uint32_t d = 0; d + 1 < L; ++d, o += 8)
    store_le<std::uint64_t>(b + o, p.level_nodes[d]);
  for (std::uint32_t d = 0; d + 2 < L; ++d, o += 8)
    store_le<std::uint64_t>(b + o, p.level_start[d]);
  for (std::uint32_t d = 0; d + 2 < L; ++d, o += 8) store_le<std::uint64_t>(b + o, p.count_base[d]);
  const std::uint32_t n = L - 2;
  for (std::uint32_t d = 0; d < n; ++d) {
    b[o + d] = p.count_bits[d];
    b[o + n + d] = p.count_derived[d];
    b[o + 2 * n + d] = p.tag_bits[d];
    for (std::uint32_t f = 0; f < 4; ++f) b[o + 3 * n + 4 * d + f] = p.ref_formats[d][f];
    b[o + 7 * n + d] = p.node_align[d];
    b[o + 8 * n + d] = p.count_short[d];
  }
  o += vdag::align8(small_fields(kDvarVersion, L));
  const std::size_t words = (p.bit_count + 63) / 64;
  vdag::store_array_le<std::uint64_t>(b + o, std::span(p.bits.data(), words));
  o += 8 * words;
  vdag::store_array_le<std::uint64_t>(b + o, std::span(p.bricks));
  return out;
}

Result<PackedDag> decode_dvar(std::span<const std::uint8_t> bytes, const std::string& file,
                              std::int64_t base) {
  auto err = [&](ErrorCode code, std::uint64_t at, std::string msg) {
    return fail(code, "DVAR: " + std::move(msg), file, base + static_cast<std::int64_t>(at));
  };
  const std::uint8_t* b = bytes.data();
  if (bytes.size() < kDvarFixed) {
    return err(
        ErrorCode::kTruncated, bytes.size(),
        fmt::format("section of {} bytes, the fixed part needs {}", bytes.size(), kDvarFixed));
  }
  const auto version = load_le<std::uint32_t>(b);
  if (version == 0 || version > kDvarVersion) {
    return err(ErrorCode::kUnsupported, 0,
               fmt::format("section version {} (this reader knows 1..{})", version, kDvarVersion));
  }
  const auto variant = load_le<std::uint32_t>(b + 4);
  if (variant != static_cast<std::uint32_t>(DagVariant::kSsvdag) &&
      variant != static_cast<std::uint32_t>(DagVariant::kPsvdag)) {
    return err(ErrorCode::kUnsupported, 4, fmt::format("unknown DAG variant {}", variant));
  }
  PackedDagParts p;
  p.levels = load_le<std::uint32_t>(b + 8);
  const std::uint32_t L = p.levels;
  if (L < kMinLevels || L > kMaxLevels) {
    return err(ErrorCode::kCorrupt, 8,
               fmt::format("levels {} outside [{}, {}]", L, kMinLevels, kMaxLevels));
  }
  const auto flags = load_le<std::uint32_t>(b + 12);
  if (flags & ~kDvarFlagMips) return err(ErrorCode::kUnsupported, 12, "unknown flag bits");
  if (load_le<std::uint32_t>(b + 36) != 0)
    return err(ErrorCode::kCorrupt, 36, "reserved field not 0");
  p.mips = (flags & kDvarFlagMips) != 0;
  p.mirrors = variant == static_cast<std::uint32_t>(DagVariant::kSsvdag);
  p.voxel_count = load_le<std::uint64_t>(b + 16);
  p.slot_count = load_le<std::uint64_t>(b + 24);
  p.root_mirror = load_le<std::uint32_t>(b + 32);
  p.bit_count = load_le<std::uint64_t>(b + 40);
  const auto brick_count = load_le<std::uint64_t>(b + 48);
  const std::uint64_t arrays = arrays_size(version, L);
  if (bytes.size() - kDvarFixed < arrays) {
    return err(ErrorCode::kTruncated, bytes.size(), "the section ends inside its level arrays");
  }
  const std::uint64_t rest = bytes.size() - kDvarFixed - arrays;
  const std::uint64_t words = p.bit_count / 64 + (p.bit_count % 64 != 0);
  if (words > rest / 8 || brick_count > (rest - 8 * words) / 8) {
    return err(ErrorCode::kTooLarge, 40,
               fmt::format("{} bits and {} bricks declared, {} bytes left in the section",
                           p.bit_count, brick_count, rest));
  }
  if (8 * words + 8 * brick_count != rest) {
    return err(ErrorCode::kCorrupt, kDvarFixed + arrays,
               fmt::format("{} bytes after the level arrays, {} declared", rest,
                           8 * words + 8 * brick_count));
  }
  std::uint64_t o = kDvarFixed;
  const std::uint32_t n = L - 2;
  p.level_nodes.resize(L - 1);
  p.level_start.resize(n);
  p.count_bits.resize(n);
  p.count_short.resize(n);
  p.count_base.assign(n, 0);
  p.tag_bits.assign(n, 0);
  p.count_derived.assign(n, 0);
  p.ref_formats.assign(n, std::array<std::uint8_t, 4>{});
  p.node_align.assign(n, 0);  // versions 1 and 2: nodes back to back
  for (auto& c : p.level_nodes) c = load_le<std::uint64_t>(b + o), o += 8;
  for (auto& s : p.level_start) s = load_le<std::uint64_t>(b + o), o += 8;
  if (version == 1) {
    // One format per level: the pointer width, with mirror bits in an ssvdag; counts as stored.
    for (std::uint32_t d = 0; d < n; ++d) {
      p.count_bits[d] = b[o + d];
      p.count_short[d] = p.count_bits[d];
      const std::uint8_t pw = b[o + n + d];
      if (pw > kMaxPointerBits) {
        return err(ErrorCode::kCorrupt, o + n + d,
                   fmt::format("level {}: pointer width {} (at most {})", d, pw, kMaxPointerBits));
      }
      p.ref_formats[d][0] = static_cast<std::uint8_t>(pw | (p.mirrors ? kRefMirror : 0));
    }
  } else {
    for (auto& c : p.count_base) c = load_le<std::uint64_t>(b + o), o += 8;
    for (std::uint32_t d = 0; d < n; ++d) {
      p.count_bits[d] = b[o + d];
      p.count_derived[d] = b[o + n + d];
      p.tag_bits[d] = b[o + 2 * n + d];
      for (std::uint32_t f = 0; f < 4; ++f) p.ref_formats[d][f] = b[o + 3 * n + 4 * d + f];
      if (version >= 3) p.node_align[d] = b[o + 7 * n + d];
      if (version == 3 && p.node_align[d] > kMaxNodeAlignV3) {
        return err(ErrorCode::kCorrupt, o + 7 * n + d,
                   fmt::format("level {}: node alignment 2^{} bits (version 3 allows at most 2^{})",
                               d, p.node_align[d], kMaxNodeAlignV3));
      }
      // Versions 1 to 3: one count width per level (no width flag).
      p.count_short[d] = version >= 4 ? b[o + 8 * n + d] : p.count_bits[d];
    }
  }
  for (std::uint64_t i = small_fields(version, L); i < vdag::align8(small_fields(version, L));
       ++i) {
    if (b[o + i] != 0) return err(ErrorCode::kCorrupt, o + i, "padding byte not 0");
  }
  o += vdag::align8(small_fields(version, L));
  p.bits.assign(words + 1, 0);
  vdag::load_array_le<std::uint64_t>(b + o, std::span(p.bits.data(), words));
  if (p.bit_count % 64 != 0 && (p.bits[words - 1] >> (p.bit_count % 64)) != 0) {
    return err(ErrorCode::kCorrupt, o + 8 * (words - 1), "bits past bit_count not 0");
  }
  o += 8 * words;
  p.bricks.resize(brick_count);
  vdag::load_array_le<std::uint64_t>(b + o, std::span(p.bricks));
  auto dag = PackedDag::from_parts(std::move(p));
  if (!dag) return err(dag.error().code, 0, dag.error().message);
  return dag;
}

Result<Dag> PackedDag::to_dag(IndexVariant index) const {
  DagBuildSettings s;
  s.index = index;
  s.mips = p_.mips;
  s.threads = 1;
  const std::uint32_t L = p_.levels;
  // Chunks of 2^chunk_bits cells per axis: small enough that one chunk's codes stay small.
  const std::uint32_t chunk_bits = std::min<std::uint32_t>(L, 7);
  auto builder = DagBuilder::create(L, chunk_bits, s);
  VOXDAG_RETURN_IF_ERROR(builder);
  const std::uint32_t shift = 3 * chunk_bits;
  std::vector<std::uint64_t> codes;
  std::uint64_t chunk = 0;
  Result<void> status;
  for_each_voxel_from(PackedView(*this), 0, [&](std::uint64_t code, std::uint64_t) {
    const std::uint64_t c = shift < 64 ? code >> shift : 0;
    if (!codes.empty() && c != chunk) {
      status = builder->add_chunk(chunk, codes);
      codes.clear();
      if (!status) return false;
    }
    chunk = c;
    codes.push_back(code);
    return true;
  });
  VOXDAG_RETURN_IF_ERROR(status);
  if (!codes.empty()) {
    VOXDAG_RETURN_IF_ERROR(builder->add_chunk(chunk, codes));
  }
  return builder->finish();
}

}  // namespace voxdag
