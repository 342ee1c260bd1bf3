// voxdag_bench_render — primary-ray throughput of the DAG ray caster against Embree 3 on the same
// voxels, cameras and image size; memory of each; time to first image; raw vs vbr colors; LOD.
//
// Usage: voxdag_bench_render [--runs N] [--size S] [--threads T] [--json OUT.json] [--md OUT.md]
//                            [--up x|y|z|meta] [--no-embree] [--raw-only] FILE.vdag[=LABEL] ...
// --up sets the up axis of the views for the files after it (default "meta": the file's META
// up_axis, else z). --no-embree leaves Embree out (no face extraction, BVH or Embree rays: its
// BVH needs about 12 GB at 4096³ and far more at 16384³; its columns read nan, null in JSON),
// --raw-only the vbr and block renders (no re-encoding of the colors); with both, a 16384³ file
// of a DAG variant is timed against the plain DAG it expands to in one run.
//
// Per file: four views at S x S pixels (front, iso, top from voxdag's automatic cameras, and
// "close", the iso camera moved to 30% of its distance from the target).
// The camera rays are computed once per view (camera_ray) and traced by
//   - the DAG caster: trace_ray over the file's index variant (hit flag, voxel, t, color slot;
//     no color decode), in 8x8 pixel blocks that start their rays at the block's beam distance
//     and start node (beam.hpp's block_start, as render() does; its time included), and again
//     without the beam ("DAG without
//     beam"; the two must agree on every field of every hit, or the benchmark fails);
//   - Embree 3 over the exposed faces of the same voxels (one quad per face between an occupied
//     and an empty cell, shared vertices, RTC_GEOMETRY_TYPE_QUAD, default build quality):
//     rtcIntersect1 per ray and rtcIntersect8 / rtcIntersect16 packets of 4x2 / 4x4 pixels;
// all of them over the same 16x16 tiles with TBB on T threads (default all cores). A pixel
// agrees when both miss, or both hit the same voxel (Embree's primID is mapped back to its
// voxel). Then shadow rays (one per lit hit towards the light) and AO rays (4 per hit, the
// default range) built from the DAG's hits as render() builds them, traced as any-hit queries by
// occluded_ray (from the hit's node path, as render() does, and from the root; the answers must
// agree) and by Embree's rtcOccluded1 on the same rays. Then full renders (render(): rays,
// traversal, color decode, shading) with the raw, the vbr and the block colors (the file's
// colors re-encoded in memory; block at its default 38.5 dB, Morton-keyed) and, for files with
// mips, with LOD at 1 pixel. A file that stores a DAG variant (`build --dag ssvdag|psvdag`) is
// also traced and rendered (raw colors) through its PackedView, in the same runs, against the
// plain DAG it expands to (whose figures are the columns above): the variant's ratio to the
// plain DAG, wall clock, hits checked field for field. Every figure is the median of N runs
// (default 5), the variants interleaved in each run so that load on a shared machine hits all
// of them alike.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <embree3/rtcore.h>
#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <tsl/robin_map.h>
#include <xxhash.h>
#include <nlohmann/json.hpp>

#include "voxdag/beam.hpp"
#include "voxdag/io.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/packed_dag.hpp"
#include "voxdag/render.hpp"
#include "voxdag/render_png.hpp"
#include "voxdag/scene.hpp"
#include "voxdag/up_axis.hpp"

#include "bench_util.hpp"

namespace {

using namespace voxdag;
using Clock = std::chrono::steady_clock;

using bench::median;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Runs f(px, py) over 16x16 tiles of a width x height image on the arena's threads.
template <class F>
void for_tiles(tbb::task_arena& arena, std::uint32_t w, std::uint32_t h, std::uint32_t bw,
               std::uint32_t bh, F&& f) {
  arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range2d<std::uint32_t>(0, h, 16, 0, w, 16),
        [&](const tbb::blocked_range2d<std::uint32_t>& t) {
          for (std::uint32_t py = t.rows().begin(); py < t.rows().end(); py += bh) {
            for (std::uint32_t px = t.cols().begin(); px < t.cols().end(); px += bw) f(px, py);
          }
        },
        tbb::simple_partitioner());
  });
}

// ---------------------------------------------------------------------------------------------
// Embree comparator.

// Bytes Embree allocates through its device (BVH, build scratch): current and peak.
struct MemoryCount {
  std::atomic<std::int64_t> current{0}, peak{0};
};

bool count_memory(void* user, ssize_t bytes, bool /*post*/) {
  auto* m = static_cast<MemoryCount*>(user);
  const std::int64_t now = m->current.fetch_add(bytes) + bytes;
  std::int64_t p = m->peak.load();
  while (now > p && !m->peak.compare_exchange_weak(p, now)) {
  }
  return true;
}

struct EmbreeScene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  MemoryCount memory;
  std::vector<float> vertices;            // x, y, z per shared corner (+ 1 float of padding at end)
  std::vector<std::uint32_t> quads;       // 4 vertex ids per face
  std::vector<std::uint64_t> face_voxel;  // Morton code of the voxel owning each face
  double extract_seconds = 0, build_seconds = 0;
  std::int64_t bvh_bytes = 0, build_peak_bytes = 0;
  ~EmbreeScene() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
  std::uint64_t geometry_bytes() const {
    return vertices.size() * sizeof(float) + quads.size() * sizeof(std::uint32_t);
  }
};

// One exposed face: the voxel and the direction (axis * 2 + (positive ? 1 : 0)).
struct Face {
  std::uint64_t code;
  std::uint32_t dir;
};

// The faces of `voxels` whose neighbor cell is empty or outside the grid, in voxel order.
std::vector<Face> exposed_faces(const Dag& dag, const std::vector<std::uint64_t>& codes,
                                tbb::task_arena& arena) {
  const std::size_t block = 1 << 16;
  const std::size_t nblocks = (codes.size() + block - 1) / block;
  std::vector<std::vector<Face>> parts(nblocks);
  const std::uint32_t n = dag.resolution();
  arena.execute([&] {
    tbb::parallel_for(std::size_t{0}, nblocks, [&](std::size_t b) {
      auto& out = parts[b];
      const std::size_t end = std::min(codes.size(), (b + 1) * block);
      for (std::size_t i = b * block; i < end; ++i) {
        const Coord3 c = morton_decode3(codes[i]);
        const std::uint32_t p[3] = {c.x, c.y, c.z};
        for (std::uint32_t dir = 0; dir < 6; ++dir) {
          const std::uint32_t a = dir / 2;
          const bool pos = dir & 1;
          std::uint32_t q[3] = {p[0], p[1], p[2]};
          bool exposed;
          if (pos ? q[a] + 1 == n : q[a] == 0) {
            exposed = true;
          } else {
            q[a] = pos ? q[a] + 1 : q[a] - 1;
            exposed = !dag.contains(q[0], q[1], q[2]);
          }
          if (exposed) out.push_back({codes[i], dir});
        }
      }
    });
  });
  std::size_t total = 0;
  for (const auto& p : parts) total += p.size();
  std::vector<Face> faces;
  faces.reserve(total);
  for (auto& p : parts) {
    faces.insert(faces.end(), p.begin(), p.end());
    std::vector<Face>().swap(p);
  }
  return faces;
}

