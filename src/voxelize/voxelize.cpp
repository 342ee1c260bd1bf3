// Surface voxelization streamed by sub-volume: the triangles are binned to the cubic sub-volumes
// ("chunks") they touch; each chunk is voxelized on one thread into dense per-cell accumulators
// (SAT enumeration of the covered cells, exact pieces and their colors), several chunks at a time,
// and the chunks are handed to the caller in Morton order.
#include "voxdag/voxelize.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>

#include <fmt/format.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>

#include "core/vec3.hpp"
#include "voxdag/io.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/srgb.hpp"
#include "voxelize/chunk_voxelizer.hpp"
#include "voxelize/texture.hpp"

namespace voxdag {
namespace {

using namespace vec3;
using voxelizer::cell_hi;
using voxelizer::cell_lo;
using voxelizer::ChunkOutput;
using voxelizer::ChunkVoxelizer;
using voxelizer::Context;

// Default and largest chunk edge in cells. A worker holds 16 bytes per cell of its chunk:
// 4 MiB at 64³, which stays in the caches while the chunk's triangles are drawn into it.
constexpr std::uint32_t kDefaultChunk = 64;
constexpr std::uint32_t kMaxChunk = 128;
// Chunk codes take the upper 32 bits of a bin key, triangle indices the lower 32.
constexpr std::uint32_t kMaxChunksPerAxis = 1024;

bool is_power_of_two(std::uint32_t v) {
  return v && !(v & (v - 1));
}

std::uint32_t log2u(std::uint32_t v) {
  return static_cast<std::uint32_t>(std::countr_zero(v));
}

// The chunks (lo..hi per axis, in chunks) holding cells that the grid-space triangle q's box
// touches; false when none.
bool chunk_range(const Context& ctx, const V3 q[3], std::int64_t lo[3], std::int64_t hi[3]) {
  const double nmax = static_cast<double>(ctx.n);
  const std::int64_t last = static_cast<std::int64_t>(ctx.n) - 1;
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::max<std::int64_t>(0, cell_lo(std::min({q[0][a], q[1][a], q[2][a]}), nmax));
    hi[a] = std::min(last, cell_hi(std::max({q[0][a], q[1][a], q[2][a]}), nmax));
    if (lo[a] > hi[a]) return false;
    lo[a] >>= ctx.chunk_bits;
    hi[a] >>= ctx.chunk_bits;
  }
  return true;
}

// Appends the bin key of triangle `tri` (grid-space corners q) for every chunk of lo..hi whose
// box, grown by a hundredth of a cell, it overlaps (SAT; no test when lo..hi is one chunk).
void bin_overlapped_chunks(const Context& ctx, std::uint32_t tri, const V3 q[3],
                           const std::int64_t lo[3], const std::int64_t hi[3],
                           std::vector<std::uint64_t>& keys) {
  const bool one = lo[0] == hi[0] && lo[1] == hi[1] && lo[2] == hi[2];
  const std::array<std::array<double, 3>, 3> t = {q[0], q[1], q[2]};
  const double c = ctx.chunk;
  const std::array<double, 3> half = {0.5 * c + 0.01, 0.5 * c + 0.01, 0.5 * c + 0.01};
  for (std::int64_t z = lo[2]; z <= hi[2]; ++z) {
    for (std::int64_t y = lo[1]; y <= hi[1]; ++y) {
      for (std::int64_t x = lo[0]; x <= hi[0]; ++x) {
        if (!one) {
          const std::array<double, 3> center = {(x + 0.5) * c, (y + 0.5) * c, (z + 0.5) * c};
          if (!triangle_box_overlap(center, half, t)) continue;
        }
        const std::uint64_t code =
            morton_encode3(static_cast<std::uint32_t>(x), static_cast<std::uint32_t>(y),
                           static_cast<std::uint32_t>(z));
        keys.push_back(code << 32 | tri);
      }
    }
  }
}

// The per-thread key lists in one vector, sorted (the lists are emptied).
std::vector<std::uint64_t> merge_sorted(
    tbb::enumerable_thread_specific<std::vector<std::uint64_t>>& local, tbb::task_arena& arena) {
  std::vector<std::uint64_t> keys;
  std::size_t count = 0;
  for (const auto& l : local) count += l.size();
  keys.reserve(count);
  for (auto& l : local) {
    keys.insert(keys.end(), l.begin(), l.end());
    l = {};
  }
  arena.execute([&] { tbb::parallel_sort(keys.begin(), keys.end()); });
  return keys;
}

// Bin keys (chunk code << 32 | triangle), sorted: every triangle listed under every chunk whose
// box it overlaps (SAT against the chunk box grown by a hundredth of a cell).
std::vector<std::uint64_t> bin_triangles(const Context& ctx, tbb::task_arena& arena) {
  const std::size_t total = ctx.mesh->triangles.size();
  tbb::enumerable_thread_specific<std::vector<std::uint64_t>> local;
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, total, 1024), [&](const auto& r) {
      auto& keys = local.local();
      V3 q[3];
      std::int64_t lo[3], hi[3];
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        const auto tri = static_cast<std::uint32_t>(i);
        if (ctx.grid_triangle(tri, q) && chunk_range(ctx, q, lo, hi))
          bin_overlapped_chunks(ctx, tri, q, lo, hi, keys);
      }
    });
  });
  return merge_sorted(local, arena);
}

