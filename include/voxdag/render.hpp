// voxdag/render.hpp — CPU ray caster for colored DAGs: traversal, shading, the tiled render loop.
//
// World space is voxel space (see camera.hpp, which also holds Ray and the cameras; PNG output is
// in png.hpp, the up axis of META in up_axis.hpp).
//
// The caster is a template over the DagView concept of dag_view.hpp (DESIGN.md practice 9): a
// per-ray stack
// traversal (Laine & Karras 2010, Kämpe et al. 2013 style) that
//   - clips the ray against the root cube with a slab test,
//   - visits only the children the ray passes through, front to back: the child holding the
//     entry point (its bits mirrored by the ray octant), then one per middle plane crossed,
//   - skips empty children with the 8-bit child mask,
//   - tests the 4x4x4 bricks sub-cube by sub-cube and voxel by voxel with the 64-bit mask, in
//     the mirrored order c = i ^ octant,
//   - accumulates the color slot on the way down (both index variants, leaf colors and mips),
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

#include <bit>
#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

#include "voxdag/camera.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/srgb.hpp"
#include "voxdag/dag.hpp"
#include "voxdag/dag_view.hpp"
#include "voxdag/error.hpp"
#include "voxdag/packed_dag.hpp"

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
};

namespace render_detail {

// Ray parameters at the axis planes of a cell: p[a][k] = t where the ray crosses coordinate
// lo[a] + k * step. Computed with the same expression as slab_test, so results agree bit for bit.
inline double plane_t(const RaySetup& s, std::uint32_t a, std::uint32_t coord) {
  return (static_cast<double>(coord) - s.origin[a]) * s.inv[a];
}

// Plane tables are kept in ray order ("octant mirroring"): row a of a table lists the ray
// parameters of a cell's planes of axis a in the order the ray crosses them, so entry 0 is the
// near face and the last entry the far face whatever the sign of dir[a]. Mirrored child and
// voxel indices m (bit a set for the far half along the ray) then select planes without
// branches, and the real index is m ^ octant. The values are the same plane_t expressions as
// slab_test, so entry/exit parameters agree with it bit for bit.

// Entry/exit of the box spanning entries [k[a], k[a] + 1] of a ray-order plane table. Returns
// max(tnear, 0), tfar and the entry axis (the first axis of the largest near parameter).
template <std::size_t K>
inline void box_in_ray_order(const double (&p)[3][K], const std::uint32_t k[3], double& tn,
                             double& tf, std::uint32_t& axis) {
  tn = p[0][k[0]];
  tf = p[0][k[0] + 1];
  axis = 0;
  for (std::uint32_t a = 1; a < 3; ++a) {
    const double near = p[a][k[a]], far = p[a][k[a] + 1];
    if (near > tn) {
      tn = near;
      axis = a;
    }
    if (far < tf) tf = far;
  }
  if (tn < 0) tn = 0;
}

// Walks the children of a node that the ray passes through, in ray order: the child holding the
// entry point (mirrored index: bit a set when the entry lies past the middle plane of axis a),
// then one more per middle plane crossed strictly inside (tn, tf), in increasing t (equal t in
// axis order). `p` is the node's ray-order plane table (near, middle, far per axis).
struct ChildCursor {
  double t, tf;       // entry parameter of the next child; the node's exit parameter
  std::uint8_t m;     // next child's mirrored index (real index m ^ octant)
  std::uint8_t axis;  // its entry axis
  std::uint8_t rem;   // axes whose middle plane lies ahead
  bool end;           // no child left
};

inline void cursor_start(const double (&p)[3][3], double tn, double tf, std::uint32_t entry_axis,
                         ChildCursor& q) {
  std::uint32_t m = 0;
  for (std::uint32_t a = 0; a < 3; ++a) m |= static_cast<std::uint32_t>(p[a][1] <= tn) << a;
  q.t = tn;
  q.tf = tf;
  q.m = static_cast<std::uint8_t>(m);
  q.axis = static_cast<std::uint8_t>(entry_axis);
  q.rem = static_cast<std::uint8_t>(~m & 7);
  q.end = false;
}

// The cursor's next child (mirrored index) with its interval [tn, tf] and entry axis; advances
// the cursor (the next middle plane crossed before the exit, or the end). Precondition: !q.end.
// O(1).
inline std::uint32_t cursor_next(const double (&p)[3][3], ChildCursor& q, double& tn, double& tf,
                                 std::uint32_t& axis) {
  const std::uint32_t m = q.m;
  tn = q.t;
  axis = q.axis;
  double tm = (q.rem & 1) ? p[0][1] : INFINITY;
  std::uint32_t a = 0;
  const double ty = (q.rem & 2) ? p[1][1] : INFINITY;
  const double tz = (q.rem & 4) ? p[2][1] : INFINITY;
  if (ty < tm) tm = ty, a = 1;
  if (tz < tm) tm = tz, a = 2;
  if (tm < q.tf) {
    tf = tm;
    q.m = static_cast<std::uint8_t>(m ^ (1u << a));
    q.t = tm;
    q.axis = static_cast<std::uint8_t>(a);
    q.rem = static_cast<std::uint8_t>(q.rem & ~(1u << a));
  } else {
    tf = q.tf;
    q.end = true;
  }
  return m;
}

// Slots of the 2x2x2 sub-cubes before sub-cube sc of a brick with colors at all levels, plus
// the brick's own slot. O(1) (a mask of the non-empty sub-cubes and two popcounts).
inline std::uint64_t mip_sub_base(std::uint64_t mask, std::uint32_t sc) {
  const std::uint64_t before = sc ? mask & ((1ull << (8 * sc)) - 1) : 0;
  // One bit per non-empty sub-cube byte of `before` (bit 0 of each byte after folding).
  std::uint64_t f = before | before >> 4;
  f |= f >> 2;
  f |= f >> 1;
  f &= 0x0101010101010101ull;
  return 1 + static_cast<std::uint64_t>(std::popcount(f)) +
         static_cast<std::uint64_t>(std::popcount(before));
}

// Nearest voxel of a brick at (bx, by, bz) that the ray enters at tn (through `axis`) and leaves
// at tf; `nearp`/`farp` are the ray parameters of the brick's near and far face per axis. The
// 2x2x2 sub-cubes the ray passes through are visited in ray order (a ChildCursor over the
// brick's planes 0, 2, 4 in ray order), each non-empty one's voxels the same way. out.slot is
// relative to the brick's slot base, computed only for the hit. The hit cell's t and entry axis
// come from its own box test, as for a ray starting inside it. kLod: LOD enabled (lod > 0).
template <bool kLod, DagView V>
inline bool trace_brick(const V& v, const RaySetup& s, std::uint64_t mask, std::uint32_t bx,
                        std::uint32_t by, std::uint32_t bz, const double (&nearp)[3],
                        const double (&farp)[3], double tn, double tf, std::uint32_t axis,
                        double lod, double t_max, RayHit& out) {
  const std::uint32_t b0[3] = {bx, by, bz};
  const std::uint32_t oct = s.octant;
  double p[3][5];  // ray order
  for (std::uint32_t a = 0; a < 3; ++a) {
    const bool n = (oct >> a) & 1;
    p[a][0] = nearp[a];
    p[a][1] = plane_t(s, a, b0[a] + (n ? 3 : 1));
    p[a][2] = plane_t(s, a, b0[a] + 2);
    p[a][3] = plane_t(s, a, b0[a] + (n ? 1 : 3));
    p[a][4] = farp[a];
  }
  const double q[3][3] = {
      {p[0][0], p[0][2], p[0][4]}, {p[1][0], p[1][2], p[1][4]}, {p[2][0], p[2][2], p[2][4]}};
  ChildCursor subs;
  cursor_start(q, tn, tf, axis, subs);
  while (!subs.end) {
    double stn, stf;
    std::uint32_t sax;
    const std::uint32_t sm = cursor_next(q, subs, stn, stf, sax);
    const std::uint32_t sc = sm ^ oct;
    const auto sub = static_cast<std::uint32_t>((mask >> (8 * sc)) & 0xff);
    if (!sub) continue;
    if (!(stn < stf)) continue;
    if (stn >= t_max) return false;  // cells come in increasing t: none left in range
    // The 2x2x2 sub-cube spans ray-order entries 2*m .. 2*m + 2 (m its mirrored bits).
    double r[3][3];
    for (std::uint32_t a = 0; a < 3; ++a) {
      const std::uint32_t j = 2 * ((sm >> a) & 1);
      r[a][0] = p[a][j];
      r[a][1] = p[a][j + 1];
      r[a][2] = p[a][j + 2];
    }
    const std::uint32_t sx = bx + 2 * (sc & 1), sy = by + (sc & 2), sz = bz + ((sc >> 1) & 2);
    if constexpr (kLod) {
      if (2.0 < lod * stn) {
        const std::uint32_t k0[3] = {0, 0, 0};
        const double e[3][2] = {{r[0][0], r[0][2]}, {r[1][0], r[1][2]}, {r[2][0], r[2][2]}};
        double htn, htf;
        std::uint32_t hax;
        box_in_ray_order(e, k0, htn, htf, hax);
        out = RayHit{.hit = true,
                     .axis = static_cast<std::uint8_t>(hax),
                     .level = static_cast<std::uint8_t>(v.levels() - 1),
                     .x = sx,
                     .y = sy,
                     .z = sz,
                     .t = htn,
                     .slot = mip_sub_base(mask, sc)};
        return true;
      }
    }
    ChildCursor vox;
    cursor_start(r, stn, stf, sax, vox);
    while (!vox.end) {
      double vtn, vtf;
      std::uint32_t vax;
      const std::uint32_t vm = cursor_next(r, vox, vtn, vtf, vax);
      const std::uint32_t vc = vm ^ oct;
      if (!((sub >> vc) & 1)) continue;
      if (!(vtn < vtf)) continue;
      if (vtn >= t_max) return false;
      const std::uint32_t k[3] = {vm & 1, (vm >> 1) & 1, (vm >> 2) & 1};
      double htn, htf;
      std::uint32_t hax;
      box_in_ray_order(r, k, htn, htf, hax);
      const auto rank = static_cast<std::uint64_t>(std::popcount(sub & ((1u << vc) - 1)));
      const std::uint64_t base =
          v.mips()
              ? mip_sub_base(mask, sc) + 1
              : static_cast<std::uint64_t>(std::popcount(sc ? mask & ((1ull << (8 * sc)) - 1) : 0));
      out = RayHit{.hit = true,
                   .axis = static_cast<std::uint8_t>(hax),
                   .level = static_cast<std::uint8_t>(v.levels()),
                   .x = sx + (vc & 1),
                   .y = sy + ((vc >> 1) & 1),
                   .z = sz + ((vc >> 2) & 1),
                   .t = htn,
                   .slot = base + rank};
      return true;
    }
  }
  return false;
}

// The traversal of trace_ray with LOD compiled in or out (kLod == lod > 0), so rays without
// LOD carry no per-node LOD test.
template <bool kLod, DagView V>
RayHit trace_ray_impl(const V& v, const RaySetup& s, double lod, double t_max) {
  RayHit out;
  const std::uint32_t L = v.levels();
  const std::uint32_t n = 1u << L;
  const std::uint32_t oct = s.octant;
  auto finish = [&](RayHit h) {
    h.normal = (oct >> h.axis) & 1 ? 1 : -1;
    return h;
  };
  struct Frame {
    double p[3][3];         // ray parameters at the node's near, middle and far plane per axis
    ChildCursor cur;        // the children still to visit
    typename V::Node node;  // the node
    std::uint32_t mask, x, y, z, rank;  // rank: of the child being visited
  };
  Frame stack[kMaxLevels];
  Frame& root = stack[0];
  for (std::uint32_t a = 0; a < 3; ++a) {
    const bool neg = (oct >> a) & 1;
    root.p[a][0] = plane_t(s, a, neg ? n : 0);
    root.p[a][1] = plane_t(s, a, n / 2);
    root.p[a][2] = plane_t(s, a, neg ? 0 : n);
  }
  double tn, tf;
  std::uint32_t axis;
  {
    const double e[3][2] = {
        {root.p[0][0], root.p[0][2]}, {root.p[1][0], root.p[1][2]}, {root.p[2][0], root.p[2][2]}};
    const std::uint32_t k0[3] = {0, 0, 0};
    box_in_ray_order(e, k0, tn, tf, axis);
  }
  if (!(tn < tf)) return out;
  if (tn >= t_max) return out;
  if constexpr (kLod) {
    if (static_cast<double>(n) < lod * tn) {
      return finish(RayHit{.hit = true, .axis = static_cast<std::uint8_t>(axis), .t = tn});
    }
  }
  if (L == 2) {
    const double nearp[3] = {root.p[0][0], root.p[1][0], root.p[2][0]};
    const double farp[3] = {root.p[0][2], root.p[1][2], root.p[2][2]};
    if (trace_brick<kLod>(v, s, v.brick(v.root()), 0, 0, 0, nearp, farp, tn, tf, axis, lod, t_max,
                          out))
      return finish(out);
    return out;
  }
  root.node = v.root();
  root.mask = v.child_mask(v.root());
  root.x = root.y = root.z = 0;
  cursor_start(root.p, tn, tf, axis, root.cur);
  int depth = 0;
  const std::uint64_t mip = v.mips() ? 1 : 0;
  // Slot base of the child being visited by the frame at `top`: the sum along the path.
  auto path_base = [&](int top) {
    std::uint64_t base = 0;
    for (int d = 0; d <= top; ++d) {
      base += mip + v.slots_before(stack[d].node, static_cast<std::uint32_t>(d), stack[d].rank);
    }
    return base;
  };
  while (depth >= 0) {
    Frame& f = stack[depth];
    if (f.cur.end) {
      --depth;
      continue;
    }
    const std::uint32_t m = cursor_next(f.p, f.cur, tn, tf, axis);
    const std::uint32_t c = m ^ oct;
    if (!((f.mask >> c) & 1)) continue;
    if (!(tn < tf)) continue;
    // Children come in increasing entry t over the whole traversal: past t_max nothing is left.
    if (tn >= t_max) return out;
    const std::uint32_t half = 1u << (L - 1 - static_cast<std::uint32_t>(depth));
    const std::uint32_t cx = f.x + (c & 1) * half, cy = f.y + ((c >> 1) & 1) * half,
                        cz = f.z + ((c >> 2) & 1) * half;
    const auto rank = static_cast<std::uint32_t>(std::popcount(f.mask & ((1u << c) - 1)));
    f.rank = rank;
    const typename V::Node child = v.child(f.node, rank);
    const auto level = static_cast<std::uint32_t>(depth) + 1;
    if constexpr (kLod) {
      if (static_cast<double>(half) < lod * tn) {
        return finish(RayHit{.hit = true,
                             .axis = static_cast<std::uint8_t>(axis),
                             .level = static_cast<std::uint8_t>(level),
                             .x = cx,
                             .y = cy,
                             .z = cz,
                             .t = tn,
                             .slot = path_base(depth)});
      }
    }
    const std::uint32_t k[3] = {m & 1, (m >> 1) & 1, (m >> 2) & 1};
    const double nearp[3] = {f.p[0][k[0]], f.p[1][k[1]], f.p[2][k[2]]};
    const double farp[3] = {f.p[0][k[0] + 1], f.p[1][k[1] + 1], f.p[2][k[2] + 1]};
    if (level + 2 == L) {
      if (trace_brick<kLod>(v, s, v.brick(child), cx, cy, cz, nearp, farp, tn, tf, axis, lod, t_max,
                            out)) {
        out.slot += path_base(depth);
        return finish(out);
      }
      continue;
    }
    Frame& g = stack[++depth];
    const std::uint32_t c0[3] = {cx, cy, cz};
    for (std::uint32_t a = 0; a < 3; ++a) {
      g.p[a][0] = nearp[a];
      g.p[a][1] = plane_t(s, a, c0[a] + half / 2);
      g.p[a][2] = farp[a];
    }
    g.node = child;
    g.mask = v.child_mask(child);
    g.x = cx;
    g.y = cy;
    g.z = cz;
    cursor_start(g.p, tn, tf, axis, g.cur);
  }
  return out;
}

}  // namespace render_detail

