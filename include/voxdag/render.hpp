// voxdag/render.hpp — CPU ray caster for colored DAGs: traversal, shading, the tiled render loop.
//
// World space is voxel space (see camera.hpp, which also holds Ray and the cameras; PNG output is
// in png.hpp, the up axis of META in up_axis.hpp).
//
// The caster is a template over the DagView concept of dag_view.hpp (DESIGN.md practice 9): a
// per-ray walk in the style of Laine & Karras 2010 ("Efficient Sparse Voxel Octrees") that
//   - clips the ray against the root cube with a slab test,
//   - works in mirrored coordinates (octant mirroring: the ray goes towards + on every axis),
//   - visits only the cells the ray passes through, front to back: descending picks the child
//     holding the entry point, moving on steps the axis of the nearest far plane, and leaving a
//     node jumps to the ancestor named by the highest changed bit of the integer cell position
//     (no stack walk; a frame per level holds the node, its mask and three far planes),
//   - skips empty children with the 8-bit child mask, and walks the 4x4x4 bricks as two more
//     levels of the same loop (sub-cube masks from the 64-bit mask, no memory access),
//   - sums the color slot along the path only at a hit (both index variants, leaf colors and
//     mips),
//   - optionally stops at nodes whose projected size is below a pixel threshold (LOD, mips only).
// The color of a hit is decoded once through ColorDecoder::at. render() spreads 16x16 tiles over
// the cores with TBB.
//
// Ray convention (shared with the tests' brute-force reference): direction components whose
// magnitude is below 1e-30 (zero included) are replaced by +/-1e-30, so a ray never divides by
// zero and a ray lying exactly in a cell face plane belongs to the cells on the positive side.
// A ray hits a box when max(tnear, 0) < tfar: it must pass through a piece of positive length,
// so touching an edge or a corner, or leaving a face at t = 0, is no hit.
//
// Thread safety: every function here is reentrant; views are immutable.
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "voxdag/camera.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/dag.hpp"
#include "voxdag/dag_view.hpp"
#include "voxdag/error.hpp"
#include "voxdag/packed_dag.hpp"
#include "voxdag/srgb.hpp"

