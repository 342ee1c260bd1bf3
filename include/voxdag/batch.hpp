// voxdag/batch.hpp — queries over many points at once and chunked voxel iteration of a Scene.
//
// The per-point calls of scene.hpp (Scene::color, Dag::node_index) answer one cell; the Python
// module and other bulk callers hand over arrays. lookup_colors() answers an array of cells with
// the same per-cell cost and no allocation; VoxelCursor walks every voxel in Morton order and
// hands them out in caller-sized pieces, so a 10^9-voxel scene streams in bounded memory.
//
// Thread safety: lookup_colors is reentrant (a Scene's queries are const). A VoxelCursor is not
// thread-safe, but several cursors may walk the same Scene concurrently.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "voxdag/srgb.hpp"
#include "voxdag/dag_view.hpp"
#include "voxdag/error.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {

// Colors and occupancy of n cells. `xyz` holds 3 * n coordinates (x0, y0, z0, x1, ...), signed so
// that callers' arrays need no conversion. `level`: nullopt or scene.dag().levels() for voxels;
// a smaller level asks for the node cells of that level (coordinates in units of its cell size,
// 2^(levels - level)), which needs a scene built with mips. For each cell i, occupied[i] = 1 and
// colors[i] = its color when the cell is set; occupied[i] = 0 and colors[i] = {0, 0, 0} when it is
// empty or outside the grid (a negative coordinate, or one >= 2^level): no error for those.
// `colors` may be empty (occupancy only, nothing decoded); otherwise colors.size() == n, and
// occupied.size() == n always. Returns the number of occupied cells. Cost per cell: one
// Dag::node_index (O(L) node visits) plus one ColorDecoder::at when occupied and colors are
// asked for; no allocation, one thread. Errors (kInvalidArgument): sizes that do not match, a
// level above levels(), an inner level on a scene without mips.
Result<std::uint64_t> lookup_colors(const Scene& scene, std::span<const std::int64_t> xyz,
                                    std::optional<std::uint32_t> level, std::span<Rgb8> colors,
                                    std::span<std::uint8_t> occupied);
// The same for 32-bit coordinates.
Result<std::uint64_t> lookup_colors(const Scene& scene, std::span<const std::int32_t> xyz,
                                    std::optional<std::uint32_t> level, std::span<Rgb8> colors,
                                    std::span<std::uint8_t> occupied);

// Every voxel of a Scene with its color, in increasing Morton order (the order of
// Dag::for_each_voxel and Scene::voxels()), a piece at a time. Holds a reference to the scene,
// which must outlive it, an O(L) traversal stack and, for mips scenes, a slot buffer of the
// largest piece asked for. Walks the DAG through the CountsView / PrefixView of dag_view.hpp.
// O(1) construction.
class VoxelCursor {
 public:
  explicit VoxelCursor(const Scene& scene);

  // Writes the next min(max, remaining()) voxels: their coordinates into `xyz` (x, y, z per voxel)
  // and colors into `colors`, and returns how many (0 once every voxel was handed out). Either
  // span may be empty to skip that output (no color is decoded then); a non-empty `xyz` must
  // hold 3 * max values and a non-empty `colors` max. Cost O(voxels written + nodes passed);
  // colors are decoded with ColorDecoder::decode over the piece's slot range (leaf colors: the
  // piece's slots are consecutive). Precondition (asserted): the span sizes above.
  std::size_t next(std::size_t max, std::span<std::uint32_t> xyz, std::span<Rgb8> colors);

  // Voxels handed out so far and still to come.
  std::uint64_t position() const { return done_; }
  std::uint64_t remaining() const { return total_ - done_; }

 private:
  struct Frame {
    NodeRef node;                 // CountsView / PrefixView handle
    std::uint32_t depth = 0;      // level of the node
    std::uint64_t prefix = 0;     // Morton code of the node's cell at its level
    std::uint32_t remaining = 0;  // child mask bits not yet visited
  };
  template <class View>
  std::size_t walk(const View& view, std::size_t max, std::uint32_t* xyz, std::uint64_t* slots);

  const Scene* scene_;
  std::uint64_t total_ = 0, done_ = 0;
  std::vector<Frame> stack_;
  bool started_ = false;
  // The brick being handed out: voxel bits not yet written, its first voxel's coordinates, the
  // next color slot and the 2x2x2 sub-cube of the last voxel written (8: none yet).
  std::uint64_t brick_bits_ = 0;
  std::uint32_t brick_xyz_[3] = {0, 0, 0};
  std::uint64_t slot_ = 0;
  std::uint32_t brick_sub_ = 8;
  std::vector<std::uint64_t> slots_;  // slots of the current piece (mips scenes)
  std::vector<Rgb8> range_;           // decoded slot range of the current piece (mips scenes)
};

}  // namespace voxdag