// Casts one ray through the DAG and returns the nearest hit (ties between cells entered at the
// same t are broken by the visiting order). Each stack frame keeps the ray parameters at its
// node's three planes per axis in ray order (octant mirroring, see render_detail) and a cursor
// over the children the ray passes through (at most 4: the entry child, then one per middle
// plane crossed), so empty children cost a mask test and missed children nothing. The color slot
// is summed along the stack only once a hit is found (each frame remembers the rank of the child
// it is visiting), so missed subtrees cost no sibling loops. O(L) frames on the C++ stack, no
// allocation; cost proportional to the nodes the ray visits, plus one slot sum over the path of
// the hit (counts variant: with sibling loops).
template <DagView V>
RayHit trace_ray(const V& v, const Ray& ray, const TraceOptions& opt = {}) {
  if (v.empty()) return RayHit{};
  const RaySetup s = make_ray_setup(ray);
  const double lod = v.mips() ? opt.lod_per_t : 0;
  if (lod > 0) return render_detail::trace_ray_impl<true>(v, s, lod, opt.t_max);
  return render_detail::trace_ray_impl<false>(v, s, 0, opt.t_max);
}

// Casts one ray through `dag`, dispatching on its index variant. See trace_ray above.
RayHit trace_dag(const Dag& dag, const Ray& ray, const TraceOptions& opt = {});

// Any-hit query for shadow and AO rays: whether the ray passes through an occupied cell (a
// voxel, or an LOD node when opt.lod_per_t > 0) entered before t_max, by the same rules as
// trace_ray. Today it is trace_ray(...).hit (the nearest hit is found and its slot summed); a
// faster any-hit traversal may replace it with the same answers. Same cost bounds, no allocation.
template <DagView V>
bool occluded_ray(const V& v, const Ray& ray, const TraceOptions& opt = {}) {
  return trace_ray(v, ray, opt).hit;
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
// With settings.geometry the rays are traced through that variant's view (kInvalidArgument when
// its voxel count, slot count, levels or color mode differ from dag's). Secondary rays use
// occluded_ray without LOD. Everything is deterministic: the same settings
// give the same image on any number of threads. Allocates 38 bytes per pixel. Cost per pixel:
// spp x (1 + shadows + ao_rays) traversals. Errors: kInvalidArgument for a bad size, camera,
// spp, AO count or range, or LOD without mips; kCorrupt when the decoder's size differs from the
// slot count.
Result<RenderResult> render(const Dag& dag, const ColorDecoder& colors,
                            const RenderSettings& settings);

}  // namespace voxdag
