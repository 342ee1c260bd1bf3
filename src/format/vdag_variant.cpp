// The DVAR section of a .vdag file: checks against DAGH and the expansion into the plain Dag.
#include "format/vdag_variant.hpp"

#include <fmt/format.h>

namespace voxdag::vdag {

Result<DecodedVariant> read_variant_section(std::span<const std::uint8_t> bytes,
                                            std::uint64_t offset, std::uint64_t size,
                                            const DagHeader& dh, std::uint64_t dagh_offset,
                                            const std::string& name) {
  auto at = [&](std::size_t field) { return static_cast<std::int64_t>(dagh_offset + field); };
  if (dh.word_count != 0 || dh.brick_count != 0 || dh.big_count_count != 0) {
    return fail(ErrorCode::kCorrupt,
                fmt::format("a file with a DVAR section stores no plain nodes, but DAGH declares "
                            "{} words, {} bricks and {} escaped counts",
                            dh.word_count, dh.brick_count, dh.big_count_count),
                name, at(offsetof(DagHeader, word_count)));
  }
  auto packed = decode_dvar(bytes.subspan(offset, size), name, static_cast<std::int64_t>(offset));
  VOXDAG_RETURN_IF_ERROR(packed);
  const bool mips = (dh.flags & kDagFlagMips) != 0;
  if (packed->levels() != dh.levels || packed->mips() != mips ||
      packed->voxel_count() != dh.voxel_count || packed->slot_count() != dh.slot_count) {
    return fail(ErrorCode::kCorrupt,
                fmt::format("DVAR ({} levels, mips {}, {} voxels, {} slots) disagrees with DAGH "
                            "({} levels, mips {}, {} voxels, {} slots)",
                            packed->levels(), packed->mips(), packed->voxel_count(),
                            packed->slot_count(), dh.levels, mips, dh.voxel_count, dh.slot_count),
                name, static_cast<std::int64_t>(offset));
  }
  auto dag = packed->to_dag(static_cast<IndexVariant>(dh.index_variant));
  if (!dag) return tl::unexpected(with_file(dag.error(), name));
  return DecodedVariant{std::make_shared<const PackedDag>(std::move(*packed)), std::move(*dag)};
}

Result<void> check_variant(const VdagContents& c) {
  if (!c.variant) return {};
  const PackedDag& v = *c.variant;
  const Dag& d = c.dag;
  if (v.levels() != d.levels() || v.mips() != d.mips() || v.voxel_count() != d.voxel_count() ||
      v.slot_count() != d.slot_count()) {
    return fail(ErrorCode::kInvalidArgument,
                "the DAG variant does not hold the same voxels and color mode as the DAG");
  }
  return {};
}

}  // namespace voxdag::vdag