// What voxelize_stream works with once its settings are checked.
struct Plan {
  std::uint32_t n = 0, chunk = 0;  // resolution and chunk edge in cells
  VoxelBounds bounds;
};

// Resolution, chunk size, the mesh (validate, triangle count) and the bounds (given, or the
// mesh's bounding cube). Errors: kInvalidArgument, kTooLarge, Mesh::validate's, kEmpty.
Result<Plan> plan_voxelization(const Mesh& mesh, const VoxelizeSettings& settings) {
  Plan p;
  p.n = settings.resolution;
  const std::uint32_t n = p.n;
  if (!is_power_of_two(n) || n < 4 || n > 65536) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("resolution {} is not a power of two in [4, 65536]", n));
  }
  p.chunk = settings.chunk_size ? settings.chunk_size : std::min(n, kDefaultChunk);
  if (!is_power_of_two(p.chunk) || p.chunk < 4 || p.chunk > std::min(n, kMaxChunk) ||
      n / p.chunk > kMaxChunksPerAxis) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("chunk size {} is not a power of two in [4, min({}, {})] with at most "
                            "{} chunks per axis",
                            p.chunk, n, kMaxChunk, kMaxChunksPerAxis));
  }
  VOXDAG_RETURN_IF_ERROR(mesh.validate());
  if (mesh.triangles.size() > std::numeric_limits<std::uint32_t>::max()) {
    return fail(ErrorCode::kTooLarge, "more than 2^32 triangles");
  }
  if (settings.bounds) {
    p.bounds = *settings.bounds;
    const VoxelBounds& b = p.bounds;
    if (!std::isfinite(b.size) || !(b.size > 0) || !std::isfinite(b.min[0]) ||
        !std::isfinite(b.min[1]) || !std::isfinite(b.min[2])) {
      return fail(ErrorCode::kInvalidArgument, "bounds need a finite min corner and size > 0");
    }
  } else {
    VOXDAG_ASSIGN_OR_RETURN(p.bounds, mesh_bounding_cube(mesh));
  }
  return p;
}