std::unique_ptr<EmbreeScene> build_embree(const Dag& dag, const std::vector<std::uint64_t>& codes,
                                          unsigned threads, tbb::task_arena& arena) {
  auto e = std::make_unique<EmbreeScene>();
  auto t0 = Clock::now();
  const std::vector<Face> faces = exposed_faces(dag, codes, arena);
  // Shared corners: key x | y << 21 | z << 42 (coordinates up to 2^20 inclusive), hashed with
  // XXH3 (std::hash of an integer is the identity, which clusters these keys).
  struct KeyHash {
    std::size_t operator()(std::uint64_t k) const { return XXH3_64bits(&k, sizeof k); }
  };
  tsl::robin_map<std::uint64_t, std::uint32_t, KeyHash> corner_id;
  corner_id.reserve(faces.size() + faces.size() / 4);
  e->quads.reserve(4 * faces.size());
  e->face_voxel.reserve(faces.size());
  e->vertices.reserve(3 * faces.size() + 3);
  auto corner = [&](std::uint32_t x, std::uint32_t y, std::uint32_t z) {
    const std::uint64_t key = x | (std::uint64_t{y} << 21) | (std::uint64_t{z} << 42);
    auto [it, inserted] =
        corner_id.try_emplace(key, static_cast<std::uint32_t>(e->vertices.size() / 3));
    if (inserted) {
      e->vertices.push_back(static_cast<float>(x));
      e->vertices.push_back(static_cast<float>(y));
      e->vertices.push_back(static_cast<float>(z));
    }
    return it->second;
  };
  for (const Face& f : faces) {
    const Coord3 c = morton_decode3(f.code);
    const std::uint32_t a = f.dir / 2, b = (a + 1) % 3, d = (a + 2) % 3;
    std::uint32_t p[3] = {c.x, c.y, c.z};
    if (f.dir & 1) ++p[a];
    // Corners (0,0), (1,0), (1,1), (0,1) in the face's (b, d) axes.
    for (std::uint32_t k = 0; k < 4; ++k) {
      std::uint32_t q[3] = {p[0], p[1], p[2]};
      q[b] += (k == 1 || k == 2) ? 1 : 0;
      q[d] += (k >= 2) ? 1 : 0;
      e->quads.push_back(corner(q[0], q[1], q[2]));
    }
    e->face_voxel.push_back(f.code);
  }
  e->vertices.push_back(0);  // Embree reads 16 bytes at the last vertex
  e->extract_seconds = seconds_since(t0);

  const std::string config = fmt::format("threads={}", threads);
  e->device = rtcNewDevice(config.c_str());
  if (!e->device) return nullptr;
  rtcSetDeviceMemoryMonitorFunction(e->device, count_memory, &e->memory);
  t0 = Clock::now();
  e->scene = rtcNewScene(e->device);
  RTCGeometry g = rtcNewGeometry(e->device, RTC_GEOMETRY_TYPE_QUAD);
  rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, e->vertices.data(), 0,
                             3 * sizeof(float), (e->vertices.size() - 1) / 3);
  rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT4, e->quads.data(), 0,
                             4 * sizeof(std::uint32_t), e->quads.size() / 4);
  rtcCommitGeometry(g);
  rtcAttachGeometry(e->scene, g);
  rtcReleaseGeometry(g);
  arena.execute([&] { rtcCommitScene(e->scene); });
  e->build_seconds = seconds_since(t0);
  e->bvh_bytes = e->memory.current.load();
  e->build_peak_bytes = e->memory.peak.load();
  return e;
}

// Hits of one image: primID per pixel (RTC_INVALID_GEOMETRY_ID for a miss) and t.
struct EmbreeHits {
  std::vector<std::uint32_t> prim;
  std::vector<float> t;
};

struct FloatRays {
  std::vector<float> org, dir;  // 3 per ray
};

void init_ray(RTCRayHit& r, const FloatRays& rays, std::size_t i) {
  r.ray.org_x = rays.org[3 * i];
  r.ray.org_y = rays.org[3 * i + 1];
  r.ray.org_z = rays.org[3 * i + 2];
  r.ray.dir_x = rays.dir[3 * i];
  r.ray.dir_y = rays.dir[3 * i + 1];
  r.ray.dir_z = rays.dir[3 * i + 2];
  r.ray.tnear = 0;
  r.ray.tfar = INFINITY;
  r.ray.time = 0;
  r.ray.mask = ~0u;
  r.ray.id = 0;
  r.ray.flags = 0;
  r.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  r.hit.primID = RTC_INVALID_GEOMETRY_ID;
}

double embree_trace1(const EmbreeScene& e, const FloatRays& rays, std::uint32_t w, std::uint32_t h,
                     tbb::task_arena& arena, EmbreeHits& out) {
  const auto t0 = Clock::now();
  for_tiles(arena, w, h, 1, 1, [&](std::uint32_t px, std::uint32_t py) {
    const std::size_t i = static_cast<std::size_t>(py) * w + px;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit r;
    init_ray(r, rays, i);
    rtcIntersect1(e.scene, &ctx, &r);
    const bool hit = r.hit.geomID != RTC_INVALID_GEOMETRY_ID;
    out.prim[i] = hit ? r.hit.primID : RTC_INVALID_GEOMETRY_ID;
    out.t[i] = hit ? r.ray.tfar : 0;
  });
  return seconds_since(t0);
}

template <int K>
struct Packet;
template <>
struct Packet<8> {
  using RayHit = RTCRayHit8;
  static constexpr std::uint32_t bw = 4, bh = 2;
  static void intersect(const int* valid, RTCScene s, RTCIntersectContext* c, RayHit* r) {
    rtcIntersect8(valid, s, c, r);
  }
};
template <>
struct Packet<16> {
  using RayHit = RTCRayHit16;
  static constexpr std::uint32_t bw = 4, bh = 4;
  static void intersect(const int* valid, RTCScene s, RTCIntersectContext* c, RayHit* r) {
    rtcIntersect16(valid, s, c, r);
  }
};

