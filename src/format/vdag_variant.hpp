// The DVAR section inside the .vdag container: what the v1 reader and writer call for a file
// that stores a DAG variant (docs/format.md, "DVAR"). The section's own bytes are encoded and
// decoded by encode_dvar / decode_dvar (packed_dag.hpp).
#pragma once

#include <memory>
#include <span>
#include <string>

#include "format/vdag_layout.hpp"
#include "voxdag/format.hpp"

namespace voxdag::vdag {

inline constexpr std::string_view kTagVariant = "DVAR";

// Decodes the DVAR section at `offset` (`size` bytes) of the file `bytes`, checks it against the
// file's DAGH (levels, mips, voxel and slot counts; no plain node arrays) and expands it into the
// plain Dag with the DAGH's index variant. Errors name `name` and the byte offset of the field:
// kCorrupt, kTruncated, kUnsupported, kTooLarge (decode_dvar), kCorrupt for a mismatch with DAGH.
struct DecodedVariant {
  std::shared_ptr<const PackedDag> variant;
  Dag dag;
};
Result<DecodedVariant> read_variant_section(std::span<const std::uint8_t> bytes,
                                            std::uint64_t offset, std::uint64_t size,
                                            const DagHeader& dh, std::uint64_t dagh_offset,
                                            const std::string& name);

// Checks before writing: the variant's levels, mips, voxel and slot counts equal the Dag's.
// kInvalidArgument otherwise.
Result<void> check_variant(const VdagContents& c);

}  // namespace voxdag::vdag
