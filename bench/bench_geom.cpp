// voxdag_bench_geom — geometry compression (issue 15): bytes per technique, pointer schemes, build
// time and ray-casting speed of the DAG variants (svdag, psvdag, ssvdag) on the same scenes.
//
// Usage: voxdag_bench_geom [--runs N] [--size S] [--no-rebuild] [--sizes] [--json OUT.json]
//                          [--md OUT.md] [--only svdag|psvdag|ssvdag|ssvdag1] FILE.vdag[=LABEL] ...
// Per file (its DAG, counts included; leaf colors or mips as built):
//   - sizes, one technique after the other, each a layout actually built (PackedDagSettings):
//     plain SVDAG (32-bit words), mirroring alone (still 32-bit words), packing alone (psvdag in
//     DVAR v1's layout), mirroring + packing (ssvdag, v1 layout), + frequency-ordered ids with 1
//     and 2 tag bits, + count base, + derived last-level counts (DVAR v2's layout), + node
//     alignment a <= 3 (DVAR v3), + a <= 5, + short counts (= ssvdag, DVAR v4), and psvdag (all
//     but mirroring), by component (masks, counts, pointers = offsets + tags, mirror bits,
//     bricks); with --only just the rows of the forms it builds (ssvdag: the rows since v3),
//     next to svdag;
//   - pointer schemes estimated on the v1 layout's references (exact bit counts, not built):
//     absolute offsets; node indices plus an index-to-offset table; Dado-style hot-id table (a
//     1-bit tag, then a k-bit index into a per-level table of the 2^k most referenced nodes'
//     offsets, or the full offset; best k per level); relative offsets;
//   - build: Dag::build from the voxels vs PackedDag::from_dag on it (median of N); with
//     --no-rebuild only the post-pass on the file's DAG (a 16K³ scene's voxels do not fit; no
//     ratio then: compare with the `voxdag build` of the file);
//   - --sizes: the sizes alone (no build timing, no rays): one post-pass per row;
//   - rays: S x S primary rays of three views (front, iso, close) traced single-threaded by
//     trace_ray over svdag, ssvdag, psvdag and the ssvdag in the v1 layout, interleaved per run
//     (median of N); every hit is compared with the plain DAG's (voxel, t, slot). --only builds
//     and traces one form (for callgrind: --toggle-collect='*trace_all*').
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "bench_util.hpp"
#include "dag/packed_walk.hpp"
#include "voxdag/camera.hpp"
#include "voxdag/io.hpp"
#include "voxdag/packed_dag.hpp"
#include "voxdag/render.hpp"
#include "voxdag/scene.hpp"