// Packets of K rays over bw x bh pixel blocks (tiles are multiples of the block size).
template <int K>
double embree_trace_packets(const EmbreeScene& e, const FloatRays& rays, std::uint32_t w,
                            std::uint32_t h, tbb::task_arena& arena, EmbreeHits& out) {
  using P = Packet<K>;
  const auto t0 = Clock::now();
  for_tiles(arena, w, h, P::bw, P::bh, [&](std::uint32_t px, std::uint32_t py) {
    alignas(64) typename P::RayHit r;
    alignas(64) int valid[K];
    std::size_t idx[K];
    for (int k = 0; k < K; ++k) {
      const std::uint32_t x = px + k % P::bw, y = py + k / P::bw;
      valid[k] = (x < w && y < h) ? -1 : 0;
      const std::size_t i = valid[k] ? static_cast<std::size_t>(y) * w + x : 0;
      idx[k] = i;
      r.ray.org_x[k] = rays.org[3 * i];
      r.ray.org_y[k] = rays.org[3 * i + 1];
      r.ray.org_z[k] = rays.org[3 * i + 2];
      r.ray.dir_x[k] = rays.dir[3 * i];
      r.ray.dir_y[k] = rays.dir[3 * i + 1];
      r.ray.dir_z[k] = rays.dir[3 * i + 2];
      r.ray.tnear[k] = 0;
      r.ray.tfar[k] = INFINITY;
      r.ray.time[k] = 0;
      r.ray.mask[k] = ~0u;
      r.ray.id[k] = 0;
      r.ray.flags[k] = 0;
      r.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    P::intersect(valid, e.scene, &ctx, &r);
    for (int k = 0; k < K; ++k) {
      if (!valid[k]) continue;
      const bool hit = r.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
      out.prim[idx[k]] = hit ? r.hit.primID[k] : RTC_INVALID_GEOMETRY_ID;
      out.t[idx[k]] = hit ? r.ray.tfar[k] : 0;
    }
  });
  return seconds_since(t0);
}

// ---------------------------------------------------------------------------------------------
// DAG side.

// The primary rays through the DAG in blocks of kBeamBlock x kBeamBlock pixels; with `frame`,
// each block first gets its beam distance and start node (beam.hpp: block_start) and its rays
// start there, as in render().
constexpr std::uint32_t kBeamBlock = 8;

template <class V>
double dag_trace(const V& view, const std::vector<Ray>& rays, std::uint32_t w, std::uint32_t h,
                 const CameraFrame* frame, tbb::task_arena& arena, std::vector<RayHit>& out) {
  const auto t0 = Clock::now();
  for_tiles(arena, w, h, kBeamBlock, kBeamBlock, [&](std::uint32_t x0, std::uint32_t y0) {
    const std::uint32_t x1 = std::min(w, x0 + kBeamBlock), y1 = std::min(h, y0 + kBeamBlock);
    using Start = BlockStart<typename V::Node>;
    const Start start = frame ? block_start(view, *frame, w, h, x0, y0, x1, y1) : Start{};
    StartNode<typename V::Node> path;  // the last hit's: its slot bases serve the next hit
    for (std::uint32_t py = y0; py < y1; ++py) {
      for (std::uint32_t px = x0; px < x1; ++px) {
        const std::size_t i = static_cast<std::size_t>(py) * w + px;
        TraceOptions opt;
        opt.t_start = beam_t_start(start.distance, rays[i].dir);
        out[i] = trace_ray(view, rays[i], opt, &start.node, &path);
      }
    }
  });
  return seconds_since(t0);
}

double dag_trace_any(const Dag& dag, const std::vector<Ray>& rays, std::uint32_t w, std::uint32_t h,
                     const CameraFrame* frame, tbb::task_arena& arena, std::vector<RayHit>& out) {
  if (dag.index_variant() == IndexVariant::kPrefix) {
    return dag_trace(PrefixView(dag), rays, w, h, frame, arena, out);
  }
  return dag_trace(CountsView(dag), rays, w, h, frame, arena, out);
}

// Pixels whose two DAG hits differ in any field (the beam must change none).
std::size_t hit_differences(const std::vector<RayHit>& a, const std::vector<RayHit>& b) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) n += !bench::same_hit(a[i], b[i]);
  return n;
}

struct Agreement {
  double hit_miss = 0, voxel = 0;  // shares of pixels
};

Agreement compare(const Dag& dag, const std::vector<RayHit>& d, const EmbreeScene& e,
                  const EmbreeHits& h) {
  std::uint64_t same_flag = 0, same_voxel = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    const bool eh = h.prim[i] != RTC_INVALID_GEOMETRY_ID;
    if (eh != d[i].hit) continue;
    ++same_flag;
    if (!eh) {
      ++same_voxel;
      continue;
    }
    const Coord3 c = morton_decode3(e.face_voxel[h.prim[i]]);
    if (d[i].level == dag.levels() && c.x == d[i].x && c.y == d[i].y && c.z == d[i].z) ++same_voxel;
  }
  const auto n = static_cast<double>(d.size());
  return {same_flag / n, same_voxel / n};
}

// ---------------------------------------------------------------------------------------------
// Shadow and AO rays: built from the DAG's primary hits exactly as render() builds them
// (secondary_origin, light_direction, ao_direction), then traced as any-hit queries by the DAG
// (occluded_ray) and by Embree (rtcOccluded1) on the same rays.

struct SecondaryRays {
  std::vector<Ray> rays;
  std::vector<std::uint32_t> from;  // per ray: its primary hit's index in HitPaths::paths
  FloatRays frays;
  double t_max = INFINITY;
};

// The node paths of the DAG's primary hits (trace_ray's `path`), which the secondary rays of a
// hit start from, as in render(): paths[index[i]] for each pixel i that hit.
struct HitPaths {
  std::vector<StartNode<NodeRef>> paths;
  std::vector<std::uint32_t> index;  // per pixel
};