namespace voxdag {

// ---------------------------------------------------------------------------------------------
// Rays and hits.

// A ray prepared for slab tests (see the ray convention at the top).
struct RaySetup {
  Vec3 origin{}, inv{};      // inv[a] = 1 / dir[a] after the tiny-component replacement
  std::uint32_t octant = 0;  // bit a set when dir[a] < 0
};

// Prepares `ray` for slab tests. O(1).
inline RaySetup make_ray_setup(const Ray& ray) {
  RaySetup s;
  s.origin = ray.origin;
  for (int a = 0; a < 3; ++a) {
    double d = ray.dir[a];
    if (!(std::abs(d) >= 1e-30)) d = std::signbit(d) && d != 0 ? -1e-30 : 1e-30;
    s.inv[a] = 1.0 / d;
    if (d < 0) s.octant |= 1u << a;
  }
  return s;
}

// Slab test of the box [lo, lo + size]^3 (integer corner). Writes the raw entry and exit ray
// parameters (the ray hits when max(tnear, 0) < tfar) and the entry axis (the axis whose plane
// gives tnear). O(1). The traversal uses the same arithmetic through plane tables.
inline void slab_test(const RaySetup& s, std::uint32_t x, std::uint32_t y, std::uint32_t z,
                      std::uint32_t size, double& tnear, double& tfar, std::uint32_t& axis) {
  const std::uint32_t lo[3] = {x, y, z};
  tnear = -INFINITY;
  tfar = INFINITY;
  axis = 0;
  for (std::uint32_t a = 0; a < 3; ++a) {
    const double t0 = (static_cast<double>(lo[a]) - s.origin[a]) * s.inv[a];
    const double t1 = (static_cast<double>(lo[a] + size) - s.origin[a]) * s.inv[a];
    const double tn = t0 < t1 ? t0 : t1, tf = t0 < t1 ? t1 : t0;
    if (tn > tnear) {
      tnear = tn;
      axis = a;
    }
    if (tf < tfar) tfar = tf;
  }
}

// What a ray hit. For a voxel hit level == levels and (x, y, z) is the voxel; for an LOD hit
// level < levels and (x, y, z) is the node cell's first voxel (cell size 2^(levels - level)).
struct RayHit {
  bool hit = false;
  std::uint8_t axis = 0;   // axis of the face the ray entered the cell through (0 x, 1 y, 2 z)
  std::int8_t normal = 0;  // outward normal of that face along `axis`: -1 or +1
  std::uint8_t level = 0;  // tree level of the hit cell
  std::uint32_t x = 0, y = 0, z = 0;
  double t = 0;            // ray parameter of the hit, max(tnear, 0)
  std::uint64_t slot = 0;  // color slot of the hit cell
};

// Options of one traversal.
struct TraceOptions {
  // LOD: stop at a node of cell size s (voxels) when s < lod_per_t * t, t the node's entry
  // parameter. 0 disables LOD. Only used when the view has mips. For a pinhole camera with unit
  // ray directions, lod_per_t = P * 2 * tan(fov/2) / height stops below P pixels.
  double lod_per_t = 0;
  // Range: cells entered at or after t_max (ray parameter) are not hit; the traversal stops at
  // the first cell it would enter there. INFINITY: the whole ray. Shadow and AO rays use it.
  double t_max = INFINITY;
  // Safe start (beam.hpp's pre-pass gives one for primary rays): a ray parameter before which
  // the ray enters no cell where the walk from the root entry would stop (an occupied voxel or,
  // with LOD, an occupied node below the LOD threshold), or enters only the one it also leaves
  // after t_start. The walk starts at max(root entry, t_start) instead of the root entry, which
  // gives the same hit (every field) when that promise holds; with LOD the cells holding the
  // start point are tested at their own entry parameters, as the walk from the root entry tests
  // them. Meant for t_max = INFINITY. 0: from the root entry.
  double t_start = 0;
};

// A path of nodes where walks may begin instead of the root (beam.hpp's pre-pass gives one per
// pixel block): the nodes and masks from the root down to a node of depth `depth`. A walk given
// one begins in the deepest node of the path whose cell holds the point where it starts
// (max(root entry, t_start)): the common high bits of that point's voxel and the path's corner
// name it, and the walk's own plane tests confirm it (else the node above it is tried, then the
// root); with LOD the node must also be above the LOD threshold there. The ancestors' frames come
// from the path. Either way the hit is the same in every field. depth 0 is the root alone;
// depth <= levels - 2 (the node of depth levels - 2 is a brick, whose mask here is that of its
// sub-cubes).
//
// trace_ray also writes one (its `path` argument) at each hit: the path of the hit cell, for the
// secondary rays leaving the hit, with the color slot bases of its nodes (`slot`, down to
// `slot_depth`), which the next hit's slot sum reuses for the levels the two paths share.
template <class Node>
struct StartNode {
  std::uint32_t depth = 0;           // of the deepest node
  std::uint32_t lo[3] = {0, 0, 0};   // real corner of its cell, voxels (size 2^(levels - depth))
  Node node[kMaxLevels]{};           // node[d]: the node of depth d on the path, d <= depth
  std::uint32_t mask[kMaxLevels]{};  // its 8-bit child mask (a brick: of its non-empty sub-cubes)
  std::uint64_t brick = 0;           // the brick mask when depth == levels - 2
  // slot[d] for d <= slot_depth (<= depth): the color slot sum of the levels above node d, i.e.
  // with mips node d's own slot, without the slot of its first voxel. slot[0] is 0; paths built
  // by hand leave slot_depth at 0.
  std::uint32_t slot_depth = 0;
  std::uint64_t slot[kMaxLevels]{};
};

namespace render_detail {

// The traversal works in mirrored coordinates (octant mirroring): along every axis the ray goes
// towards +. Mirrored coordinate c of axis a is the real coordinate c when dir[a] >= 0 and N - c
// when dir[a] < 0, so a cell's mirrored corner is the face the ray enters first, child bit a
// set means the far half along the ray, and the real child index is m ^ octant. plane() gives
// the ray parameter at the face plane of mirrored coordinate c with the expression of
// slab_test on the real coordinate, so every t agrees with a slab test of the cell bit for bit.
struct MirroredPlanes {
  double origin[3], inv[3];
  std::uint32_t flip[3];  // all ones on mirrored axes (dir[a] < 0), else 0
  std::uint32_t bias[3];  // N + 1 on mirrored axes, else 0: real = (c ^ flip) + bias