namespace {

using namespace voxdag;
using Clock = std::chrono::steady_clock;
using bench::median;

using bench::time_s;

nlohmann::json breakdown_json(const DagByteBreakdown& b, std::uint64_t voxels) {
  return {{"masks", b.masks},
          {"counts", b.counts},
          {"pointers", b.pointers},
          {"mirrors", b.mirrors},
          {"bricks", b.bricks},
          {"total", b.total()},
          {"bits_per_voxel", voxels ? 8.0 * static_cast<double>(b.total()) / voxels : 0.0}};
}

// Exact pointer bits of the ssvdag's references under each scheme (see the top comment).
struct PointerSchemes {
  std::uint64_t offsets = 0, indices = 0, frequency = 0, relative = 0;
};

PointerSchemes pointer_schemes(const PackedDag& dag) {
  const PackedDagParts& p = dag.parts();
  PointerSchemes s;
  const std::uint32_t L = p.levels;
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    const bool to_bricks = d + 3 == L;
    const std::uint64_t below_nodes = p.level_nodes[d + 1];
    const std::uint32_t ow = p.ref_formats[d][0] & ~kRefMirror;  // bits of a full offset
    const std::uint32_t iw = packed_detail::bits_for(below_nodes ? below_nodes - 1 : 0);
    const std::uint64_t begin = p.level_start[d], end = packed_detail::level_end(p, d);
    const std::uint64_t below_size =
        to_bricks ? p.bricks.size() : packed_detail::level_end(p, d + 1) - p.level_start[d + 1];
    std::map<std::uint64_t, std::uint64_t> refcount;  // target -> references
    std::vector<std::uint64_t> delta_bits_hist(66, 0);
    std::uint64_t refs = 0;
    packed_detail::walk_level(p, d, end, [&](const packed_detail::WalkNode& n) {
      const double frac = end > begin ? static_cast<double>(n.pos - begin) / (end - begin) : 0;
      const auto predicted = static_cast<std::int64_t>(frac * static_cast<double>(below_size));
      for (std::uint32_t j = 0; j < n.children; ++j) {
        ++refcount[n.ptr[j]];
        const std::int64_t delta = static_cast<std::int64_t>(n.ptr[j]) - predicted;
        const std::uint64_t mag =
            delta < 0 ? static_cast<std::uint64_t>(-delta) : static_cast<std::uint64_t>(delta);
        ++delta_bits_hist[std::min<std::uint32_t>(65, packed_detail::bits_for(mag) + 1)];
        ++refs;
      }
      return true;
    });
    s.offsets += refs * ow;
    s.indices += refs * iw + (to_bricks ? 0 : below_nodes * ow);
    // Frequency ids: references sorted by their target's reference count.
    std::vector<std::uint64_t> counts;
    counts.reserve(refcount.size());
    for (const auto& [t, c] : refcount) counts.push_back(c);
    std::sort(counts.rbegin(), counts.rend());
    std::vector<std::uint64_t> top(counts.size() + 1, 0);  // refs to the i most referenced
    for (std::size_t i = 0; i < counts.size(); ++i) top[i + 1] = top[i] + counts[i];
    std::uint64_t best = refs * ow;  // no short ids at all (no tag)
    for (std::uint32_t k = 0; k <= ow && (std::uint64_t{1} << k) <= counts.size(); ++k) {
      const std::uint64_t n_short = top[std::uint64_t{1} << k];
      const std::uint64_t bits = refs + n_short * k + (refs - n_short) * ow +
                                 (to_bricks ? 0 : (std::uint64_t{1} << k) * ow);
      best = std::min(best, bits);
    }
    s.frequency += best;
    // Relative: tag + k-bit signed delta when it fits, else tag + full offset.
    std::uint64_t rbest = refs * ow;
    for (std::uint32_t k = 1; k <= 64; ++k) {
      std::uint64_t fit = 0;
      for (std::uint32_t b = 0; b <= k && b < delta_bits_hist.size(); ++b)
        fit += delta_bits_hist[b];
      rbest = std::min(rbest, refs + fit * k + (refs - fit) * ow);
    }
    s.relative += rbest;
  }
  return s;
}

struct ViewRays {
  std::string name;
  std::vector<Ray> rays;
};

std::vector<ViewRays> make_rays(const Dag& dag, std::uint32_t size, std::uint32_t up) {
  const Bounds b = occupied_bounds(dag);
  std::vector<std::pair<std::string, Camera>> cams;
  cams.emplace_back("front", auto_camera(b, dag.resolution(), ViewName::kFront, 50, 1.0, up));
  cams.emplace_back("iso", auto_camera(b, dag.resolution(), ViewName::kIso, 50, 1.0, up));
  cams.emplace_back("close", bench::close_camera(cams[1].second));
  std::vector<ViewRays> out;
  for (const auto& [name, cam] : cams) {
    ViewRays v{name, {}};
    for (std::uint32_t y = 0; y < size; ++y)
      for (std::uint32_t x = 0; x < size; ++x) v.rays.push_back(camera_ray(cam, size, size, x, y));
    out.push_back(std::move(v));
  }
  return out;
}

