// mpi_ranges.hpp (private) — distributed encoding under MPI (mpi_build.cpp): the ranks' encode
// ranges (whole codec blocks), the exchange of the colors around their boundaries, and the
// RangeCollective over MPI_COMM_WORLD that ColorCodec::encode_range runs on.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "voxdag/color_stream.hpp"

namespace voxdag::detail {

// Bytes this rank sent and received in the encoding (exchange and collective).
struct RangeTraffic {
  std::uint64_t sent = 0, received = 0;
};

// Where the colors are and where they are encoded: rank r built the colors [offsets[r],
// offsets[r+1]) (an exclusive scan of the part counts) and encodes [starts[r], starts[r+1]):
// starts[r] = offsets[r] rounded up to a multiple of `unit` (at most total), starts[0] = 0,
// starts[ranks] = total. Collective (MPI_Allgather of the counts).
struct RangePlan {
  std::vector<std::uint64_t> offsets, starts;
  std::uint64_t total = 0;
};
RangePlan plan_ranges(std::uint64_t own_colors, std::uint64_t unit, int ranks);

// This rank's range of the stream: its own colors inside it and the colors of the next ranks up
// to its end, received (with their voxel codes when `own_codes` is given); its own colors before
// it sent to the ranks whose ranges hold them. The range's stream spills to `spill_dir` when
// `own` is spilled. Collective (point-to-point messages of at most unit - 1 colors per boundary).
// Errors: kIo reading `own` or writing the range's stream.
struct RangeColors {
  std::shared_ptr<const ColorStream> colors;
  SlotCodes codes;  // the range's slots' codes (empty when own_codes is)
};
Result<RangeColors> exchange_ranges(std::shared_ptr<const ColorStream> own, SlotCodes own_codes,
                                    const RangePlan& plan, int rank, std::uint32_t levels,
                                    const std::filesystem::path& spill_dir, RangeTraffic& traffic);

// The RangeCollective of MPI_COMM_WORLD (rank 0 the root), counting its bytes into `traffic`
// (which must outlive it).
RangeCollective mpi_collective(int rank, int ranks, RangeTraffic& traffic);

}  // namespace voxdag::detail
