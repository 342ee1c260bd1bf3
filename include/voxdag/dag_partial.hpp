// voxdag/dag_partial.hpp — the state of a DagBuilder after some chunks, for partitioned builds.
//
// A partitioned build (voxdag/partition.hpp) gives each part a contiguous, chunk-aligned Morton
// range of the grid. Its DagBuilder reduces every chunk to its root, exactly as a whole build
// does, and stops there: the unique nodes of the levels at and below the chunks (in first-seen
// order) and the chunk roots are the part's sub-DAG, a DagPartial. Adding the partials of
// consecutive ranges to one builder, in Morton order, hash-conses them level by level against
// the tables of the ranges before; since a node's id is its first-seen position in Morton order
// at every level, the builder ends in exactly the state one pass over all chunks leaves, and
// finish() lays out the same bytes as the single-process build. Merging is associative: the
// partial of a builder that took partials A and B is the partial of the range A ∪ B.
#pragma once

#include <cstdint>
#include <vector>

namespace voxdag {

struct DagPartial {
  std::uint32_t levels = 0;      // of the grid
  std::uint32_t chunk_bits = 0;  // chunk edge 2^chunk_bits cells; chunk roots at levels-chunk_bits
  bool mips = false;
  std::uint64_t voxel_count = 0;
  std::vector<std::uint64_t> bricks;  // unique brick masks, first-seen order (brick ids)
  // Unique inner nodes of levels chunk_level .. levels-3, deepest level first: per node its
  // child mask (1..255) and then popcount(mask) child ids into the level below (bricks for the
  // deepest), in first-seen order.
  std::vector<std::vector<std::uint32_t>> levels_nodes;
  std::vector<std::uint64_t> top_cells;  // chunk codes of the non-empty chunks, increasing
  std::vector<std::uint32_t> top_ids;    // the id of each chunk's root at the chunk level
};

}  // namespace voxdag