template <DagView V>
[[gnu::noinline]] std::vector<RayHit> trace_all(const V& v, const std::vector<Ray>& rays) {
  std::vector<RayHit> hits(rays.size());
  for (std::size_t i = 0; i < rays.size(); ++i) hits[i] = trace_ray(v, rays[i]);
  return hits;
}

bool same_hit(const RayHit& a, const RayHit& b) {
  return a.hit == b.hit && (!a.hit || (a.x == b.x && a.y == b.y && a.z == b.z && a.t == b.t &&
                                       a.slot == b.slot && a.axis == b.axis));
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 3;
  std::uint32_t size = 256;
  std::string json_path, md_path, only;
  bool rebuild = true, sizes_only = false;
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) {
      runs = std::max(1, std::stoi(argv[++i]));
    } else if (a == "--size" && i + 1 < argc) {
      size = static_cast<std::uint32_t>(std::max(1, std::stoi(argv[++i])));
    } else if (a == "--json" && i + 1 < argc) {
      json_path = argv[++i];
    } else if (a == "--md" && i + 1 < argc) {
      md_path = argv[++i];
    } else if (a == "--no-rebuild") {
      rebuild = false;
    } else if (a == "--sizes") {
      sizes_only = true;
    } else if (a == "--only" && i + 1 < argc) {
      only = argv[++i];
    } else if (a == "--help" || a == "-h") {
      fmt::print(
          "usage: voxdag_bench_geom [--runs N] [--size S] [--no-rebuild] [--sizes] [--json OUT] "
          "[--md OUT] [--only svdag|psvdag|ssvdag|ssvdag1] FILE.vdag[=LABEL] ...\n");
      return 0;
    } else {
      files.push_back(a);
    }
  }
  nlohmann::json all = nlohmann::json::array();
  std::string md =
      "| scene | voxels | svdag B | bpv | mirror-only B | psvdag B | ssvdag B | bpv | ssvdag / "
      "svdag | nodes svdag / ssvdag | build ratio | rays svdag Mrays/s | ssvdag / svdag | "
      "psvdag / svdag |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& arg : files) {
    const auto eq = arg.find('=');
    const std::string path = arg.substr(0, eq);
    const std::string label = eq == std::string::npos ? path : arg.substr(eq + 1);
    auto scene = Scene::open(path);
    if (!scene) {
      fmt::print(stderr, "skipping {}: {}\n", path, scene.error().to_string());
      continue;
    }
    const Dag& dag = scene->dag();
    const std::uint64_t nv = dag.voxel_count();
    nlohmann::json j{{"scene", label},
                     {"file", path},
                     {"levels", dag.levels()},
                     {"mips", dag.mips()},
                     {"voxels", nv}};
    // The techniques one after the other (exact sizes of built layouts), then the final psvdag.
    struct Step {
      const char* name;
      PackedDagSettings s;
    };
    const Step steps[] = {
        {"packing alone (psvdag, v1 layout)",
         {.mirrors = false,
          .frequency = false,
          .count_base = false,
          .derived_counts = false,
          .short_counts = false,
          .node_align = 0}},
        {"mirroring + packing (ssvdag, v1 layout)",
         {.mirrors = true,
          .frequency = false,
          .count_base = false,
          .derived_counts = false,
          .short_counts = false,
          .node_align = 0}},
        {"+ frequency ids, 1 tag bit",
         {.mirrors = true,
          .max_tag_bits = 1,
          .count_base = false,
          .derived_counts = false,
          .short_counts = false,
          .node_align = 0}},
        {"+ frequency ids, 2 tag bits",
         {.mirrors = true,
          .max_tag_bits = 2,
          .count_base = false,
          .derived_counts = false,
          .short_counts = false,
          .node_align = 0}},
        {"+ count base",
         {.mirrors = true,
          .count_base = true,
          .derived_counts = false,
          .short_counts = false,
          .node_align = 0}},
        {"+ derived last-level counts (v2 layout)",
         {.mirrors = true, .short_counts = false, .node_align = 0}},
        {"+ node alignment a <= 3 (v3 layout)",
         {.mirrors = true, .short_counts = false, .max_node_align = kMaxNodeAlignV3}},
        {"+ node alignment a <= 5", {.mirrors = true, .short_counts = false}},
        {"+ short counts (ssvdag, v4)", {.mirrors = true}},
        {"all but mirroring (psvdag)", {.mirrors = false}},
    };
    constexpr std::size_t kSs1 = 1, kSs3 = 6, kSs5 = 7, kSs = 8, kPs = 9;
    std::vector<PackedDag> built;
    std::vector<bool> have;
    for (std::size_t i = 0; i < std::size(steps); ++i) {
      // --only builds just the variant it traces (callgrind runs stay short); with --sizes,
      // --only ssvdag also builds the rows since DVAR v3's layout.
      const bool needed = only.empty() || (only == "ssvdag" && i == kSs) ||
                          (only == "ssvdag" && sizes_only && (i == kSs3 || i == kSs5)) ||
                          (only == "psvdag" && i == kPs) || (only == "ssvdag1" && i == kSs1);
      have.push_back(needed);
      if (!needed) {
        built.emplace_back();
        continue;
      }
      auto d = PackedDag::from_dag(dag, steps[i].s);
      if (!d) {
        fmt::print(stderr, "{}: {}\n", label, d.error().to_string());
        return 1;
      }
      built.push_back(std::move(*d));
    }
    const PackedDag* ss = &built[kSs];
    const PackedDag* ps = &built[kPs];
    const PackedDag* ss1 = &built[kSs1];
    double build_plain = 0, build_ss = 0;
    {
      // The size table: every row with no --only, else svdag and the rows built.
      const auto plain_b = plain_breakdown(dag);
      nlohmann::json tech = nlohmann::json::array();
      tech.push_back({{"technique", "svdag (plain 32-bit words)"},
                      {"bytes", breakdown_json(plain_b, nv)},
                      {"ratio", 1.0}});
      fmt::print("{}: {} voxels, svdag {} B ({:.3f} bpv); nodes {}", label, nv, dag.byte_size(),
                 8.0 * dag.byte_size() / nv, dag.node_count());
      if (have[kSs]) fmt::print(" -> {} (ssvdag)", ss->node_count());
      fmt::print("\n");
      if (only.empty()) {
        const auto words_b = mirrored_word_breakdown(dag);
        tech.push_back({{"technique", "mirroring alone (32-bit words)"},
                        {"bytes", breakdown_json(*words_b, nv)},
                        {"ratio", static_cast<double>(words_b->total()) / dag.byte_size()}});
        fmt::print("  {:<42} {:>10} B  {:.3f}x\n", "mirroring alone (32-bit words)",
                   words_b->total(), static_cast<double>(words_b->total()) / dag.byte_size());
      }
      for (std::size_t i = 0; i < built.size(); ++i) {
        if (!have[i]) continue;
        const auto b = built[i].breakdown();
        const double ratio = static_cast<double>(built[i].byte_size()) / dag.byte_size();
        tech.push_back({{"technique", steps[i].name},
                        {"byte_size", built[i].byte_size()},
                        {"bytes", breakdown_json(b, nv)},
                        {"ratio", ratio}});
        fmt::print(
            "  {:<42} {:>10} B  {:.3f}x  ({:.3f} bpv; masks {} counts {} pointers {} mirrors {} "
            "bricks {})\n",
            steps[i].name, built[i].byte_size(), ratio, 8.0 * built[i].byte_size() / nv, b.masks,
            b.counts, b.pointers, b.mirrors, b.bricks);
      }
      j["techniques"] = tech;
      j["byte_size"] = {{"svdag", dag.byte_size()}};
      if (have[kSs3]) {
        fmt::print("  v3 node alignment per inner level (2^a bits, root first): {}\n",
                   fmt::join(built[kSs3].parts().node_align, " "));
      }
      if (have[kSs]) {
        fmt::print("  ssvdag node alignment per inner level (2^a bits, root first): {}\n",
                   fmt::join(ss->parts().node_align, " "));
        j["ssvdag_node_align"] = ss->parts().node_align;
        j["byte_size"]["ssvdag"] = ss->byte_size();
        j["nodes"] = {{"svdag", dag.node_count()},
                      {"ssvdag", ss->node_count()},
                      {"svdag_per_level", dag.nodes_per_level()},
                      {"ssvdag_per_level", ss->nodes_per_level()},
                      {"ssvdag_bytes_per_level", ss->bytes_per_level()}};
      }
      if (have[kPs]) j["byte_size"]["psvdag"] = ps->byte_size();
    }
    if (only.empty()) {
      // Pointer schemes estimated on the v1 layout's stored offsets (Dado's table among them).
      const PointerSchemes ptr = pointer_schemes(*ss1);
      const auto stored = ss->breakdown();
      j["pointer_bits"] = {{"offsets_v1", ptr.offsets},
                           {"indices_with_table", ptr.indices},
                           {"frequency_table_ids", ptr.frequency},
                           {"relative", ptr.relative},
                           {"stored_with_mirrors", 8 * (stored.pointers + stored.mirrors)}};
      fmt::print(
          "  pointer bits (v1 offsets): offsets {} indices+table {} hot-id table {} relative {}; "
          "stored now (offsets, tags and mirror bits) {}\n",
          ptr.offsets, ptr.indices, ptr.frequency, ptr.relative,
          8 * (stored.pointers + stored.mirrors));
      // Build times: the plain build from the voxels, and the post-pass on it.
      std::vector<double> tp, tpost;
      if (sizes_only) {
        // no timing
      } else if (rebuild) {
        const VoxelSet voxels = scene->voxels();
        DagBuildSettings bs;
        bs.mips = dag.mips();
        bs.index = dag.index_variant();
        for (int r = 0; r < runs; ++r) {
          std::optional<Dag> again;
          tp.push_back(time_s([&] { again.emplace(*Dag::build(voxels, bs)); }));
          tpost.push_back(time_s([&] { (void)PackedDag::from_dag(*again, {.mirrors = true}); }));
        }
      } else {
        for (int r = 0; r < runs; ++r)
          tpost.push_back(time_s([&] { (void)PackedDag::from_dag(dag, {.mirrors = true}); }));
      }
      if (!sizes_only) {
        build_ss = median(tpost);
        if (rebuild) {
          build_plain = median(tp);
          const double ratio = (build_plain + build_ss) / build_plain;
          j["build_s"] = {{"svdag", build_plain}, {"ssvdag_post_pass", build_ss}, {"ratio", ratio}};
          fmt::print("  build: svdag {:.3f} s, post-pass {:.3f} s, ratio {:.3f}\n", build_plain,
                     build_ss, ratio);
        } else {
          j["build_s"] = {{"ssvdag_post_pass", build_ss}};
          fmt::print(
              "  build: post-pass {:.3f} s (--no-rebuild: no plain build timed, no ratio; compare "
              "with the file's voxdag build)\n",
              build_ss);
        }
      }
    }
    if (sizes_only) {
      all.push_back(j);
      continue;
    }
    // Rays.
    const auto views = make_rays(dag, size, 2);
    const PackedView ssv(*ss), psv(*ps), ss1v(*ss1);
    std::vector<double> t_plain, t_ss, t_ps, t_ss1;
    std::uint64_t rays = 0, mismatches = 0, hits = 0;
    for (int r = 0; r < runs; ++r) {
      for (const auto& v : views) {
        std::vector<RayHit> a, b, c, e;
        const bool all = only.empty();
        if (all || only == "svdag") {
          t_plain.push_back(time_s(
              [&] { a = visit_view(dag, [&](const auto& pv) { return trace_all(pv, v.rays); }); }));
        }
        if (all || only == "ssvdag") t_ss.push_back(time_s([&] { b = trace_all(ssv, v.rays); }));
        if (all || only == "psvdag") t_ps.push_back(time_s([&] { c = trace_all(psv, v.rays); }));
        if (all || only == "ssvdag1") t_ss1.push_back(time_s([&] { e = trace_all(ss1v, v.rays); }));
        if (all && r == 0) {
          for (std::size_t i = 0; i < a.size(); ++i) {
            rays += 1;
            hits += a[i].hit;
            mismatches += !same_hit(a[i], b[i]) + !same_hit(a[i], c[i]) + !same_hit(a[i], e[i]);
          }
        }
      }
    }
    // Per run: the sum over the views.
    auto per_run = [&](const std::vector<double>& t) {
      std::vector<double> s;
      for (std::size_t i = 0; i + views.size() <= t.size(); i += views.size()) {
        double sum = 0;
        for (std::size_t k = 0; k < views.size(); ++k) sum += t[i + k];
        s.push_back(sum);
      }
      return median(s);
    };
    const double n_rays = static_cast<double>(views.size()) * size * size;
    auto mrays = [&](const std::vector<double>& t) {
      return t.empty() ? 0 : n_rays / per_run(t) / 1e6;
    };
    const double mr_plain = mrays(t_plain), mr_ss = mrays(t_ss), mr_ps = mrays(t_ps),
                 mr_ss1 = mrays(t_ss1);
    j["rays"] = {{"per_run", n_rays},
                 {"hits", hits},
                 {"mismatches", mismatches},
                 {"svdag_mrays", mr_plain},
                 {"ssvdag_mrays", mr_ss},
                 {"psvdag_mrays", mr_ps},
                 {"ssvdag_v1_layout_mrays", mr_ss1}};
    fmt::print(
        "  rays ({} x {} x {} views, 1 thread): svdag {:.2f} ssvdag {:.2f} psvdag {:.2f} "
        "ssvdag-v1-layout {:.2f} Mrays/s; hits {} of {}, mismatches {}\n",
        size, size, views.size(), mr_plain, mr_ss, mr_ps, mr_ss1, hits, rays, mismatches);
    if (only.empty()) {
      // No ratio without a plain build timed (--no-rebuild).
      const std::string ratio =
          build_plain > 0 ? fmt::format("{:.2f}", (build_plain + build_ss) / build_plain) : "–";
      md += fmt::format(
          "| {} | {} | {} | {:.3f} | {} | {} | {} | {:.3f} | {:.3f} | {} / {} | {} | {:.2f} | "
          "{:.2f} | {:.2f} |\n",
          label, nv, dag.byte_size(), 8.0 * dag.byte_size() / nv,
          j["techniques"][1]["bytes"]["total"].get<std::uint64_t>(), ps->byte_size(),
          ss->byte_size(), 8.0 * ss->byte_size() / nv,
          static_cast<double>(ss->byte_size()) / dag.byte_size(), dag.node_count(),
          ss->node_count(), ratio, mr_plain, mr_plain > 0 ? mr_ss / mr_plain : 0,
          mr_plain > 0 ? mr_ps / mr_plain : 0);
    }
    all.push_back(j);
  }
  if (!json_path.empty()) {
    const std::string text = all.dump(1) + "\n";
    if (auto r = write_file_atomic(
            json_path, std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
        !r) {
      fmt::print(stderr, "{}\n", r.error().to_string());
      return 1;
    }
  }
  if (!md_path.empty()) {
    if (auto r = write_file_atomic(
            md_path, std::span(reinterpret_cast<const std::uint8_t*>(md.data()), md.size()));
        !r) {
      fmt::print(stderr, "{}\n", r.error().to_string());
      return 1;
    }
  }
  fmt::print("{}", md);
  return 0;
}
