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
#include "voxdag/codec.hpp"
#include "voxdag/color.hpp"
#include "voxdag/dag.hpp"
#include "voxdag/dag_view.hpp"
#include "voxdag/error.hpp"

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
};

namespace render_detail {

// Ray parameters at the axis planes of a cell: p[a][k] = t where the ray crosses coordinate
// lo[a] + k * step. Computed with the same expression as slab_test, so results agree bit for bit.
inline double plane_t(const RaySetup& s, std::uint32_t a, std::uint32_t coord) {
  return (static_cast<double>(coord) - s.origin[a]) * s.inv[a];
}

// Entry/exit of the box spanning planes [k0, k0 + 1] (index per axis) of a plane table whose
// rows hold increasing coordinates; `neg` = octant. Returns max(tnear, 0), tfar and the entry axis.
template <std::size_t K>
inline void box_from_planes(const double (&p)[3][K], const std::uint32_t k[3], std::uint32_t neg,
                            double& tn, double& tf, std::uint32_t& axis) {
  tn = -INFINITY;
  tf = INFINITY;
  axis = 0;
  for (std::uint32_t a = 0; a < 3; ++a) {
    const bool n = (neg >> a) & 1;
    const double near = n ? p[a][k[a] + 1] : p[a][k[a]];
    const double far = n ? p[a][k[a]] : p[a][k[a] + 1];
    if (near > tn) {
      tn = near;
      axis = a;
    }
    if (far < tf) tf = far;
  }
  if (tn < 0) tn = 0;
}

// Walks the children of a node that the ray passes through, in ray order: the child holding the
// entry point (bit a set when the entry lies past the middle plane of axis a, mirrored by the
// ray octant), then one more per middle plane crossed strictly inside (tn, tf), in increasing t
// (equal t in axis order). `p` is the node's plane table (low, middle, high per axis).
struct ChildCursor {
  double t, tf;       // entry parameter of the next child; the node's exit parameter
  std::uint8_t c;     // next child index
  std::uint8_t axis;  // its entry axis
  std::uint8_t rem;   // axes whose middle plane lies ahead
  bool end;           // no child left
};

inline void cursor_start(const double (&p)[3][3], double tn, double tf, std::uint32_t entry_axis,
                         std::uint32_t neg, ChildCursor& q) {
  std::uint32_t c = 0, rem = 0;
  for (std::uint32_t a = 0; a < 3; ++a) {
    const bool past = p[a][1] <= tn;  // the entry point lies beyond the middle plane
    c |= (static_cast<std::uint32_t>(past) ^ ((neg >> a) & 1)) << a;
    rem |= static_cast<std::uint32_t>(!past) << a;
  }
  q.t = tn;
  q.tf = tf;
  q.c = static_cast<std::uint8_t>(c);
  q.axis = static_cast<std::uint8_t>(entry_axis);
  q.rem = static_cast<std::uint8_t>(rem);
  q.end = false;
}

// The cursor's next child index with its interval [tn, tf] and entry axis; advances the cursor
// (the next middle plane crossed before the exit, or the end). Precondition: !q.end. O(1).
inline std::uint32_t cursor_next(const double (&p)[3][3], ChildCursor& q, double& tn, double& tf,
                                 std::uint32_t& axis) {
  const std::uint32_t c = q.c;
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
    q.c = static_cast<std::uint8_t>(c ^ (1u << a));
    q.t = tm;
    q.axis = static_cast<std::uint8_t>(a);
    q.rem = static_cast<std::uint8_t>(q.rem & ~(1u << a));
  } else {
    tf = q.tf;
    q.end = true;
  }
  return c;
}