  MirroredPlanes(const RaySetup& s, std::uint32_t n) {
    for (std::uint32_t a = 0; a < 3; ++a) {
      origin[a] = s.origin[a];
      inv[a] = s.inv[a];
      const bool mirrored = (s.octant >> a) & 1;
      flip[a] = mirrored ? ~0u : 0u;
      bias[a] = mirrored ? n + 1 : 0u;
    }
  }
  // Real coordinate of mirrored coordinate c on axis a (c <= N). O(1).
  std::uint32_t real(std::uint32_t a, std::uint32_t c) const { return (c ^ flip[a]) + bias[a]; }
  // Ray parameter at the plane of mirrored coordinate c on axis a. O(1).
  double plane(std::uint32_t a, std::uint32_t c) const {
    return (static_cast<double>(real(a, c)) - origin[a]) * inv[a];
  }
  // Real low corner on axis a of the cell of mirrored corner c and size `size`. O(1).
  std::uint32_t low_corner(std::uint32_t a, std::uint32_t c, std::uint32_t size) const {
    return real(a, c + (size & flip[a]));
  }
};

// Entry of the cell whose near planes (in ray order) are `near`: max(tnear, 0) and the entry
// axis (the first axis of the largest near parameter), as slab_test. O(1).
inline double cell_entry(const double (&near)[3], std::uint32_t& axis) {
  double t = near[0];
  axis = 0;
  if (near[1] > t) t = near[1], axis = 1;
  if (near[2] > t) t = near[2], axis = 2;
  return t < 0 ? 0 : t;
}

// The 8-bit mask of the non-empty 2x2x2 sub-cubes (bytes) of a brick mask. O(1): the bytes are
// folded to their low bit and gathered by one multiplication.
constexpr std::uint32_t brick_sub_cube_mask(std::uint64_t brick) {
  std::uint64_t f = brick | brick >> 4;
  f |= f >> 2;
  f |= f >> 1;
  f &= 0x0101010101010101ull;
  return static_cast<std::uint32_t>((f * 0x0102040810204080ull) >> 56);
}
static_assert(brick_sub_cube_mask(0) == 0 && brick_sub_cube_mask(0x80) == 1 &&
              brick_sub_cube_mask(0x0100) == 2 && brick_sub_cube_mask(1ull << 63) == 0x80 &&
              brick_sub_cube_mask(~0ull) == 0xff);

// Slots of the 2x2x2 sub-cubes before sub-cube sc of a brick with colors at all levels, plus
// the brick's own slot. O(1) (a mask of the non-empty sub-cubes and two popcounts).
inline std::uint64_t mip_sub_base(std::uint64_t mask, std::uint32_t sc) {
  const std::uint64_t before = sc ? mask & ((1ull << (8 * sc)) - 1) : 0;
  return 1 + static_cast<std::uint64_t>(std::popcount(brick_sub_cube_mask(before))) +
         static_cast<std::uint64_t>(std::popcount(before));
}

// One frame of the walk per level: the node, its 8-bit mask (for the brick: of its non-empty
// sub-cubes; for a sub-cube: its byte of the brick mask) and the far planes of its child on the
// current path.
template <class Node>
struct WalkFrame {
  Node node;
  std::uint32_t mask = 0;
  double far[3];
};

// Storage for the frames, left uninitialized: a frame is written before it is read.
template <class Node>
union WalkSlot {
  WalkFrame<Node> f;
  WalkSlot() {}
};

// The cell a walk stopped at (a voxel, or an LOD node), for hit_at.
struct WalkStop {
  std::uint32_t pos[3];  // mirrored corner
  std::uint32_t scale;   // the cell's size is 2^scale
  std::uint32_t depth;   // depth of the node holding it (its frame is written)
  std::uint32_t child;   // the cell's real child index in that node
  std::uint64_t brick;   // the brick mask on the path (scale <= 1)
  double t;              // entry parameter along the walk
  std::uint32_t axis;    // entry axis along the walk
};

// The RayHit of the cell where a walk stopped: its real corner and level; t and entry axis along
// the walk for inner nodes and bricks, from the cell's own box test for sub-cubes and voxels (as
// for a ray starting inside them); the color slot summed along the path (mips + slots_before per
// inner level, the child's rank read from the frame's mask), then inside the brick. With `path`
// (a path of the same view: the previous hit's, or any StartNode), the levels above the deepest
// node of `path` whose cell holds the hit cell and whose slot base it knows are not summed again
// (their sum is path->slot there), and `path` becomes the hit cell's path (StartNode: down to its
// node or brick, with the slot bases). O(L) plus the view's slots_before below the shared levels.
template <DagView V>
RayHit hit_at(const V& v, const MirroredPlanes& planes, const WalkSlot<typename V::Node>* stack,
              const WalkStop& at, std::uint32_t levels, std::uint32_t oct,
              StartNode<typename V::Node>* path) {
  const std::uint32_t size = 1u << at.scale;
  RayHit h{.hit = true,
           .axis = static_cast<std::uint8_t>(at.axis),
           .level = static_cast<std::uint8_t>(levels - at.scale),
           .x = planes.low_corner(0, at.pos[0], size),
           .y = planes.low_corner(1, at.pos[1], size),
           .z = planes.low_corner(2, at.pos[2], size),
           .t = at.t};
  if (at.scale <= 1) {
    double near[3];
    for (std::uint32_t a = 0; a < 3; ++a) near[a] = planes.plane(a, at.pos[a]);
    std::uint32_t axis;
    h.t = cell_entry(near, axis);
    h.axis = static_cast<std::uint8_t>(axis);
  }
  // The inner levels of the path: down to the cell's own node, or to the brick's parent. Those
  // above the deepest node that `path` shares with this one are known.
  const std::uint64_t mip = v.mips() ? 1 : 0;
  const std::uint32_t inner = at.scale >= 2 ? at.depth + 1 : levels - 2;
  const std::uint32_t corner[3] = {h.x, h.y, h.z};
  std::uint32_t shared = 0;
  if (path) {
    shared = std::min(path->slot_depth, inner);
    for (std::uint32_t a = 0; a < 3; ++a) {
      shared = std::min(
          shared, levels - static_cast<std::uint32_t>(std::bit_width(corner[a] ^ path->lo[a])));
    }
  }
  std::uint64_t slot = path ? path->slot[shared] : 0;
  for (std::uint32_t d = shared; d < inner; ++d) {
    const std::uint32_t bit = levels - 1 - d;
    const std::uint32_t c =
        (((at.pos[0] >> bit) & 1) | ((at.pos[1] >> bit) & 1) << 1 | ((at.pos[2] >> bit) & 1) << 2) ^
        oct;
    const WalkFrame<typename V::Node>& f = stack[d].f;
    slot += mip + v.slots_before(f.node, d, node_layout::child_rank(f.mask, c));
    if (path) path->slot[d + 1] = slot;
  }
  if (path) {
    // The hit cell's path: the nodes and masks of the frames (all written; those above `shared`
    // are already the path's), its corner, the brick mask at the brick's depth.
    const std::uint32_t pd = std::min(at.depth, levels - 2);
    path->depth = pd;
    path->slot_depth = std::min(inner, pd);
    for (std::uint32_t k = shared; k <= pd; ++k) {
      path->node[k] = stack[k].f.node;
      path->mask[k] = stack[k].f.mask;
    }
    path->brick = pd == levels - 2 ? at.brick : 0;
    const std::uint32_t node_size = 1u << (levels - pd);
    for (std::uint32_t a = 0; a < 3; ++a) path->lo[a] = corner[a] & ~(node_size - 1);
  }
  if (at.scale == 1) {
    slot += mip_sub_base(at.brick, at.child);
  } else if (at.scale == 0) {
    const std::uint32_t sc =
        (((at.pos[0] >> 1) & 1) | ((at.pos[1] >> 1) & 1) << 1 | ((at.pos[2] >> 1) & 1) << 2) ^ oct;
    const std::uint32_t local = 8 * sc + at.child;  // Morton index inside the brick
    if (v.mips()) {
      const auto sub = static_cast<std::uint32_t>(at.brick >> (8 * sc)) & 0xff;
      slot += mip_sub_base(at.brick, sc) + 1 +
              static_cast<std::uint64_t>(std::popcount(sub & ((1u << at.child) - 1)));
    } else {
      slot += static_cast<std::uint64_t>(std::popcount(at.brick & ((1ull << local) - 1)));
    }
  }
  h.slot = slot;
  h.normal = (oct >> h.axis) & 1 ? 1 : -1;
  return h;
}

// The traversal of trace_ray (see there), with LOD compiled in or out (kLod == lod > 0, so rays
// without LOD carry no per-node LOD test) and, for kAnyHit, no slot sum and no hit cell test:
// only RayHit::hit is meaningful then.
//
// One loop walks an implicit octree of L levels: inner nodes come from the view, the node of
// level L-2 is a brick whose children are its 2x2x2 sub-cubes (one mask byte each), and their
// children are voxels. The state is the current node (handle and 8-bit mask, at `depth`) and
// its current child: mirrored corner `pos` (size 2^scale), mirrored index `m`, entry parameter
// `t` and entry axis, and the ray parameters `far` of its three far planes. Each step either
// descends into the child (it is occupied and the ray spends positive length in it: three
// middle planes give the grandchild holding the entry point) or moves to the next cell along
// the ray (the axis of the nearest far plane, lowest axis on ties; one new plane). Leaving a
// node needs no stack walk: the highest bit that changes in the stepped coordinate names the
// ancestor whose child the new cell is (Laine & Karras 2010), and that ancestor's frame holds
// its handle, mask and the far planes of its child, of which only the stepped one changes.
// Frames are written on the way down only. Every t is a plane() value and every tie is broken
// as in a walk of the children in ray order with equal t in axis order, so the visited cells,
// the hit and its t are those of a per-node child cursor. The hit itself is built after the
// loop (hit_at), so nothing in the loop has its address taken.
//
// A start (t_start > root entry) descends to the cell holding the start point with the same
// middle-plane rule; planes are monotone in the coordinate, so that cell is the one the walk
// from the root entry reaches, with the same far planes. A start node (`start`) skips that
// descent down to its depth: its cell holds the start point when its near planes are at or
// before t and its far planes after (the descent's binary choices), and the ancestors' frames
// get their node and mask from the path; their far planes are a function of `pos` (the far face
// of the child on the path) and are computed when the walk first leaves to them (`lazy`: the
// frames below that depth hold no far planes). With LOD, the cells holding the start point
// (`chain`, until the first step) are tested at their own entry parameter, max(0, their near
// planes), which is the walk's t there when it comes from the root entry.
template <bool kLod, bool kAnyHit, DagView V>
RayHit trace_ray_impl(const V& v, const RaySetup& s, double lod, double t_max, double t_start = 0,
                      const StartNode<typename V::Node>* start = nullptr,
                      StartNode<typename V::Node>* path = nullptr) {
  using Node = typename V::Node;
  const std::uint32_t levels = v.levels();
  const std::uint32_t n = 1u << levels;
  const std::uint32_t oct = s.octant;
  const MirroredPlanes planes(s, n);

  // Root clip: near planes at mirrored 0, far planes at N.
  double far[3];
  double t;
  std::uint32_t axis;
  {
    double near[3];
    for (std::uint32_t a = 0; a < 3; ++a) {
      near[a] = planes.plane(a, 0);
      far[a] = planes.plane(a, n);
    }
    t = cell_entry(near, axis);
  }
  const double t_root_exit = std::min(far[0], std::min(far[1], far[2]));
  if (!(t < t_root_exit)) return RayHit{};
  if (t >= t_max) return RayHit{};
  if constexpr (kLod) {
    if (static_cast<double>(n) < lod * t) {
      if (path) {  // the whole grid's path: the root
        *path = StartNode<Node>{};
        path->node[0] = v.root();
        if (levels == 2) {
          path->brick = v.brick(path->node[0]);
          path->mask[0] = brick_sub_cube_mask(path->brick);
        } else {
          path->mask[0] = v.child_mask(path->node[0]);
        }
      }
      return RayHit{.hit = true,
                    .axis = static_cast<std::uint8_t>(axis),
                    .normal = static_cast<std::int8_t>((oct >> axis) & 1 ? 1 : -1),
                    .t = t};
    }
  }
  // A safe start: the descent below picks the cell holding t_start, as the walk from the root
  // entry would reach it; only the entry t and axis of that first cell differ, and a voxel hit
  // takes both from its own box test (an LOD hit from the chain's own entry test).
  [[maybe_unused]] bool chain = false;
  if (t_start > t) {
    t = t_start;
    if (!(t < t_root_exit)) return RayHit{};
    if (t >= t_max) return RayHit{};
    chain = true;
  }

  WalkSlot<Node> stack[kMaxLevels];
  std::uint32_t depth = 0;
  std::uint32_t scale = levels - 1;  // the current child's size is 2^scale
  std::uint32_t lazy = 0;            // frames below this depth hold no far planes
  Node node = v.root();
  std::uint64_t brick = 0;  // the brick of the current path (depth >= levels - 2)
  std::uint32_t mask = 0;
  std::uint32_t pos[3] = {0, 0, 0};
  bool handed = false;
  if (start && start->depth > 0) {
    // The deepest node of the path that may hold the start point: the common high bits of its
    // voxel (rounded; clamped to the grid) and the path's corner.
    std::uint32_t d = start->depth;
    for (std::uint32_t a = 0; a < 3; ++a) {
      const double x = s.origin[a] + t / s.inv[a];
      const std::uint32_t q = x >= 0 ? static_cast<std::uint32_t>(std::min(x, n - 1.0)) : 0u;
      d = std::min(d, levels - static_cast<std::uint32_t>(std::bit_width(q ^ start->lo[a])));
    }
    // Its cell, mirrored, or the one above it (the rounding may have picked a neighbour): does
    // it hold the start point by the walk's plane tests (and, with LOD, is it above the
    // threshold at its entry)?
    for (std::uint32_t tries = 0; tries < 2 && d > 0 && !handed; ++tries, --d) {
      const std::uint32_t size = 1u << (levels - d);
      std::uint32_t c[3];
      double near[3], far_s[3];
      bool inside = true;
      for (std::uint32_t a = 0; a < 3; ++a) {
        const std::uint32_t lo = start->lo[a] & ~(size - 1);
        c[a] = planes.flip[a] ? n - lo - size : lo;
        near[a] = planes.plane(a, c[a]);
        far_s[a] = planes.plane(a, c[a] + size);
        inside &= near[a] <= t && t < far_s[a];
      }
      if constexpr (kLod) {
        std::uint32_t entry_axis;
        if (inside) inside = !(static_cast<double>(size) < lod * cell_entry(near, entry_axis));
      }
      if (!inside) continue;
      for (std::uint32_t k = 0; k < d; ++k) {
        std::construct_at(
            &stack[k].f,
            WalkFrame<Node>{.node = start->node[k], .mask = start->mask[k], .far = {}});
      }
      depth = lazy = d;
      scale = levels - 1 - d;
      node = start->node[d];
      mask = start->mask[d];
      if (d == levels - 2) brick = start->brick;
      for (std::uint32_t a = 0; a < 3; ++a) {
        pos[a] = c[a];
        far[a] = far_s[a];
      }
      handed = true;
    }
  }
  if (!handed) {
    if (levels == 2) {
      brick = v.brick(node);
      mask = brick_sub_cube_mask(brick);
    } else {
      mask = v.child_mask(node);
    }
  }
  std::uint32_t m = 0;
  // Enters the current cell at t: the child holding the entry point is the far half of every
  // axis whose middle plane lies at or before t (its far plane stays); else the middle plane
  // becomes the far plane.
  // The loops over the three axes here and on the way out are unrolled (GCC 12 at -O2 does not)
  // and the choice is a mask, not a branch: which half holds the entry point is data.
  auto enter_child = [&]() {
    const std::uint32_t half = 1u << scale;
    m = 0;
#pragma GCC unroll 3
    for (std::uint32_t a = 0; a < 3; ++a) {
      const double middle = planes.plane(a, pos[a] + half);
      const std::uint32_t past = middle <= t;
      pos[a] += half & (0u - past);
      far[a] = past ? far[a] : middle;
      m |= past << a;
    }
  };
  enter_child();

  std::uint32_t c;
  for (;;) {
    // The current child's exit: its nearest far plane (equal t: the lowest axis).
    double t_exit = far[0];
    std::uint32_t exit_axis = 0;
    if (far[1] < t_exit) t_exit = far[1], exit_axis = 1;
    if (far[2] < t_exit) t_exit = far[2], exit_axis = 2;
    c = m ^ oct;
    if (((mask >> c) & 1) && t < t_exit) {
      // Occupied, and the ray spends positive length in it.
      if (t >= t_max) return RayHit{};  // cells come in increasing t: none left in range
      if constexpr (kLod) {
        if (scale >= 1) {
          double t_lod = t;  // the walk's t from the root entry: the cell's own entry in the chain
          std::uint32_t axis_lod = axis;
          if (chain) {
            double near[3];
            for (std::uint32_t a = 0; a < 3; ++a) near[a] = planes.plane(a, pos[a]);
            t_lod = cell_entry(near, axis_lod);
          }
          if (static_cast<double>(1u << scale) < lod * t_lod) {
            t = t_lod;
            axis = axis_lod;
            break;
          }
        }
      }
      if (scale == 0) break;  // a voxel
      // Descend.
      std::construct_at(
          &stack[depth].f,
          WalkFrame<Node>{.node = node, .mask = mask, .far = {far[0], far[1], far[2]}});
      if (scale >= 2) {  // an inner node, or (scale 2) a brick
        node = v.child_at(node, mask, c);
        if (scale == 2) {
          brick = v.brick(node);
          mask = brick_sub_cube_mask(brick);
        } else {
          mask = v.child_mask(node);
        }
      } else {  // a sub-cube of the brick
        mask = static_cast<std::uint32_t>(brick >> (8 * c)) & 0xff;
      }
      ++depth;
      --scale;
      enter_child();
      continue;
    }
    if (t_exit >= t_max) return RayHit{};  // the next cell starts past the range
    const std::uint32_t size = 1u << scale;
    if ((m >> exit_axis) & 1) {
      // Leaving the node: the highest changed bit of the stepped coordinate names the ancestor.
      const std::uint32_t next = pos[exit_axis] + size;
      const auto top = static_cast<std::uint32_t>(std::bit_width(pos[exit_axis] ^ next)) - 1;
      if (top >= levels) return RayHit{};  // left the grid
      scale = top;
      depth = levels - 1 - top;
      const WalkFrame<Node>& f = stack[depth].f;
      node = f.node;
      mask = f.mask;
      const std::uint32_t keep = ~((1u << top) - 1);
      pos[exit_axis] = next;
      m = 0;
#pragma GCC unroll 3
      for (std::uint32_t a = 0; a < 3; ++a) {
        pos[a] &= keep;
        m |= ((pos[a] >> top) & 1) << a;
      }
      if (depth < lazy) {  // a frame of the start node's path: far planes from the position
        for (std::uint32_t a = 0; a < 3; ++a) far[a] = planes.plane(a, pos[a] + (1u << top));
        lazy = depth;
      } else {
#pragma GCC unroll 3
        for (std::uint32_t a = 0; a < 3; ++a) far[a] = f.far[a];
        far[exit_axis] = planes.plane(exit_axis, next + (1u << top));
      }
    } else {
      pos[exit_axis] += size;
      m |= 1u << exit_axis;
      far[exit_axis] = planes.plane(exit_axis, pos[exit_axis] + size);
    }
    t = t_exit;
    axis = exit_axis;
    if constexpr (kLod) chain = false;
  }
  if constexpr (kAnyHit) return RayHit{.hit = true};
  std::construct_at(&stack[depth].f, WalkFrame<Node>{.node = node, .mask = mask, .far = {}});
  const WalkStop at{.pos = {pos[0], pos[1], pos[2]},
                    .scale = scale,
                    .depth = depth,
                    .child = c,
                    .brick = brick,
                    .t = t,
                    .axis = axis};
  return hit_at(v, planes, stack, at, levels, oct, path);
}

}  // namespace render_detail

// Casts one ray through the DAG and returns the nearest hit (ties between cells entered at the
// same t are broken by the visiting order: the children of a node in ray order, equal t in axis
// order). The walk (render_detail::trace_ray_impl) visits only the cells the ray passes through,
// front to back, in mirrored coordinates (octant mirroring): empty children cost a mask test,
// moving to the next cell one plane, descending three, and leaving a node goes straight to the
// right ancestor by the highest changed bit of the integer cell position, so the stack is only
// written on the way down (one frame per level: node handle, mask, three far planes). The color
// slot is summed along the path only once a hit is found (counts variant: with sibling loops),
// so missed subtrees cost nothing. Every t is the slab_test expression of its plane, so the hit
// t equals a slab test of the hit cell bit for bit. O(L) frames on the C++ stack, no
// allocation; cost proportional to the cells the ray visits. `start` (optional, beam.hpp's
// pre-pass gives one per pixel block): a node of the same view to begin in, see StartNode; it
// changes no field of the hit. `path` (optional, in and out): a path of the same view (a
// previous hit's, or a default StartNode); at a hit it becomes the path of the hit cell down to
// its node or brick (depth min(node depth, levels - 2)) with the slot bases of its nodes, for the
// secondary rays leaving the hit (occluded_ray's `start`) and for the next hit: the slot sum of
// this hit skips the levels it shares with the given path (neighbouring pixels' hits share most
// of theirs). Unchanged at a miss. It changes no field of the hit. O(L) more at a hit.
template <DagView V>
RayHit trace_ray(const V& v, const Ray& ray, const TraceOptions& opt = {},
                 const StartNode<typename V::Node>* start = nullptr,
                 StartNode<typename V::Node>* path = nullptr) {
  if (v.empty()) return RayHit{};
  const RaySetup s = make_ray_setup(ray);
  const double lod = v.mips() ? opt.lod_per_t : 0;
  if (lod > 0) {
    return render_detail::trace_ray_impl<true, false>(v, s, lod, opt.t_max, opt.t_start, start,
                                                      path);
  }
  return render_detail::trace_ray_impl<false, false>(v, s, 0, opt.t_max, opt.t_start, start, path);
}

// Casts one ray through `dag`, dispatching on its index variant. See trace_ray above.
RayHit trace_dag(const Dag& dag, const Ray& ray, const TraceOptions& opt = {});

// Any-hit query for shadow and AO rays: whether the ray passes through an occupied cell (a
// voxel, or an LOD node when opt.lod_per_t > 0) entered before t_max, by the same rules as
// trace_ray (it is trace_ray(...).hit): the same walk, which stops at the first occupied cell
// without summing its slot, and gives up as soon as the next cell starts at or after t_max.
// Same cost bounds, no allocation. `start` (optional): a node to begin in, as for trace_ray; the
// path trace_ray gives of a primary hit suits the secondary rays leaving that hit (their origin
// lies in or next to the hit's brick), which then skip the descent from the root; it changes no
// answer.
template <DagView V>
bool occluded_ray(const V& v, const Ray& ray, const TraceOptions& opt = {},
                  const StartNode<typename V::Node>* start = nullptr) {
  if (v.empty()) return false;
  const RaySetup s = make_ray_setup(ray);
  const double lod = v.mips() ? opt.lod_per_t : 0;
  if (lod > 0) {
    return render_detail::trace_ray_impl<true, true>(v, s, lod, opt.t_max, opt.t_start, start).hit;
  }
  return render_detail::trace_ray_impl<false, true>(v, s, 0, opt.t_max, opt.t_start, start).hit;
}

// occluded_ray on `dag`, dispatching on its index variant.
bool occluded_dag(const Dag& dag, const Ray& ray, const TraceOptions& opt = {});

// ---------------------------------------------------------------------------------------------
// Images: shading and the tiled render loop (cameras in camera.hpp, PNG output in png.hpp).

// Shading: albedo x (ambient x ao + (1 - ambient) x Lambert x light) in linear light, with the
// fixed light direction below (given for z up, rotated to `up_axis` like the views of
// auto_camera) and the hit face's axis normal. `light` is 1 when the light is visible from the hit
// (0 in a hard shadow), `ao` the share of unoccluded ambient-occlusion rays (1 without AO). O(1).
inline constexpr Vec3 kLightDir{0.3, -0.5, 0.8};  // towards the light, normalized when used
inline constexpr double kAmbient = 0.3;
Rgb8 shade(Rgb8 albedo, std::uint32_t axis, int normal, std::uint32_t up_axis = 2, double light = 1,
           double ao = 1);

// The unit direction towards the light for a scene with `up_axis` (0 x, 1 y, 2 z). O(1).
Vec3 light_direction(std::uint32_t up_axis);

// Secondary rays (shadow, AO) of a hit start kFaceOffset voxels off the hit face:
// secondary_origin is the hit point ray.origin + hit.t * ray.dir with its coordinate along
// hit.axis moved to the face plane of the hit cell (a DAG of `levels` levels gives its size)
// plus hit.normal * kFaceOffset. O(1).
inline constexpr double kFaceOffset = 1e-3;
Vec3 secondary_origin(const Ray& ray, const RayHit& hit, std::uint32_t levels);

// AO ray j of n (unit, cosine-weighted around the hit face's normal) of sample `sample` of pixel
// (px, py): a stratified pattern (one ray per 1/n strip of cos^2 theta, a golden-ratio lattice in
// azimuth) shifted by a hash of the pixel and sample, so images are reproducible. O(1).
Vec3 ao_direction(const RayHit& hit, std::uint32_t px, std::uint32_t py, std::uint32_t sample,
                  std::uint32_t j, std::uint32_t n);

// The automatic AO range: 1/32 of the largest extent of `bounds`, at least 4 voxels. O(1).
double default_ao_range(const Bounds& bounds);

struct RenderSettings {
  std::uint32_t width = 1024, height = 768;  // each in [1, 16384]
  std::optional<Camera> camera;              // none: fit_camera(occupied_cells, view, fov)
  ViewName view = ViewName::kIso;
  std::uint32_t up_axis = 2;  // the scene's: automatic camera and light (0 x, 1 y, 2 z)
  double fov_deg = 50;        // used by the automatic camera
  double lod_pixels = 0;      // > 0: stop at nodes projecting below this many pixels (needs mips)
  std::uint32_t spp = 1;      // samples per pixel, [1, 256]; 1: the pixel center, else stratified
  bool shadows = false;       // hard shadows: one ray per lit hit towards the light
  std::uint32_t ao_rays = 0;  // ambient-occlusion rays per hit, [0, 256]; 0: no AO
  double ao_range = 0;        // their length in voxels; 0: automatic (see render), else > 0
  Rgb8 background{40, 44, 52};
  unsigned threads = 0;  // 0: all cores
  // Beam pre-pass (beam.hpp): blocks of beam_block x beam_block pixels share one coarse walk of
  // their cone, which gives their primary rays a safe start and a start node; the image is the
  // same. 0: off; at most 64. With LOD too.
  std::uint32_t beam_block = 8;
  // A DAG variant of the same voxels and color mode as `dag` (packed_dag.hpp: ssvdag, psvdag)
  // to trace instead of dag's own view; the image is the same. Null: trace dag.
  const PackedDag* geometry = nullptr;
};

struct RenderResult {
  std::uint32_t width = 0, height = 0;
  Camera camera;             // the camera used
  double ao_range = 0;       // the AO range used (voxels; 0 without AO)
  std::vector<RayHit> hits;  // per pixel, row-major from the top-left: the first sample's hit
  std::vector<Rgb8> albedo;  // decoded color of the first sample (background where no hit)
  std::vector<Rgb8> color;   // shaded color per pixel (mean of the samples in linear light)
  std::uint64_t primary_rays = 0, shadow_rays = 0, ao_rays = 0;  // rays traced
  double seconds = 0;                                            // wall time of tracing and shading
  std::uint64_t rays() const { return primary_rays + shadow_rays + ao_rays; }
  double mrays_per_second() const {  // all rays (primary, shadow and AO) per wall second
    return seconds > 0 ? static_cast<double>(rays()) / seconds / 1e6 : 0;
  }
};

// Renders `dag` with colors from `colors` (one color per slot: colors.size() must equal
// dag.slot_count()). Tiles of 16x16 pixels run in parallel on `threads` threads.
//   - spp samples per pixel: spp = 1 traces the pixel center; more are stratified inside the pixel
//     (render_sampling::stratified, shifted per pixel by a hash) and averaged in linear light.
//   - shadows: from each hit whose face is turned to the light, a ray from just off the face
//     (secondary_origin) towards light_direction(up_axis); if it meets a voxel the Lambert term
//     is 0.
//   - ao_rays = N: N cosine-weighted rays per hit around the face normal, stratified and
//     deterministic per pixel and sample (ao_direction), of length ao_range (0:
//     default_ao_range of the occupied bounds); the ambient term is scaled by the share that
//     escape.
// The primary rays of each beam_block x beam_block pixel block start at the block's beam
// distance and start node (beam.hpp: one best-first walk of the block's cone, with LOD stopping
// where a ray may stop), which changes no hit.
// With settings.geometry the rays are traced through that variant's view (kInvalidArgument when
// its voxel count, slot count, levels or color mode differ from dag's). Secondary rays use
// occluded_ray without LOD, starting in their hit's node path (trace_ray's `path`, which each
// tile also carries from pixel to pixel for the slot sums). Everything is deterministic: the same
// settings give the same image on any number of threads. Allocates 38 bytes per pixel. Cost per
// pixel: spp x (1 + shadows + ao_rays) traversals. Errors: kInvalidArgument for a bad size,
// camera, spp, AO count or range, or LOD without mips; kCorrupt when the decoder's size differs
// from the slot count.
Result<RenderResult> render(const Dag& dag, const ColorDecoder& colors,
                            const RenderSettings& settings);

}  // namespace voxdag