// The paths of the hits in `hits` (the primary rays traced again, untimed; each hit must come
// out the same).
HitPaths hit_paths(const Dag& dag, const std::vector<Ray>& rays, const std::vector<RayHit>& hits) {
  HitPaths hp;
  hp.index.assign(hits.size(), 0);
  for (std::size_t i = 0; i < hits.size(); ++i) {
    if (!hits[i].hit) continue;
    hp.index[i] = static_cast<std::uint32_t>(hp.paths.size());
    hp.paths.emplace_back();
    const RayHit h = visit_view(
        dag, [&](const auto& v) { return trace_ray(v, rays[i], {}, nullptr, &hp.paths.back()); });
    if (h.slot != hits[i].slot || h.t != hits[i].t) {
      fmt::print(stderr, "voxdag_bench_render: pixel {} hit differs when traced again\n", i);
      std::exit(1);
    }
  }
  return hp;
}

void push_secondary(SecondaryRays& s, const Ray& r, std::uint32_t from) {
  s.from.push_back(from);
  s.rays.push_back(r);
  for (int a = 0; a < 3; ++a) {
    s.frays.org.push_back(static_cast<float>(r.origin[a]));
    s.frays.dir.push_back(static_cast<float>(r.dir[a]));
  }
}

// One shadow ray per primary hit whose face is turned to the light.
SecondaryRays make_shadow_rays(const Dag& dag, const std::vector<Ray>& rays,
                               const std::vector<RayHit>& hits, const HitPaths& hp,
                               std::uint32_t up) {
  SecondaryRays s;
  const Vec3 l = light_direction(up);
  for (std::size_t i = 0; i < hits.size(); ++i) {
    const RayHit& h = hits[i];
    if (!h.hit || l[h.axis] * h.normal <= 0) continue;
    push_secondary(s, Ray{secondary_origin(rays[i], h, dag.levels()), l}, hp.index[i]);
  }
  return s;
}

// `per_hit` AO rays per primary hit (sample 0 of each pixel), of length `range`.
SecondaryRays make_ao_rays(const Dag& dag, const std::vector<Ray>& rays,
                           const std::vector<RayHit>& hits, const HitPaths& hp, std::uint32_t w,
                           std::uint32_t per_hit, double range) {
  SecondaryRays s;
  s.t_max = range;
  for (std::size_t i = 0; i < hits.size(); ++i) {
    const RayHit& h = hits[i];
    if (!h.hit) continue;
    const Vec3 o = secondary_origin(rays[i], h, dag.levels());
    const auto px = static_cast<std::uint32_t>(i % w), py = static_cast<std::uint32_t>(i / w);
    for (std::uint32_t j = 0; j < per_hit; ++j) {
      push_secondary(s, Ray{o, ao_direction(h, px, py, 0, j, per_hit)}, hp.index[i]);
    }
  }
  return s;
}

template <class F>
void for_chunks(tbb::task_arena& arena, std::size_t n, F&& f) {
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t i = r.begin(); i < r.end(); ++i) f(i);
                      });
  });
}

// The any-hit queries of `s`, each starting in its primary hit's path (`paths`, as render()
// does), or from the root (null).
template <class V>
double dag_occluded(const V& view, const SecondaryRays& s, const HitPaths* paths,
                    tbb::task_arena& arena, std::vector<std::uint8_t>& out) {
  TraceOptions opt;
  opt.t_max = s.t_max;
  const auto t0 = Clock::now();
  for_chunks(arena, s.rays.size(), [&](std::size_t i) {
    out[i] = occluded_ray(view, s.rays[i], opt, paths ? &paths->paths[s.from[i]] : nullptr);
  });
  return seconds_since(t0);
}

double dag_occluded_any(const Dag& dag, const SecondaryRays& s, const HitPaths* paths,
                        tbb::task_arena& arena, std::vector<std::uint8_t>& out) {
  if (dag.index_variant() == IndexVariant::kPrefix)
    return dag_occluded(PrefixView(dag), s, paths, arena, out);
  return dag_occluded(CountsView(dag), s, paths, arena, out);
}

double embree_occluded1(const EmbreeScene& e, const SecondaryRays& s, tbb::task_arena& arena,
                        std::vector<std::uint8_t>& out) {
  const auto t0 = Clock::now();
  const auto tfar = static_cast<float>(s.t_max);
  for_chunks(arena, s.rays.size(), [&](std::size_t i) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay r;
    r.org_x = s.frays.org[3 * i];
    r.org_y = s.frays.org[3 * i + 1];
    r.org_z = s.frays.org[3 * i + 2];
    r.dir_x = s.frays.dir[3 * i];
    r.dir_y = s.frays.dir[3 * i + 1];
    r.dir_z = s.frays.dir[3 * i + 2];
    r.tnear = 0;
    r.tfar = tfar;
    r.time = 0;
    r.mask = ~0u;
    r.id = 0;
    r.flags = 0;
    rtcOccluded1(e.scene, &ctx, &r);
    out[i] = r.tfar < 0;  // Embree sets tfar to -inf when the ray is occluded
  });
  return seconds_since(t0);
}

// Share of rays on which the two any-hit answers agree (1 when there are none).
double agree_share(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  std::size_t same = 0;
  for (std::size_t i = 0; i < a.size(); ++i) same += a[i] == b[i];
  return a.empty() ? 1.0 : static_cast<double>(same) / static_cast<double>(a.size());
}

struct View {
  std::string name;
  Camera camera;
};

std::vector<View> make_views(const Dag& dag, std::uint32_t up) {
  const Bounds b = occupied_bounds(dag);
  std::vector<View> v;
  v.push_back({"front", auto_camera(b, dag.resolution(), ViewName::kFront, 50, 1.0, up)});
  v.push_back({"iso", auto_camera(b, dag.resolution(), ViewName::kIso, 50, 1.0, up)});
  v.push_back({"top", auto_camera(b, dag.resolution(), ViewName::kTop, 50, 1.0, up)});
  v.push_back({"close", bench::close_camera(v[1].camera)});
  return v;
}

std::string camera_string(const Camera& c) {
  return fmt::format("{:.2f},{:.2f},{:.2f},{:.2f},{:.2f},{:.2f},{:.0f},{:.0f},{:.0f}", c.eye[0],
                     c.eye[1], c.eye[2], c.target[0], c.target[1], c.target[2], c.up[0], c.up[1],
                     c.up[2]);
}

double mib(double bytes) {
  return bytes / (1024.0 * 1024.0);
}