// Nearest voxel of a brick at (bx, by, bz) that the ray enters at tn (through `axis`) and leaves
// at tf; `lo`/`hi` are the plane parameters of the brick's faces. The 2x2x2 sub-cubes the ray
// passes through are visited in ray order (a ChildCursor over the brick's planes 0, 2, 4),
// each non-empty one's voxels the same way. out.slot is relative to the brick's slot base. The
// hit cell's t and entry axis come from its own box test, as for a ray starting inside it.
template <DagView V>
inline bool trace_brick(const V& v, const RaySetup& s, std::uint64_t mask, std::uint32_t bx,
                        std::uint32_t by, std::uint32_t bz, const double (&lo)[3],
                        const double (&hi)[3], double tn, double tf, std::uint32_t axis, double lod,
                        RayHit& out) {
  const bool mips = v.mips();
  const std::uint32_t b0[3] = {bx, by, bz};
  double p[3][5];
  for (std::uint32_t a = 0; a < 3; ++a) {
    p[a][0] = lo[a];
    p[a][1] = plane_t(s, a, b0[a] + 1);
    p[a][2] = plane_t(s, a, b0[a] + 2);
    p[a][3] = plane_t(s, a, b0[a] + 3);
    p[a][4] = hi[a];
  }
  const double q[3][3] = {
      {p[0][0], p[0][2], p[0][4]}, {p[1][0], p[1][2], p[1][4]}, {p[2][0], p[2][2], p[2][4]}};
  ChildCursor subs;
  cursor_start(q, tn, tf, axis, s.octant, subs);
  while (!subs.end) {
    double stn, stf;
    std::uint32_t sax;
    const std::uint32_t sc = cursor_next(q, subs, stn, stf, sax);
    const auto sub = static_cast<std::uint32_t>((mask >> (8 * sc)) & 0xff);
    if (!sub) continue;
    if (!(stn < stf)) continue;
    const std::uint32_t sb[3] = {sc & 1, (sc >> 1) & 1, (sc >> 2) & 1};
    // The 2x2x2 sub-cube spans planes 2*sb .. 2*sb + 2.
    double r[3][3];
    for (std::uint32_t a = 0; a < 3; ++a) {
      r[a][0] = p[a][2 * sb[a]];
      r[a][1] = p[a][2 * sb[a] + 1];
      r[a][2] = p[a][2 * sb[a] + 2];
    }
    const std::uint32_t sx = bx + 2 * sb[0], sy = by + 2 * sb[1], sz = bz + 2 * sb[2];
    // Slot of this sub-cube (mips) or of its first voxel (leaf colors), relative to the brick.
    std::uint64_t sub_base;
    if (mips) {
      sub_base = 1;
      for (std::uint32_t k = 0; k < sc; ++k) {
        const auto b = static_cast<std::uint32_t>((mask >> (8 * k)) & 0xff);
        if (b) sub_base += 1 + static_cast<std::uint64_t>(std::popcount(b));
      }
      if (lod > 0 && 2.0 < lod * stn) {
        double e[3][2];
        for (std::uint32_t a = 0; a < 3; ++a) e[a][0] = r[a][0], e[a][1] = r[a][2];
        const std::uint32_t k0[3] = {0, 0, 0};
        double htn, htf;
        std::uint32_t hax;
        box_from_planes(e, k0, s.octant, htn, htf, hax);
        out = RayHit{.hit = true,
                     .axis = static_cast<std::uint8_t>(hax),
                     .level = static_cast<std::uint8_t>(v.levels() - 1),
                     .x = sx,
                     .y = sy,
                     .z = sz,
                     .t = htn,
                     .slot = sub_base};
        return true;
      }
    } else {
      const std::uint64_t before = sc ? mask & ((1ull << (8 * sc)) - 1) : 0;
      sub_base = static_cast<std::uint64_t>(std::popcount(before));
    }
    ChildCursor vox;
    cursor_start(r, stn, stf, sax, s.octant, vox);
    while (!vox.end) {
      double vtn, vtf;
      std::uint32_t vax;
      const std::uint32_t vc = cursor_next(r, vox, vtn, vtf, vax);
      if (!((sub >> vc) & 1)) continue;
      if (!(vtn < vtf)) continue;
      const std::uint32_t k[3] = {vc & 1, (vc >> 1) & 1, (vc >> 2) & 1};
      double htn, htf;
      std::uint32_t hax;
      box_from_planes(r, k, s.octant, htn, htf, hax);
      const auto rank = static_cast<std::uint64_t>(std::popcount(sub & ((1u << vc) - 1)));
      out = RayHit{.hit = true,
                   .axis = static_cast<std::uint8_t>(hax),
                   .level = static_cast<std::uint8_t>(v.levels()),
                   .x = sx + k[0],
                   .y = sy + k[1],
                   .z = sz + k[2],
                   .t = htn,
                   .slot = sub_base + (mips ? 1 : 0) + rank};
      return true;
    }
  }
  return false;
}

}  // namespace render_detail

