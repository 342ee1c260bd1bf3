// voxdag/mpi_build.hpp — the MPI engine of partitioned builds (optional component VOXDAG_MPI).
//
// `mpirun -np R voxdag build SCENE -o scene.vdag --mpi`: rank r builds part r of R
// (build_part, partition.hpp); the sub-DAGs are merged by a binary reduction tree (at step s,
// rank r with r % 2s == 0 receives the merged sub-DAG of rank r + s and hash-conses it after its
// own: serialize_dag_partial messages, never voxels); rank 0 then receives every rank's colors in
// rank order straight into its temporary stream file, encodes them as a single build does and
// writes the file (temporary file + rename). The result is byte-identical to the single-process
// build (META aside). After each phase the ranks agree on success (MPI_Allreduce): when a rank
// fails, every rank returns the lowest failed rank's error, naming it, and no output is written.
// A rank that dies (signal, OOM kill) makes mpirun abort the job; the output is still only ever
// renamed into place by rank 0 after every phase succeeded.
//
// Test hook: the environment variable VOXDAG_MPI_FAIL_RANK=k makes rank k fail after its part.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "voxdag/partition.hpp"

namespace voxdag {

struct MpiBuildStats {
  int rank = 0, ranks = 1;
  std::uint64_t dag_bytes_sent = 0, dag_bytes_received = 0;      // this rank, the tree
  std::uint64_t color_bytes_sent = 0, color_bytes_received = 0;  // this rank, to rank 0
  std::uint64_t dag_bytes_total = 0, color_bytes_total = 0;      // all ranks (rank 0)
  double part_seconds = 0, merge_seconds = 0, total_seconds = 0;
  std::uint64_t peak_rss_bytes = 0;
};

// Runs the engine (MPI_Init / MPI_Finalize around it when MPI is not yet initialized). Every
// rank returns the same success or error. On rank 0, *written receives the contents written
// (for printing). Errors: build_part's, merge's, write_vdag's, "rank k failed: ..." for another
// rank's, kUnsupported when MPI cannot start.
Result<MpiBuildStats> mpi_build(const std::filesystem::path& input,
                                const std::filesystem::path& output, const BuildSettings& settings,
                                VdagContents* written);

}  // namespace voxdag