int fail_with(const Error& e) {
  fmt::print(stderr, "voxdag_bench_render: {}\n", e.to_string());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 5;
  std::uint32_t size = 1024;
  unsigned threads = 0;
  std::string json_path, md_path;
  struct Input {
    std::string path, label, up;  // up: "x", "y", "z", or empty for the file's META
  };
  std::vector<Input> files;
  std::string up_option;
  bool with_embree = true, other_codecs = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) {
      runs = std::max(1, std::stoi(argv[++i]));
    } else if (a == "--size" && i + 1 < argc) {
      size = static_cast<std::uint32_t>(std::clamp(std::stoi(argv[++i]), 16, 8192));
    } else if (a == "--threads" && i + 1 < argc) {
      threads = static_cast<unsigned>(std::max(0, std::stoi(argv[++i])));
    } else if (a == "--json" && i + 1 < argc) {
      json_path = argv[++i];
    } else if (a == "--up" && i + 1 < argc) {
      up_option = argv[++i];
      if (up_option == "meta") up_option.clear();
    } else if (a == "--md" && i + 1 < argc) {
      md_path = argv[++i];
    } else if (a == "--no-embree") {
      with_embree = false;
    } else if (a == "--raw-only") {
      other_codecs = false;
    } else if (a == "--help" || a == "-h") {
      fmt::print(
          "usage: voxdag_bench_render [--runs N] [--size S] [--threads T] [--json OUT.json] "
          "[--md OUT.md] [--up x|y|z|meta] [--no-embree] [--raw-only] FILE.vdag[=LABEL] ...\n");
      return 0;
    } else if (!a.empty() && a[0] == '-') {
      fmt::print(stderr, "voxdag_bench_render: unknown option {}\n", a);
      return 2;
    } else {
      const std::size_t eq = a.find('=');
      const std::string path = a.substr(0, eq);
      files.push_back(
          {path,
           eq == std::string::npos ? std::filesystem::path(path).stem().string() : a.substr(eq + 1),
           up_option});
    }
  }
  if (files.empty()) {
    fmt::print(stderr, "voxdag_bench_render: no .vdag file given (see --help)\n");
    return 2;
  }
  tbb::task_arena arena(threads ? static_cast<int>(threads) : tbb::task_arena::automatic);
  const unsigned nthreads = static_cast<unsigned>(arena.max_concurrency());
  const std::uint32_t w = size, h = size;
  const std::size_t npix = static_cast<std::size_t>(w) * h;
  const auto first_png = std::filesystem::temp_directory_path() /
                         fmt::format("voxdag_bench_render_{}.png", static_cast<long>(getpid()));

  nlohmann::json out = nlohmann::json::array();
  std::string md = fmt::format(
      "# Ray casting: DAG caster vs Embree 3\n\n{}x{} primary rays, {} threads, medians of {} "
      "runs; Mrays/s are wall clock.\n\n",
      w, h, nthreads, runs);

  for (const auto& [path, label, up_name] : files) {
    // Time to first image: open the file, render the default (iso) view, write the PNG.
    const auto t_first = Clock::now();
    auto scene = Scene::open(path);
    if (!scene) return fail_with(scene.error());
    RenderSettings first;
    first.width = w;
    first.height = h;
    first.threads = threads;
    if (!up_name.empty()) {
      if (auto u = parse_up_axis(up_name)) first.up_axis = *u;
    } else if (auto u = metadata_up_axis(scene->metadata_json()); u && *u) {
      first.up_axis = **u;
    }
    auto first_img = render(scene->dag(), scene->colors(), first);
    if (!first_img) return fail_with(first_img.error());
    if (auto ok = write_color_png(first_png, *first_img); !ok) return fail_with(ok.error());
    const double first_image_s = seconds_since(t_first);
    std::filesystem::remove(first_png);

    const Dag& dag = scene->dag();
    // Up axis of the views: --up before the file, else the file's META, else z.
    std::uint32_t up = 2;
    if (!up_name.empty()) {
      auto u = parse_up_axis(up_name);
      if (!u) return fail_with(u.error());
      up = *u;
    } else {
      auto u = metadata_up_axis(scene->metadata_json());
      if (!u) return fail_with(with_file(u.error(), path));
      up = u->value_or(2);
    }
    // Raw and vbr colors of the same DAG (re-encoded in memory when the file has another codec).
    auto open_recoded = [&](const std::string& spec) -> Result<Scene> {
      auto c = scene->recode(spec);
      VOXDAG_RETURN_IF_ERROR(c);
      return Scene::from_contents(std::move(c->contents));
    };
    std::optional<Scene> raw_scene, vbr_scene, block_scene;
    if (scene->codec() != "raw") {
      auto s = open_recoded("raw");
      if (!s) return fail_with(s.error());
      raw_scene.emplace(std::move(*s));
    }
    if (other_codecs && scene->codec() != "vbr") {
      auto s = open_recoded("vbr");
      if (!s) return fail_with(s.error());
      vbr_scene.emplace(std::move(*s));
    }
    if (other_codecs && scene->codec() != "block") {
      auto s = open_recoded("block");
      if (!s) return fail_with(s.error());
      block_scene.emplace(std::move(*s));
    }
    const Scene& raw = raw_scene ? *raw_scene : *scene;
    const Scene& vbr = vbr_scene ? *vbr_scene : *scene;
    const Scene& blk = block_scene ? *block_scene : *scene;
    // The vbr colors' MiB: NaN (null in JSON) under --raw-only on a file that is not vbr.
    const bool has_vbr = other_codecs || scene->codec() == "vbr";
    const double vbr_mib = has_vbr ? mib(vbr.colors().memory_bytes()) : NAN;

    // Without Embree (--no-embree) a scene with no faces stands in: its figures are not printed
    // as measurements (nan / null), and nothing is traced through it.
    auto embree = std::make_unique<EmbreeScene>();
    embree->vertices.push_back(0);
    if (with_embree) {
      embree = build_embree(dag, scene->voxels().codes, nthreads, arena);
      if (!embree) {
        fmt::print(stderr, "voxdag_bench_render: rtcNewDevice failed\n");
        return 1;
      }
    }
    const std::uint64_t nquads = embree->face_voxel.size();

    nlohmann::json js{{"scene", label},
                      {"file", path},
                      {"resolution", dag.resolution()},
                      {"voxels", dag.voxel_count()},
                      {"index", dag.index_variant() == IndexVariant::kPrefix ? "prefix" : "counts"},
                      {"up_axis", std::string(1, "xyz"[up])},
                      {"mips", dag.mips()},
                      {"width", w},
                      {"height", h},
                      {"threads", nthreads},
                      {"runs", runs},
                      {"dag_bytes", dag.byte_size()},
                      {"raw_color_bytes", raw.colors().memory_bytes()},
                      {"vbr_color_bytes", has_vbr ? nlohmann::json(vbr.colors().memory_bytes())
                                                  : nlohmann::json(nullptr)},
                      {"block_color_bytes", blk.colors().memory_bytes()},
                      {"embree_quads", nquads},
                      {"embree_vertices", (embree->vertices.size() - 1) / 3},
                      {"embree_geometry_bytes", embree->geometry_bytes()},
                      {"embree_bvh_bytes", embree->bvh_bytes},
                      {"embree_build_peak_bytes", embree->build_peak_bytes},
                      {"embree_face_extraction_seconds", embree->extract_seconds},
                      {"embree_bvh_build_seconds", embree->build_seconds},
                      {"dag_first_image_seconds", first_image_s}};
    if (!with_embree) {
      for (const char* k : {"embree_quads", "embree_vertices", "embree_geometry_bytes",
                            "embree_bvh_bytes", "embree_build_peak_bytes",
                            "embree_face_extraction_seconds", "embree_bvh_build_seconds"})
        js[k] = nullptr;
    }
    const double dag_mem = static_cast<double>(dag.byte_size() + raw.colors().memory_bytes());
    const double emb_mem = static_cast<double>(embree->geometry_bytes() + embree->bvh_bytes);
    fmt::print(
        "\n{}: {}^3, {} voxels, {} index{}, up {}; DAG {:.3f} MiB + colors raw {:.1f} / vbr {:.1f} "
        "MiB; "
        "Embree {} quads: {:.1f} MiB quads+vertices + {:.1f} MiB BVH (peak {:.1f} MiB during "
        "build), faces {:.2f} s, BVH build {:.2f} s; DAG time to first image {:.2f} s\n",
        label, dag.resolution(), dag.voxel_count(), js["index"].get<std::string>(),
        dag.mips() ? "+mips" : "", "xyz"[up], mib(dag.byte_size()),
        mib(raw.colors().memory_bytes()), vbr_mib, nquads, mib(embree->geometry_bytes()),
        mib(embree->bvh_bytes), mib(embree->build_peak_bytes), embree -> extract_seconds,
        embree -> build_seconds, first_image_s);
    md += fmt::format(
        "## {} ({}³, {} voxels, {} index{}, {} up)\n\n"
        "| memory | MiB |\n|---|---|\n| DAG | {:.3f} |\n| colors raw | {:.2f} |\n"
        "| colors vbr | {:.2f} |\n| DAG + raw colors | {:.2f} |\n"
        "| Embree quads + vertices ({} quads) | {:.2f} |\n| Embree BVH | {:.2f} |\n"
        "| Embree quads + BVH | {:.2f} |\n| Embree peak during build (BVH side) | {:.2f} |\n\n"
        "Embree: face extraction {:.2f} s, BVH build {:.2f} s. DAG time to first image (open, "
        "render iso, PNG written): {:.2f} s.\n\n",
        label, dag.resolution(), dag.voxel_count(), js["index"].get<std::string>(),
        dag.mips() ? " + mips" : "", "xyz"[up], mib(dag.byte_size()),
        mib(raw.colors().memory_bytes()), vbr_mib, mib(dag_mem), nquads,
        mib(embree->geometry_bytes()), mib(embree->bvh_bytes), mib(emb_mem),
        mib(embree->build_peak_bytes), embree -> extract_seconds, embree -> build_seconds,
        first_image_s);

    const char* head =
        "{:<6} {:>5} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} {:>7} {:>7} "
        "{:>6}\n";
    fmt::print(fmt::runtime(head), "view", "hit%", "DAG", "DAG-nb", "E-1", "E-8", "E-16", "DAG/E1",
               "DAG/Ebst", "agree%", "rnd-raw", "rnd-vbr", "vbr+%", "rnd-lod", "rnd-blk", "blk+%");
    md +=
        "| view | hit % | DAG trace | DAG without beam | Embree 1 | Embree 8 | Embree 16 | DAG / "
        "Embree 1 | DAG / "
        "best Embree | same voxel % | same hit/miss % | render raw | render vbr | vbr over raw | "
        "render LOD 1 px | render block | block over raw |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";

    nlohmann::json jviews = nlohmann::json::array(), jvariant = nlohmann::json::array();
    std::string secondary_md, secondary_txt, variant_md, variant_txt;
    const Bounds bounds = occupied_bounds(dag);
    for (const View& view : make_views(dag, up)) {
      std::vector<Ray> rays(npix);
      FloatRays frays;
      frays.org.resize(3 * npix);
      frays.dir.resize(3 * npix);
      for (std::uint32_t py = 0; py < h; ++py) {
        for (std::uint32_t px = 0; px < w; ++px) {
          const std::size_t i = static_cast<std::size_t>(py) * w + px;
          rays[i] = camera_ray(view.camera, w, h, px, py);
          for (int a = 0; a < 3; ++a) {
            frays.org[3 * i + a] = static_cast<float>(rays[i].origin[a]);
            frays.dir[3 * i + a] = static_cast<float>(rays[i].dir[a]);
          }
        }
      }
      const CameraFrame frame = camera_frame(view.camera, w, h);
      std::vector<RayHit> dhits(npix), dhits_plain(npix);
      EmbreeHits e1{std::vector<std::uint32_t>(npix), std::vector<float>(npix)}, e8 = e1, e16 = e1;
      RenderSettings rs;
      rs.width = w;
      rs.height = h;
      rs.camera = view.camera;
      rs.threads = threads;
      RenderSettings lod = rs;
      lod.lod_pixels = 1;
      // The stored variant, traced through its own view (null for a plain file).
      const PackedDag* packed = scene->contents().variant.get();
      RenderSettings rs_packed = rs;
      rs_packed.geometry = packed;
      std::vector<RayHit> phits(packed ? npix : 0);
      std::vector<double> t_dag, t_plain, t_e1, t_e8, t_e16, t_raw, t_vbr, t_lod, t_blk;
      std::vector<double> t_pdag, t_praw;
      for (int r = 0; r < runs; ++r) {
        t_dag.push_back(dag_trace_any(dag, rays, w, h, &frame, arena, dhits));
        if (packed) {
          t_pdag.push_back(dag_trace(PackedView(*packed), rays, w, h, &frame, arena, phits));
          auto pr = render(raw.dag(), raw.colors(), rs_packed);
          if (!pr) return fail_with(pr.error());
          t_praw.push_back(pr->seconds);
        }
        t_plain.push_back(dag_trace_any(dag, rays, w, h, nullptr, arena, dhits_plain));
        if (with_embree) {
          t_e1.push_back(embree_trace1(*embree, frays, w, h, arena, e1));
          t_e8.push_back(embree_trace_packets<8>(*embree, frays, w, h, arena, e8));
          t_e16.push_back(embree_trace_packets<16>(*embree, frays, w, h, arena, e16));
        }
        auto a = render(raw.dag(), raw.colors(), rs);
        if (!a) return fail_with(a.error());
        t_raw.push_back(a->seconds);
        if (other_codecs) {
          auto b = render(vbr.dag(), vbr.colors(), rs);
          if (!b) return fail_with(b.error());
          t_vbr.push_back(b->seconds);
          auto k = render(blk.dag(), blk.colors(), rs);
          if (!k) return fail_with(k.error());
          t_blk.push_back(k->seconds);
        }
        if (dag.mips()) {
          auto c = render(raw.dag(), raw.colors(), lod);
          if (!c) return fail_with(c.error());
          t_lod.push_back(c->seconds);
        }
      }
      // Shadow and AO rays from the DAG's primary hits (4 AO rays per hit, the default range).
      // The DAG's rays start in their hit's node path (as in render()), and again from the root.
      const HitPaths paths = hit_paths(dag, rays, dhits);
      const SecondaryRays shadow = make_shadow_rays(dag, rays, dhits, paths, up);
      const SecondaryRays ao =
          make_ao_rays(dag, rays, dhits, paths, w, 4, default_ao_range(bounds));
      std::vector<std::uint8_t> ds(shadow.rays.size()), es(ds.size()), da(ao.rays.size()),
          ea(da.size()), ds_root(ds.size()), da_root(da.size());
      std::vector<double> t_ds, t_es, t_da, t_ea, t_ds_root, t_da_root;
      for (int r = 0; r < runs; ++r) {
        t_ds.push_back(dag_occluded_any(dag, shadow, &paths, arena, ds));
        t_ds_root.push_back(dag_occluded_any(dag, shadow, nullptr, arena, ds_root));
        if (with_embree) t_es.push_back(embree_occluded1(*embree, shadow, arena, es));
        t_da.push_back(dag_occluded_any(dag, ao, &paths, arena, da));
        t_da_root.push_back(dag_occluded_any(dag, ao, nullptr, arena, da_root));
        if (with_embree) t_ea.push_back(embree_occluded1(*embree, ao, arena, ea));
      }
      if (ds != ds_root || da != da_root) {
        fmt::print(stderr, "voxdag_bench_render: the hit paths changed an any-hit answer in {}\n",
                   view.name);
        return 1;
      }
      // A figure not measured (Embree or a codec left out): nan, which JSON writes as null.
      constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
      auto rate_n = [&](std::size_t n, const std::vector<double>& t) {
        if (t.empty()) return kNone;
        return n == 0 ? 0.0 : static_cast<double>(n) / 1e6 / median(t);
      };
      auto ratio = [&](double x, double y) { return y > 0 ? x / y : (y == 0 ? 0.0 : kNone); };
      const double ds_r = rate_n(ds.size(), t_ds), es_r = rate_n(es.size(), t_es),
                   da_r = rate_n(da.size(), t_da), ea_r = rate_n(ea.size(), t_ea),
                   dsr_r = rate_n(ds.size(), t_ds_root), dar_r = rate_n(da.size(), t_da_root);
      const double agree_s = with_embree ? agree_share(ds, es) : kNone,
                   agree_a = with_embree ? agree_share(da, ea) : kNone;
      secondary_md += fmt::format(
          "| {} | {} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {:.2f}% | {} | {:.2f} | {:.2f} | {:.2f} "
          "| "
          "{:.2f} | {:.2f}% |\n",
          view.name, ds.size(), ds_r, dsr_r, es_r, ratio(ds_r, es_r), 100 * agree_s, da.size(),
          da_r, dar_r, ea_r, ratio(da_r, ea_r), 100 * agree_a);
      secondary_txt += fmt::format(
          "{:<6} shadow {:>8} rays DAG {:>6.2f} (root {:>6.2f}) E-occ1 {:>6.2f} ratio {:>5.2f} "
          "agree {:>6.2f}% | AO {:>8} rays DAG {:>6.2f} (root {:>6.2f}) E-occ1 {:>6.2f} ratio "
          "{:>5.2f} agree {:>6.2f}%\n",
          view.name, ds.size(), ds_r, dsr_r, es_r, ratio(ds_r, es_r), 100 * agree_s, da.size(),
          da_r, dar_r, ea_r, ratio(da_r, ea_r), 100 * agree_a);

      std::uint64_t hits = 0;
      for (const RayHit& x : dhits) hits += x.hit;
      const Agreement none{kNone, kNone};
      const Agreement ag = with_embree ? compare(dag, dhits, *embree, e1) : none;
      const Agreement ag8 = with_embree ? compare(dag, dhits, *embree, e8) : none;
      const Agreement ag16 = with_embree ? compare(dag, dhits, *embree, e16) : none;
      const double mr = static_cast<double>(npix) / 1e6;
      auto rate = [&](const std::vector<double>& t) { return t.empty() ? kNone : mr / median(t); };
      const std::size_t beam_diff = hit_differences(dhits, dhits_plain);
      if (beam_diff != 0) {
        fmt::print(stderr, "voxdag_bench_render: the beam changed {} hits in view {}\n", beam_diff,
                   view.name);
        return 1;
      }
      if (packed) {
        if (const std::size_t d = hit_differences(dhits, phits); d != 0) {
          fmt::print(stderr, "voxdag_bench_render: the {} view changed {} hits in view {}\n",
                     dag_variant_name(packed->variant()), d, view.name);
          return 1;
        }
        const double pt = rate(t_pdag), pr = rate(t_praw), dt = rate(t_dag), rr = rate(t_raw);
        variant_txt += fmt::format(
            "{:<6} {} view: trace {:>6.2f} Mrays/s ({:.3f}x the plain DAG's {:.2f}), render raw "
            "{:>6.2f} ({:.3f}x {:.2f}); hits identical\n",
            view.name, dag_variant_name(packed->variant()), pt, pt / dt, dt, pr, pr / rr, rr);
        variant_md +=
            fmt::format("| {} | {:.2f} | {:.2f} | **{:.3f}** | {:.2f} | {:.2f} | {:.3f} |\n",
                        view.name, dt, pt, pt / dt, rr, pr, pr / rr);
        jvariant.push_back({{"view", view.name},
                            {"variant", dag_variant_name(packed->variant())},
                            {"trace_mrays", pt},
                            {"trace_over_plain", pt / dt},
                            {"render_raw_mrays", pr},
                            {"render_raw_over_plain", pr / rr},
                            {"seconds", {{"trace", t_pdag}, {"render_raw", t_praw}}}});
      }
      const double plain_r = rate(t_plain);
      const double dag_r = rate(t_dag), e1_r = rate(t_e1), e8_r = rate(t_e8), e16_r = rate(t_e16),
                   raw_r = rate(t_raw), vbr_r = rate(t_vbr), lod_r = rate(t_lod);
      const double best = std::max({e1_r, e8_r, e16_r});
      const double vbr_over = other_codecs ? median(t_vbr) / median(t_raw) - 1 : kNone;
      const double blk_r = rate(t_blk),
                   blk_over = other_codecs ? median(t_blk) / median(t_raw) - 1 : kNone;
      const double hit_pct = 100.0 * static_cast<double>(hits) / static_cast<double>(npix);
      fmt::print(
          "{:<6} {:>5.1f} {:>7.2f} {:>7.2f} {:>7.2f} {:>7.2f} {:>7.2f} {:>7.2f} {:>7.2f} {:>7.2f} "
          "{:>7.2f} {:>7.2f} {:>6.1f} {:>7} {:>7.2f} {:>6.1f}\n",
          view.name, hit_pct, dag_r, plain_r, e1_r, e8_r, e16_r, dag_r / e1_r, dag_r / best,
          100 * ag.voxel, raw_r, vbr_r, 100 * vbr_over,
          dag.mips() ? fmt::format("{:.2f}", lod_r) : std::string("-"), blk_r, 100 * blk_over);
      md += fmt::format(
          "| {} | {:.1f} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | "
          "{:.2f} | {:.2f} | {:.2f} | {:+.1f}% | {} | {:.2f} | {:+.1f}% |\n",
          view.name, hit_pct, dag_r, plain_r, e1_r, e8_r, e16_r, dag_r / e1_r, dag_r / best,
          100 * ag.voxel, 100 * ag.hit_miss, raw_r, vbr_r, 100 * vbr_over,
          dag.mips() ? fmt::format("{:.2f}", lod_r) : std::string("-"), blk_r, 100 * blk_over);
      jviews.push_back({{"view", view.name},
                        {"camera", camera_string(view.camera)},
                        {"hit_share", hit_pct / 100},
                        {"dag_trace_mrays", dag_r},
                        {"dag_trace_no_beam_mrays", plain_r},
                        {"embree1_mrays", e1_r},
                        {"embree8_mrays", e8_r},
                        {"embree16_mrays", e16_r},
                        {"dag_over_embree1", dag_r / e1_r},
                        {"dag_over_best_embree", dag_r / best},
                        {"agree_voxel_embree1", ag.voxel},
                        {"agree_hit_embree1", ag.hit_miss},
                        {"agree_voxel_embree8", ag8.voxel},
                        {"agree_voxel_embree16", ag16.voxel},
                        {"render_raw_mrays", raw_r},
                        {"render_vbr_mrays", vbr_r},
                        {"vbr_over_raw", vbr_over},
                        {"render_block_mrays", blk_r},
                        {"block_over_raw", blk_over},
                        {"render_lod1_mrays", dag.mips() ? nlohmann::json(lod_r) : nullptr},
                        {"shadow_rays", ds.size()},
                        {"dag_shadow_mrays", ds_r},
                        {"dag_shadow_from_root_mrays", dsr_r},
                        {"embree_occluded1_shadow_mrays", es_r},
                        {"agree_shadow", agree_s},
                        {"ao_rays", da.size()},
                        {"ao_range", ao.t_max},
                        {"dag_ao_mrays", da_r},
                        {"dag_ao_from_root_mrays", dar_r},
                        {"embree_occluded1_ao_mrays", ea_r},
                        {"agree_ao", agree_a},
                        {"seconds",
                         {{"dag", t_dag},
                          {"dag_no_beam", t_plain},
                          {"embree1", t_e1},
                          {"embree8", t_e8},
                          {"embree16", t_e16},
                          {"render_raw", t_raw},
                          {"render_vbr", t_vbr},
                          {"render_block", t_blk},
                          {"render_lod1", t_lod},
                          {"dag_shadow", t_ds},
                          {"dag_shadow_from_root", t_ds_root},
                          {"dag_ao_from_root", t_da_root},
                          {"embree_occluded1_shadow", t_es},
                          {"dag_ao", t_da},
                          {"embree_occluded1_ao", t_ea}}}});
    }
    fmt::print("{}{}", secondary_txt, variant_txt);
    if (!variant_md.empty()) {
      md += fmt::format(
          "\nThe stored DAG variant ({}) through its PackedView, against the plain DAG (the DAG "
          "trace and raw render columns above), same runs, Mrays/s:\n\n"
          "| view | plain trace | variant trace | variant / plain | plain render raw | variant "
          "render raw | variant / plain |\n|---|---|---|---|---|---|---|\n",
          dag_variant_name(scene->contents().variant->variant()));
      md += variant_md;
      js["variant_views"] = jvariant;
    }
    md +=
        "\nShadow and AO rays (any-hit) from the DAG's primary hits, DAG `occluded_ray` (from "
        "the hit's node path, as render() traces them, and from the root) vs Embree "
        "`rtcOccluded1` on the same rays (4 AO rays per hit), Mrays/s:\n\n"
        "| view | shadow rays | DAG | DAG from root | Embree occluded1 | DAG / Embree | same "
        "answer | AO rays | DAG | DAG from root | Embree occluded1 | DAG / Embree | same answer "
        "|\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n" +
        secondary_md;
    js["views"] = jviews;
    out.push_back(js);
    md += "\nMrays/s. Cameras (`--camera` of `voxdag render`, fov 50):\n\n";
    for (const auto& v : jviews) {
      md +=
          fmt::format("- {}: `{}`\n", v["view"].get<std::string>(), v["camera"].get<std::string>());
    }
    md += "\n";
  }
  auto write_text = [](const std::string& p, const std::string& text) -> bool {
    auto ok = write_file_atomic(
        p, std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
    if (!ok) {
      fmt::print(stderr, "voxdag_bench_render: {}\n", ok.error().to_string());
      return false;
    }
    fmt::print("wrote {}\n", p);
    return true;
  };
  if (!json_path.empty() && !write_text(json_path, out.dump(2) + "\n")) return 1;
  if (!md_path.empty() && !write_text(md_path, md)) return 1;
  return 0;
}