// Casts one ray through the DAG and returns the nearest hit (ties between cells entered at the
// same t are broken by the visiting order). Each stack frame keeps the ray parameters at its
// node's three planes per axis and the sequence of children the ray passes through, in ray order
// (at most 4: the entry child, then one per middle plane crossed), so empty children cost a mask
// test and missed children nothing. The color slot is summed along the stack only once a hit is
// found (each frame remembers the rank of the child it is visiting), so missed subtrees cost no
// sibling loops. O(L) frames on the C++ stack, no allocation; cost proportional to the nodes the
// ray visits, plus one slot sum over the path of the hit (counts variant: with sibling loops).
template <DagView V>
RayHit trace_ray(const V& v, const Ray& ray, const TraceOptions& opt = {}) {
  using render_detail::box_from_planes;
  using render_detail::plane_t;
  RayHit out;
  if (v.empty()) return out;
  const RaySetup s = make_ray_setup(ray);
  const std::uint32_t L = v.levels();
  const std::uint32_t n = 1u << L;
  const double lod = v.mips() ? opt.lod_per_t : 0;
  auto finish = [&](RayHit h) {
    h.normal = (s.octant >> h.axis) & 1 ? 1 : -1;
    return h;
  };
  struct Frame {
    double p[3][3];  // ray parameter at the node's low, middle and high plane per axis
    render_detail::ChildCursor cur;     // the children still to visit
    typename V::Node node;              // the node
    std::uint32_t mask, x, y, z, rank;  // rank: of the child being visited
  };
  Frame stack[kMaxLevels];
  Frame& root = stack[0];
  for (std::uint32_t a = 0; a < 3; ++a) {
    root.p[a][0] = plane_t(s, a, 0);
    root.p[a][1] = plane_t(s, a, n / 2);
    root.p[a][2] = plane_t(s, a, n);
  }
  double tn, tf;
  std::uint32_t axis;
  {
    const double e[3][2] = {
        {root.p[0][0], root.p[0][2]}, {root.p[1][0], root.p[1][2]}, {root.p[2][0], root.p[2][2]}};
    const std::uint32_t k0[3] = {0, 0, 0};
    box_from_planes(e, k0, s.octant, tn, tf, axis);
  }
  if (!(tn < tf)) return out;
  if (lod > 0 && static_cast<double>(n) < lod * tn) {
    return finish(RayHit{.hit = true, .axis = static_cast<std::uint8_t>(axis), .t = tn});
  }
  if (L == 2) {
    const double lo[3] = {root.p[0][0], root.p[1][0], root.p[2][0]};
    const double hi[3] = {root.p[0][2], root.p[1][2], root.p[2][2]};
    if (render_detail::trace_brick(v, s, v.brick(v.root()), 0, 0, 0, lo, hi, tn, tf, axis, lod,
                                   out))
      return finish(out);
    return out;
  }
  root.node = v.root();
  root.mask = v.child_mask(v.root());
  root.x = root.y = root.z = 0;
  render_detail::cursor_start(root.p, tn, tf, axis, s.octant, root.cur);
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
    const std::uint32_t c = render_detail::cursor_next(f.p, f.cur, tn, tf, axis);
    if (!((f.mask >> c) & 1)) continue;
    if (!(tn < tf)) continue;
    const std::uint32_t k[3] = {c & 1, (c >> 1) & 1, (c >> 2) & 1};
    const std::uint32_t half = 1u << (L - 1 - static_cast<std::uint32_t>(depth));
    const std::uint32_t cx = f.x + k[0] * half, cy = f.y + k[1] * half, cz = f.z + k[2] * half;
    const auto rank = static_cast<std::uint32_t>(std::popcount(f.mask & ((1u << c) - 1)));
    f.rank = rank;
    const typename V::Node child = v.child(f.node, rank);
    const auto level = static_cast<std::uint32_t>(depth) + 1;
    if (lod > 0 && static_cast<double>(half) < lod * tn) {
      return finish(RayHit{.hit = true,
                           .axis = static_cast<std::uint8_t>(axis),
                           .level = static_cast<std::uint8_t>(level),
                           .x = cx,
                           .y = cy,
                           .z = cz,
                           .t = tn,
                           .slot = path_base(depth)});
    }
    const double lo[3] = {f.p[0][k[0]], f.p[1][k[1]], f.p[2][k[2]]};
    const double hi[3] = {f.p[0][k[0] + 1], f.p[1][k[1] + 1], f.p[2][k[2] + 1]};
    if (level + 2 == L) {
      if (render_detail::trace_brick(v, s, v.brick(child), cx, cy, cz, lo, hi, tn, tf, axis, lod,
                                     out)) {
        out.slot += path_base(depth);
        return finish(out);
      }
      continue;
    }
    Frame& g = stack[++depth];
    const std::uint32_t c0[3] = {cx, cy, cz};
    for (std::uint32_t a = 0; a < 3; ++a) {
      g.p[a][0] = lo[a];
      g.p[a][1] = plane_t(s, a, c0[a] + half / 2);
      g.p[a][2] = hi[a];
    }
    g.node = child;
    g.mask = v.child_mask(child);
    g.x = cx;
    g.y = cy;
    g.z = cz;
    render_detail::cursor_start(g.p, tn, tf, axis, s.octant, g.cur);
  }
  return out;
}