// The voxelizers' shared state: grid transform, chunking, and the textures' mip chains (built in
// parallel; images of alpha-tested materials get alpha-weighted colors, texture.hpp build_mips).
void make_context(const Mesh& mesh, const Plan& p, const VoxelizeSettings& settings,
                  tbb::task_arena& arena, Context& ctx) {
  ctx.mesh = &mesh;
  ctx.n = p.n;
  ctx.origin = p.bounds.min;
  ctx.scale = static_cast<double>(p.n) / p.bounds.size;
  ctx.chunk = p.chunk;
  ctx.chunk_bits = log2u(p.chunk);
  ctx.blend_cutoff = settings.blend_cutoff;
  ctx.mips.resize(mesh.images.size());
  std::vector<char> weighted(mesh.images.size(), 0);
  for (const Material& m : mesh.materials) {
    if (m.alpha_mode != AlphaMode::kOpaque && m.texture >= 0 &&
        static_cast<std::size_t>(m.texture) < weighted.size()) {
      weighted[static_cast<std::size_t>(m.texture)] = 1;
    }
  }
  arena.execute([&] {
    tbb::parallel_for(std::size_t{0}, mesh.images.size(), [&](std::size_t i) {
      ctx.mips[i] = texture::build_mips(mesh.images[i], weighted[i] != 0);
    });
  });
}

// The chunks of the sorted bin `keys` through a pipeline: taken in Morton order, voxelized in
// parallel, handed to the sink in the same order. Outputs are recycled, so memory stays at
// `tokens` chunks. Counts voxels and chunks into `stats`; the sink's error or kInterrupted (from
// the progress callback) stops it.
Result<void> run_chunk_pipeline(const Context& ctx, std::span<const std::uint64_t> keys,
                                const VoxelizeSettings& settings, const ChunkSink& sink,
                                tbb::task_arena& arena, VoxelizeStats& stats) {
  const auto workers = static_cast<std::size_t>(arena.max_concurrency());
  const std::size_t tokens = 2 * workers;
  std::vector<ChunkOutput> pool(tokens);
  std::vector<ChunkOutput*> free_list;
  for (auto& o : pool) free_list.push_back(&o);
  std::mutex free_mutex;
  tbb::enumerable_thread_specific<std::unique_ptr<ChunkVoxelizer>> voxelizers;
  std::size_t next = 0;
  std::uint64_t reported = 0;
  const std::uint64_t step = std::max<std::uint64_t>(1, keys.size() / 256);
  std::optional<Error> error;     // written by the output stage only
  std::atomic<bool> stop{false};  // set with it, read by the input stage (another thread)
  // Stage 1 (serial): the next chunk's range of keys into a free output.
  auto take_chunk = [&](tbb::flow_control& fc) -> ChunkOutput* {
    if (next >= keys.size() || stop.load(std::memory_order_relaxed)) {
      fc.stop();
      return nullptr;
    }
    ChunkOutput* out = nullptr;
    {
      std::lock_guard lock(free_mutex);
      out = free_list.back();
      free_list.pop_back();
    }
    out->chunk_code = keys[next] >> 32;
    out->first_key = next;
    while (next < keys.size() && (keys[next] >> 32) == out->chunk_code) ++next;
    out->last_key = next;
    return out;
  };
  // Stage 2 (parallel): the chunk voxelized by this thread's voxelizer.
  auto voxelize_chunk = [&](ChunkOutput* out) {
    auto& v = voxelizers.local();
    if (!v) v = std::make_unique<ChunkVoxelizer>(ctx);
    v->run(keys.subspan(out->first_key, out->last_key - out->first_key), *out);
    return out;
  };
  // Stage 3 (serial, in order): the voxels to the sink, progress, the output back to the pool.
  auto hand_out = [&](ChunkOutput* out) {
    if (!error && !out->codes.empty()) {
      VoxelChunk c;
      c.chunk_code = out->chunk_code;
      c.chunk_size = ctx.chunk;
      c.levels = stats.levels;
      c.codes = out->codes;
      c.colors = out->colors;
      if (auto r = sink(c); !r) {
        error = r.error();
        stop = true;
      }
      stats.voxels += out->codes.size();
      ++stats.chunks;
    }
    if (!error && (out->last_key - reported >= step || out->last_key == keys.size())) {
      reported = out->last_key;
      if (!report_count(settings.progress, "voxels", stats.voxels) ||
          !report(settings.progress, "voxelize", reported, keys.size())) {
        error = Error{ErrorCode::kInterrupted, "voxelization interrupted", "", -1};
        stop = true;
      }
    }
    std::lock_guard lock(free_mutex);
    free_list.push_back(out);
  };
  arena.execute([&] {
    tbb::parallel_pipeline(
        tokens,
        tbb::make_filter<void, ChunkOutput*>(tbb::filter_mode::serial_in_order, take_chunk) &
            tbb::make_filter<ChunkOutput*, ChunkOutput*>(tbb::filter_mode::parallel,
                                                         voxelize_chunk) &
            tbb::make_filter<ChunkOutput*, void>(tbb::filter_mode::serial_in_order, hand_out));
  });
  if (error) return tl::unexpected(*error);
  return {};
}

