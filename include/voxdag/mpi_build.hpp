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
// Distributed encoding: where the codec cuts the stream into ranges of whole blocks
// (ColorCodec::range_unit: vbr without psnr=, bc1, block), an exclusive scan of the ranks' color
// counts gives each rank its first color, and rank r encodes [s_r, s_r+1), s_r its first color
// rounded up to a block: its colors before s_r go to the rank(s) encoding them, the colors up to
// s_r+1 come from the next ranks (with their voxel codes for the block codec's Morton keys), so
// that a straddling block is encoded where its colors meet. vbr and bc1 ranks encode standalone
// payloads that rank 0 stitches (block_stitch.hpp); the block codec gathers its sample on rank 0,
// which searches the step and broadcasts it and the context table, sums the PSNR retries' errors
// over the ranks, and gathers the coded blocks and their index. What stays central: raw (its
// payload is the colors, which rank 0 writes anyway), vbr psnr= (one threshold searched on the
// whole stream), image and palette (refused by build_part), and rank 0's writing of the file.
// A rank failing inside the encoding's collectives aborts the job (MPI_Abort) after printing its
// error; the output is never renamed into place.
//
// Test hooks: the environment variable VOXDAG_MPI_FAIL_RANK=k makes rank k fail after its part;
// VOXDAG_MPI_CENTRAL_ENCODE=1 sends every color to rank 0 to be encoded there (the benchmark's
// comparator).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "voxdag/partition.hpp"

namespace voxdag {

struct MpiBuildStats {
  int rank = 0, ranks = 1;
  std::uint64_t dag_bytes_sent = 0, dag_bytes_received = 0;      // this rank, the tree
  std::uint64_t color_bytes_sent = 0, color_bytes_received = 0;  // this rank, to rank 0
  std::uint64_t dag_bytes_total = 0, color_bytes_total = 0;      // all ranks (rank 0)
  double part_seconds = 0, merge_seconds = 0, total_seconds = 0;
  std::uint64_t peak_rss_bytes = 0;
  // Distributed encoding (codecs whose ranges encode apart): this rank's bytes of the boundary
  // exchange, and of all the encoding's messages (exchange, sample, table, payloads to rank 0)
  // sent and received; all ranks' sent (rank 0); its wall and CPU seconds.
  bool distributed_encoding = false;
  std::uint64_t exchange_bytes_sent = 0, encode_bytes_sent = 0, encode_bytes_received = 0;
  std::uint64_t encode_bytes_total = 0;
  double encode_seconds = 0, encode_cpu_seconds = 0;
  double cpu_seconds = 0;                // this rank's process CPU at the end
  std::vector<double> rank_cpu_seconds;  // rank 0: every rank's
  // rank 0: every rank's CPU seconds in the distributed encoding (OpenMPI's blocking calls poll,
  // so a rank waiting in a collective counts CPU too)
  std::vector<double> rank_encode_cpu_seconds;
};

// Runs the engine (MPI_Init / MPI_Finalize around it when MPI is not yet initialized). Every
// rank returns the same success or error. On rank 0, *written receives the contents written
// (for printing). Errors: build_part's, merge's, write_vdag's, "rank k failed: ..." for another
// rank's, kUnsupported when MPI cannot start.
Result<MpiBuildStats> mpi_build(const std::filesystem::path& input,
                                const std::filesystem::path& output, const BuildSettings& settings,
                                VdagContents* written);

}  // namespace voxdag