// Casts one ray through `dag`, dispatching on its index variant. See trace_ray above.
RayHit trace_dag(const Dag& dag, const Ray& ray, const TraceOptions& opt = {});

// ---------------------------------------------------------------------------------------------
// Images: shading and the tiled render loop (cameras in camera.hpp, PNG output in png.hpp).

// Shading: albedo x (ambient + (1 - ambient) x Lambert) in linear light, with the fixed light
// direction below (given for z up, rotated to `up_axis` like the views of auto_camera) and the
// hit face's axis normal. O(1).
inline constexpr Vec3 kLightDir{0.3, -0.5, 0.8};  // towards the light, normalized when used
inline constexpr double kAmbient = 0.3;
Rgb8 shade(Rgb8 albedo, std::uint32_t axis, int normal, std::uint32_t up_axis = 2);

struct RenderSettings {
  std::uint32_t width = 1024, height = 768;  // each in [1, 16384]
  std::optional<Camera> camera;              // none: auto_camera(occupied_bounds, view, fov)
  ViewName view = ViewName::kIso;
  std::uint32_t up_axis = 2;  // the scene's: automatic camera and light (0 x, 1 y, 2 z)
  double fov_deg = 50;        // used by the automatic camera
  double lod_pixels = 0;      // > 0: stop at nodes projecting below this many pixels (needs mips)
  Rgb8 background{40, 44, 52};
  unsigned threads = 0;  // 0: all cores
};

struct RenderResult {
  std::uint32_t width = 0, height = 0;
  Camera camera;             // the camera used
  std::vector<RayHit> hits;  // per pixel, row-major from the top-left
  std::vector<Rgb8> albedo;  // decoded color per pixel (background where no hit)
  std::vector<Rgb8> color;   // shaded color per pixel
  double seconds = 0;        // wall time of tracing and shading
  double mrays_per_second() const {
    return seconds > 0 ? static_cast<double>(width) * height / seconds / 1e6 : 0;
  }
};

// Renders `dag` with colors from `colors` (one color per slot: colors.size() must equal
// dag.slot_count()). Tiles of 16x16 pixels run in parallel on `threads` threads. Allocates 38
// bytes per pixel. Errors: kInvalidArgument for a bad size, camera or LOD without mips, kCorrupt
// when the decoder's size differs from the slot count.
Result<RenderResult> render(const Dag& dag, const ColorDecoder& colors,
                            const RenderSettings& settings);

}  // namespace voxdag