// Per binned chunk, the estimated voxels: each triangle's area in cells² shared evenly among the
// chunks it was binned to, plus one per triangle/chunk pair (in 1/16 voxels, integers, so that
// every part sums to the same cuts).
std::vector<ChunkWeight> chunk_voxel_estimates(const Context& ctx,
                                               std::span<const std::uint64_t> keys) {
  std::vector<std::uint32_t> pairs(ctx.mesh->triangles.size(), 0);
  for (const std::uint64_t k : keys) ++pairs[static_cast<std::uint32_t>(k)];
  std::vector<ChunkWeight> out;
  V3 q[3];
  for (const std::uint64_t k : keys) {
    const auto tri = static_cast<std::uint32_t>(k);
    double area = 0;
    if (ctx.grid_triangle(tri, q)) area = 0.5 * length(cross(sub(q[1], q[0]), sub(q[2], q[0])));
    const auto w = static_cast<std::uint64_t>(16.0 * area / pairs[tri]) + 16;
    if (out.empty() || out.back().chunk != k >> 32) out.push_back({k >> 32, 0});
    out.back().weight += w;
  }
  return out;
}

// Partitioned builds: keeps only part settings.part_index's chunk range of `keys` (sorted by
// chunk code) and records the range and its estimated voxels in `stats`.
Result<void> select_part(const Context& ctx, const Plan& plan, const VoxelizeSettings& settings,
                         std::vector<std::uint64_t>& keys, VoxelizeStats& stats) {
  const std::uint64_t chunks_per_axis = plan.n / plan.chunk;
  stats.chunk_end = chunks_per_axis * chunks_per_axis * chunks_per_axis;
  if (settings.part_count <= 1) return {};
  if (settings.part_index >= settings.part_count) {
    return fail(ErrorCode::kInvalidArgument, fmt::format("part {} of {} does not exist",
                                                         settings.part_index, settings.part_count));
  }
  const std::vector<ChunkWeight> weights = chunk_voxel_estimates(ctx, keys);
  const auto cuts = balanced_chunk_cuts(weights, settings.part_count, stats.chunk_end);
  stats.chunk_first = cuts[settings.part_index];
  stats.chunk_end = cuts[settings.part_index + 1];
  for (const ChunkWeight& w : weights) {
    stats.estimate_total += w.weight / 16;
    if (w.chunk >= stats.chunk_first && w.chunk < stats.chunk_end)
      stats.estimate_part += w.weight / 16;
  }
  const auto lo = std::lower_bound(keys.begin(), keys.end(), stats.chunk_first << 32);
  const auto hi = std::lower_bound(lo, keys.end(), stats.chunk_end << 32);
  keys = std::vector<std::uint64_t>(lo, hi);
  return {};
}

}  // namespace

std::vector<std::uint64_t> balanced_chunk_cuts(std::span<const ChunkWeight> weights,
                                               std::uint32_t parts, std::uint64_t chunk_total) {
  parts = std::max<std::uint32_t>(parts, 1);
  __extension__ using U128 = unsigned __int128;  // weight sums times parts pass 2^64
  U128 total = 0;
  for (const ChunkWeight& w : weights) total += w.weight;
  std::vector<std::uint64_t> cuts(parts + 1, chunk_total);
  cuts[0] = 0;
  // Cut i at the chunk boundary nearest to i/parts of the total weight (scaled by parts).
  U128 before = 0;
  std::uint32_t next = 1;
  for (const ChunkWeight& w : weights) {
    const U128 b = before * parts, a = (before + w.weight) * parts;
    while (next < parts) {
      const U128 t = total * next;
      if (b >= t) {
        cuts[next++] = w.chunk;
      } else if (a > t) {  // the target falls inside this chunk: the nearer of its two sides
        cuts[next++] = t - b <= a - t ? w.chunk : w.chunk + 1;
      } else {
        break;
      }
    }
    before += w.weight;
  }
  return cuts;
}

Result<VoxelBounds> mesh_bounding_cube(const Mesh& mesh) {
  if (mesh.triangles.empty()) return fail(ErrorCode::kEmpty, "mesh has no triangles");
  const auto b = mesh.bounds();
  VoxelBounds out;
  double size = 0;
  for (int a = 0; a < 3; ++a) {
    out.min[a] = b[0][a];
    size = std::max(size, static_cast<double>(b[1][a]) - b[0][a]);
  }
  out.size = size > 0 && std::isfinite(size) ? size : 1.0;
  return out;
}

Result<VoxelizeStats> voxelize_stream(const Mesh& mesh, const VoxelizeSettings& settings,
                                      const ChunkSink& sink) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  VOXDAG_ASSIGN_OR_RETURN(const Plan plan, plan_voxelization(mesh, settings));
  VoxelizeStats stats;
  stats.levels = std::max(log2u(plan.n), kMinLevels);
  tbb::task_arena arena(settings.threads ? static_cast<int>(settings.threads)
                                         : tbb::task_arena::automatic);
  Context ctx;
  make_context(mesh, plan, settings, arena, ctx);
  std::vector<std::uint64_t> keys = bin_triangles(ctx, arena);
  stats.triangle_chunk_pairs = keys.size();
  VOXDAG_RETURN_IF_ERROR(select_part(ctx, plan, settings, keys, stats));
  if (!report(settings.progress, "bin", 1, 1)) {
    return fail(ErrorCode::kInterrupted, "voxelization interrupted");
  }
  const auto t1 = Clock::now();
  stats.bin_seconds = std::chrono::duration<double>(t1 - t0).count();
  if (!report(settings.progress, "voxelize", 0, keys.size())) {
    return fail(ErrorCode::kInterrupted, "voxelization interrupted");
  }
  VOXDAG_RETURN_IF_ERROR(run_chunk_pipeline(ctx, keys, settings, sink, arena, stats));
  if (stats.voxels == 0 && settings.part_count <= 1) {
    return fail(ErrorCode::kEmpty, "no voxel touched by the mesh inside the bounds");
  }
  stats.voxelize_seconds = std::chrono::duration<double>(Clock::now() - t1).count();
  return stats;
}

Result<VoxelSet> voxelize(const Mesh& mesh, const VoxelizeSettings& settings) {
  VoxelSet out;
  auto stats = voxelize_stream(mesh, settings, [&](const VoxelChunk& c) -> Result<void> {
    if (out.codes.size() + c.codes.size() > settings.max_voxels) {
      return fail(ErrorCode::kTooLarge,
                  fmt::format("more than {} voxels (max_voxels); lower the resolution",
                              settings.max_voxels));
    }
    out.codes.insert(out.codes.end(), c.codes.begin(), c.codes.end());
    out.colors.insert(out.colors.end(), c.colors.begin(), c.colors.end());
    return {};
  });
  VOXDAG_RETURN_IF_ERROR(stats);
  out.levels = stats->levels;
  return out;
}

Result<VoxelSet> voxelize_file(const std::filesystem::path& path,
                               const VoxelizeSettings& settings) {
  auto mesh = load_mesh(path);
  VOXDAG_RETURN_IF_ERROR(mesh);
  auto r = voxelize(*mesh, settings);
  if (!r) return tl::unexpected(with_file(r.error(), path.string()));
  return r;
}

}  // namespace voxdag
