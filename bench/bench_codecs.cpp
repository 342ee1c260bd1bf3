// voxdag_bench_codecs — size, quality and speed of the color codecs on real scenes.
//
//   voxdag_bench_codecs [--mips] [--inset] [--refine] [--images] [--only SUBSTR] [--runs N] [--json
//   PATH]
//                       [--synthetic N] [--resolution N] [--block] [--cpu] SCENE...
//
// Each scene is imported with load_voxels (meshes voxelized at --resolution, default 1024; a
// .vdag is opened and its voxels taken, so voxelized scenes can be cached), its color stream
// built with build_color_stream (leaf colors, or all levels with --mips), and encoded with raw,
// bc1 and vbr at thresholds 0.02/0.03/0.05/0.08/0.12. --images adds the image codec: png, webp,
// jxl lossless and a quality sweep of webp, avif, jxl and jpeg. --only keeps the configurations
// whose "codec setting" contains SUBSTR. open = ColorCodec::open (validation; for image the
// whole bitstream decode), seq dec = decode(0, all) after open. Times are medians of N runs
// (default 5), except image encoding (one run: AVIF takes tens of seconds on a 1024^3 scene)
// and image open (min(N, 3) runs). --synthetic N adds a
// generated stream of N colors (runs, ramps and noise) for machines without scenes; --inset adds
// vbr rows with endpoints=inset. --block adds the block codec (psnr 34 / 36.5 / 38.5 / 41 / 44,
// keyed by the voxels' Morton codes for leaf streams, payload version 4, the default;
// keys=position, block=1024, 512 and 256 at 38.5 dB, the older payloads version=1 at 4096 and
// version=3 at block=1024, 512 and 256; lossless). Every codec
// gets the slots' voxel codes (leaf streams), which only the block codec uses. Lookups: "random"
// = 1M uniformly random slots; "coherent" = 1M slots in 4096 walks of 256 steps of -8..+8 slots
// from a random start (a stand-in for the ray order of a tile); each lookup loop stops after a
// second (rates are lookups done / time). --cpu takes every time from the process's CPU time
// (rates per core; encode runs on every core, the rest on one). After each scene a summary gives
// every codec family's bits per color at 38.5 dB (linear interpolation in PSNR between its two
// settings around it, or its one setting within 1 dB above, whose PSNR the dB column shows) and
// the ratios against vbr and AVIF of the same run.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "color/vbr/vbr_codec.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/import.hpp"
#include "voxdag/io.hpp"
#include "voxdag/metrics.hpp"
#include "voxdag/scene.hpp"

#include "bench_util.hpp"

namespace {

using Clock = std::chrono::steady_clock;

using voxdag::bench::median;

// --cpu: every rate from the process's CPU time instead of the wall clock, i.e. per core (the
// lookups and decode() are single-threaded; encode's TBB passes use every core), which a loaded
// machine distorts far less.
bool g_cpu_time = false;

double now_seconds() {
  if (!g_cpu_time) return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

template <class F>
double median_seconds(int runs, F&& f) {
  std::vector<double> t;
  for (int r = 0; r < runs; ++r) {
    const double t0 = now_seconds();
    f();
    t.push_back(now_seconds() - t0);
  }
  return median(t);
}

std::vector<voxdag::Rgb8> synthetic(std::size_t n) {
  std::mt19937 rng(42);
  std::vector<voxdag::Rgb8> out;
  auto u = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  while (out.size() < n) {
    const int kind = u(0, 3);
    const int len = u(4, 600);
    const int a[3] = {u(0, 255), u(0, 255), u(0, 255)}, b[3] = {u(0, 255), u(0, 255), u(0, 255)};
    for (int i = 0; i < len && out.size() < n; ++i) {
      const double t = double(i) / len;
      auto ch = [&](int k) {
        double v = kind == 0 ? a[k] : a[k] + t * (b[k] - a[k]);
        if (kind >= 2) v += u(-4 * kind, 4 * kind);
        return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0l, 255l));
      };
      out.push_back({ch(0), ch(1), ch(2)});
    }
  }
  return out;
}

struct Row {
  std::string scene, codec, setting;
  std::uint64_t colors = 0, bytes = 0;
  double bpc = 0, rgb_psnr = 0, y_psnr = 0, max_euclid = 0, const_share = -1;
  int max_abs = 0;
  std::vector<std::uint64_t> blocks_by_bpw;  // vbr: blocks per bits-per-weight 0..4
  double enc_mcps = 0, open_mcps = 0, dec_mcps = 0, ra_mdps = 0, coh_mdps = 0;
};

double finite_or(double v, double alt) {
  return std::isfinite(v) ? v : alt;
}

bool run_scene(const std::string& scene, const std::vector<voxdag::Rgb8>& colors,
               const voxdag::SlotCodes& codes, int runs, bool inset, bool refine, bool images,
               bool block, const std::string& only, std::vector<Row>& rows) {
  struct Config {
    std::string codec, options;
  };
  std::vector<Config> configs{{"raw", ""}, {"bc1", ""}, {"palette", ""}};
  for (const char* t : {"0.02", "0.03", "0.05", "0.08", "0.12"})
    configs.push_back({"vbr", std::string("threshold=") + t});
  if (inset)
    for (const char* t : {"0.02", "0.03", "0.05", "0.08", "0.12"})
      configs.push_back({"vbr", std::string("threshold=") + t + ",endpoints=inset"});
  if (refine)
    for (const char* t : {"0.02", "0.03", "0.05", "0.08", "0.12"})
      for (const char* v : {",refine=1", ",endpoints=lsq,refine=1"})
        configs.push_back({"vbr", std::string("threshold=") + t + v});
  if (images) {
    for (const char* f : {"png", "webp", "jxl"}) configs.push_back({"image", f});
    for (const char* q : {"30", "50", "70", "90"})
      configs.push_back({"image", fmt::format("webp:q={}", q)});
    for (const char* q : {"30", "45", "60", "75"})
      configs.push_back({"image", fmt::format("avif:q={}", q)});
    for (const char* q : {"30", "50", "70", "90"})
      configs.push_back({"image", fmt::format("jxl:q={}", q)});
    for (const char* q : {"30", "50", "70", "90"})
      configs.push_back({"image", fmt::format("jpeg:q={}", q)});
  }
  if (block) {
    for (const char* q : {"34", "36.5", "38.5", "41", "44"})
      configs.push_back({"block", fmt::format("psnr={}", q)});
    configs.push_back({"block", "keys=position,psnr=38.5"});
    for (const char* b : {"1024", "512", "256"})  // smaller blocks: cheaper misses
      configs.push_back({"block", fmt::format("block={},psnr=38.5", b)});
    configs.push_back({"block", "version=1,psnr=38.5"});  // the default before version 4
    for (const char* b : {"1024", "512", "256"})          // the compact payload (version 3)
      configs.push_back({"block", fmt::format("version=3,block={},psnr=38.5", b)});
    configs.push_back({"block", "lossless"});
  }
  if (!only.empty()) {
    std::erase_if(configs, [&](const Config& c) {
      return (c.codec + " " + c.options).find(only) == std::string::npos;
    });
  }  // The same 1M random indices for every codec.
  std::mt19937_64 rng(7);
  std::vector<std::uint64_t> idx(1'000'000);
  for (auto& i : idx) i = rng() % colors.size();
  std::vector<std::uint64_t> walk;
  walk.reserve(idx.size());
  for (int w = 0; w < 4096; ++w) {
    std::int64_t i = static_cast<std::int64_t>(rng() % colors.size());
    for (int k = 0; k < 256; ++k) {
      i = std::clamp<std::int64_t>(i + static_cast<std::int64_t>(rng() % 17) - 8, 0,
                                   static_cast<std::int64_t>(colors.size()) - 1);
      walk.push_back(static_cast<std::uint64_t>(i));
    }
  }

  for (const Config& cfg : configs) {
    auto codec = voxdag::find_codec(cfg.codec);
    if (!codec) {
      fmt::print(stderr, "{}\n", codec.error().to_string());
      return false;
    }
    std::vector<std::uint8_t> buf((*codec)->encode_bound(colors.size()));
    std::size_t bytes = 0;
    bool ok = true;
    const double enc = median_seconds(cfg.codec == "image" ? 1 : runs, [&] {
      auto n = (*codec)->encode_with_codes(colors, cfg.options, codes, buf);
      if (!n) {
        fmt::print(stderr, "{}: {} {} skipped: {}\n", scene, cfg.codec, cfg.options,
                   n.error().to_string());
        ok = false;
      } else {
        bytes = *n;
      }
    });
    if (!ok) continue;  // e.g. palette on a stream of too many distinct colors
    buf.resize(bytes);
    Row row;
    row.scene = scene;
    row.codec = cfg.codec;
    row.setting = cfg.options.empty() ? "-" : cfg.options;
    row.colors = colors.size();
    row.bytes = bytes;
    row.bpc = voxdag::bits_per_color(bytes, colors.size());
    if (cfg.codec == "vbr") {
      auto st = voxdag::vbr_payload_stats(buf, colors.size());
      if (st) {
        row.const_share = double(st->constant_colors) / double(colors.size());
        row.blocks_by_bpw.assign(std::begin(st->blocks_by_bpw), std::end(st->blocks_by_bpw));
      }
    }
    auto dec = (*codec)->open_with_codes(buf, colors.size(), codes);
    const double open_s = median_seconds(cfg.codec == "image" ? std::min(runs, 3) : runs, [&] {
      auto d = (*codec)->open_with_codes(buf, colors.size(), codes);
      if (!d) ok = false;
    });
    if (!dec) {
      fmt::print(stderr, "{}\n", dec.error().to_string());
      return false;
    }
    std::vector<voxdag::Rgb8> out(colors.size());
    const double seq = median_seconds(runs, [&] { (*dec)->decode(0, out); });
    std::uint64_t sink = 0;
    // Lookups per second over `order`, stopping after a second (slow decoders, e.g. a block
    // decode per cold lookup), median of the runs.
    auto lookups = [&](const std::vector<std::uint64_t>& order) {
      std::vector<double> rates;
      for (int r = 0; r < runs; ++r) {
        const double t0 = now_seconds();
        std::size_t done = 0;
        double t = 0;
        while (done < order.size()) {
          const std::size_t end = std::min(order.size(), done + 4096);
          for (; done < end; ++done) {
            const voxdag::Rgb8 c = (*dec)->at(order[done]);
            sink += c.r + c.g + c.b;
          }
          t = now_seconds() - t0;
          if (t > 1.0) break;
        }
        rates.push_back(done / t / 1e6);
      }
      return median(rates);
    };
    const double ra_mdps = lookups(idx), coh_mdps = lookups(walk);
    if (sink == 42) std::puts("");  // keeps the loop
    auto m = voxdag::compare_colors(colors, out);
    if (!m) {
      fmt::print(stderr, "{}\n", m.error().to_string());
      return false;
    }
    row.rgb_psnr = m->rgb_psnr;
    row.y_psnr = m->y_psnr;
    row.max_abs = m->max_abs_error;
    row.max_euclid = m->max_euclidean_error;
    row.enc_mcps = colors.size() / enc / 1e6;
    row.open_mcps = colors.size() / open_s / 1e6;
    row.dec_mcps = colors.size() / seq / 1e6;
    row.ra_mdps = ra_mdps;
    row.coh_mdps = coh_mdps;
    rows.push_back(row);
    fmt::print(
        "| {} | {} | {} | {:.3f} | {:.2f} | {:.2f} | {} / {:.4f} | {} | {:.2f} | {:.2f} | {:.1f} | "
        "{:.1f} | {:.1f} |\n",
        row.scene, row.codec, row.setting, row.bpc, finite_or(row.rgb_psnr, 999),
        finite_or(row.y_psnr, 999), row.max_abs, row.max_euclid,
        row.const_share < 0 ? std::string("-") : fmt::format("{:.1f}%", 100 * row.const_share),
        row.enc_mcps, row.open_mcps, row.dec_mcps, row.ra_mdps, row.coh_mdps);
    std::fflush(stdout);
  }
  return true;
}

// A codec family's rows (e.g. vbr's thresholds, AVIF's qualities) as one RD curve.
std::string family(const Row& r) {
  if (r.codec == "image") {
    const auto colon = r.setting.find(':');
    return "image:" + r.setting.substr(0, colon);
  }
  if (r.codec == "block") {
    for (const char* variant :
         {"version=3,block=1024", "version=3,block=512", "version=3,block=256", "version=1",
          "keys=position", "block=1024", "block=512", "block=256", "lossless"})
      if (r.setting.find(variant) != std::string::npos) return std::string("block:") + variant;
    return "block";
  }
  return r.codec;
}

struct AtTarget {
  std::string family;
  double bpc = NAN, db = NAN, ra_mdps = NAN, coh_mdps = NAN;
};

// Bits per color at `db` of each family of a scene's rows: linear in PSNR between the two
// settings around it, with the lookup rates of the nearer one. A family that does not bracket
// `db` (e.g. a single psnr= setting, whose search lands at or a little above its target) gives
// its lowest setting at or above `db` if that is within 1 dB, with that setting's PSNR in `db`;
// else NaN.
std::vector<AtTarget> at_psnr(const std::vector<Row>& rows, const std::string& scene, double db) {
  std::vector<AtTarget> out;
  std::vector<std::string> names;
  for (const Row& r : rows)
    if (r.scene == scene && std::find(names.begin(), names.end(), family(r)) == names.end())
      names.push_back(family(r));
  for (const std::string& f : names) {
    std::vector<const Row*> pts;
    for (const Row& r : rows)
      if (r.scene == scene && family(r) == f && std::isfinite(r.rgb_psnr)) pts.push_back(&r);
    std::sort(pts.begin(), pts.end(),
              [](const Row* a, const Row* b) { return a->rgb_psnr < b->rgb_psnr; });
    AtTarget t{f};
    for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
      const Row &a = *pts[i], &b = *pts[i + 1];
      if (a.rgb_psnr <= db && db <= b.rgb_psnr && b.rgb_psnr > a.rgb_psnr) {
        const double u = (db - a.rgb_psnr) / (b.rgb_psnr - a.rgb_psnr);
        t.bpc = a.bpc + u * (b.bpc - a.bpc);
        t.db = db;
        const Row& near = u < 0.5 ? a : b;
        t.ra_mdps = near.ra_mdps;
        t.coh_mdps = near.coh_mdps;
      }
    }
    for (const Row* p : pts)  // sorted by PSNR: the first at or above the target
      if (!std::isfinite(t.bpc) && p->rgb_psnr >= db - 0.005 && p->rgb_psnr < db + 1.0) {
        t.bpc = p->bpc;
        t.db = p->rgb_psnr;
        t.ra_mdps = p->ra_mdps;
        t.coh_mdps = p->coh_mdps;
      }
    out.push_back(t);
  }
  return out;
}

nlohmann::json num(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

// Prints (and appends to `out`) a scene's bits per color at 38.5 dB per family with the ratios
// against vbr and AVIF of the same run.
void print_summary(const std::string& scene, const std::vector<Row>& rows, nlohmann::json& out) {
  const auto at = at_psnr(rows, scene, 38.5);
  double vbr = NAN, avif = NAN;
  for (const AtTarget& t : at) {
    if (t.family == "vbr") vbr = t.bpc;
    if (t.family == "image:avif") avif = t.bpc;
  }
  fmt::print(
      "\n{} at 38.5 dB RGB-PSNR (dB: interpolated, or the one setting's own):\n\n| codec | "
      "bits/color | dB | / vbr | / AVIF | random Md/s | coherent Md/s |\n"
      "|---|---|---|---|---|---|---|\n",
      scene);
  for (const AtTarget& t : at) {
    fmt::print("| {} | {:.3f} | {:.2f} | {:.2f} | {:.2f} | {:.1f} | {:.1f} |\n", t.family, t.bpc,
               t.db, t.bpc / vbr, t.bpc / avif, t.ra_mdps, t.coh_mdps);
    out.push_back({{"scene", scene},
                   {"family", t.family},
                   {"bits_per_color", num(t.bpc)},
                   {"rgb_psnr", num(t.db)},
                   {"ratio_vs_vbr", num(t.bpc / vbr)},
                   {"ratio_vs_avif", num(t.bpc / avif)},
                   {"random_mdecodes_per_s", num(t.ra_mdps)},
                   {"coherent_mdecodes_per_s", num(t.coh_mdps)}});
  }
  std::puts("");
}

}  // namespace

int main(int argc, char** argv) {
  bool mips = false, inset = false, images = false, refine = false, block = false;
  std::string only;
  int runs = 5;
  std::string json_path;
  std::vector<std::string> scenes;
  std::size_t synthetic_n = 0;
  std::uint32_t resolution = 0;  // meshes: voxelized at 1024 when 0
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--mips") {
      mips = true;
    } else if (a == "--inset") {
      inset = true;
    } else if (a == "--refine") {
      refine = true;
    } else if (a == "--images") {
      images = true;
    } else if (a == "--block") {
      block = true;
    } else if (a == "--cpu") {
      g_cpu_time = true;
    } else if (a == "--only" && i + 1 < argc) {
      only = argv[++i];
    } else if (a == "--runs" && i + 1 < argc) {
      runs = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--json" && i + 1 < argc) {
      json_path = argv[++i];
    } else if (a == "--resolution" && i + 1 < argc) {
      resolution = static_cast<std::uint32_t>(std::strtoul(argv[++i], nullptr, 10));
    } else if (a == "--synthetic" && i + 1 < argc) {
      synthetic_n = std::strtoull(argv[++i], nullptr, 10);
    } else if (a == "--help" || a == "-h" || a.starts_with("--")) {
      std::puts(
          "usage: voxdag_bench_codecs [--mips] [--inset] [--refine] [--images] [--only SUBSTR] "
          "[--runs N] "
          "[--json PATH] [--synthetic N] [--resolution N] [--block] [--cpu] SCENE...");
      return a == "--help" || a == "-h" ? 0 : 2;
    } else {
      scenes.push_back(a);
    }
  }
  if (scenes.empty() && synthetic_n == 0) {
    std::fputs("no scene given (try --synthetic 1000000)\n", stderr);
    return 2;
  }
  std::puts(
      "| scene | codec | setting | bits/color | RGB-PSNR dB | Y-PSNR dB | max abs / euclid | const "
      "| enc Mc/s | open Mc/s | seq dec Mc/s | random Md/s | coherent Md/s |");
  std::puts("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
  std::vector<Row> rows;
  nlohmann::json scenes_json = nlohmann::json::array();
  nlohmann::json summary_json = nlohmann::json::array();
  for (const std::string& path : scenes) {
    voxdag::BuildSettings load;
    load.resolution = resolution;
    auto voxels = [&]() -> voxdag::Result<voxdag::VoxelSet> {
      if (std::filesystem::path(path).extension() == ".vdag") {  // a cached voxelization
        auto s = voxdag::Scene::open(path);
        if (!s) return tl::unexpected(s.error());
        return s->voxels();
      }
      return voxdag::load_voxels(path, load);
    }();
    if (!voxels) {
      fmt::print(stderr, "{}\n", voxels.error().to_string());
      return 1;
    }
    const std::vector<voxdag::Rgb8> colors = voxdag::build_color_stream(*voxels, mips);
    std::string name = std::filesystem::path(path).filename().string();
    if (name.ends_with(".vdag")) name.resize(name.size() - 5);
    scenes_json.push_back({{"scene", name},
                           {"voxels", voxels->size()},
                           {"levels", voxels->levels},
                           {"colors", colors.size()}});
    if (colors.empty()) continue;
    const std::vector<std::uint64_t>& vcodes = voxels->codes;
    voxdag::SlotCodes codes;
    if (!mips)
      codes = [&vcodes](std::uint64_t first, std::span<std::uint64_t> out) {
        std::copy_n(vcodes.begin() + static_cast<std::ptrdiff_t>(first), out.size(), out.begin());
      };
    if (!run_scene(name, colors, codes, runs, inset, refine, images, block, only, rows)) return 1;
    print_summary(name, rows, summary_json);
  }
  if (synthetic_n > 0) {
    const auto colors = synthetic(synthetic_n);
    scenes_json.push_back({{"scene", "synthetic"}, {"colors", colors.size()}});
    if (!run_scene("synthetic", colors, {}, runs, inset, refine, images, block, only, rows))
      return 1;
    print_summary("synthetic", rows, summary_json);
  }
  if (!json_path.empty()) {
    nlohmann::json j;
    j["mips"] = mips;
    j["inset"] = inset;
    j["runs"] = runs;
    j["rates_from"] = g_cpu_time ? "process CPU time (per core)" : "wall clock";
    j["scenes"] = scenes_json;
    j["at_38_5_db"] = summary_json;
    j["results"] = nlohmann::json::array();
    for (const Row& r : rows) {
      nlohmann::json o{
          {"scene", r.scene},
          {"codec", r.codec},
          {"setting", r.setting},
          {"colors", r.colors},
          {"bytes", r.bytes},
          {"bits_per_color", r.bpc},
          {"rgb_psnr", std::isfinite(r.rgb_psnr) ? nlohmann::json(r.rgb_psnr) : nullptr},
          {"y_psnr", std::isfinite(r.y_psnr) ? nlohmann::json(r.y_psnr) : nullptr},
          {"max_abs_error", r.max_abs},
          {"max_euclidean_error", r.max_euclid},
          {"encode_mcolors_per_s", r.enc_mcps},
          {"open_mcolors_per_s", r.open_mcps},
          {"decode_mcolors_per_s", r.dec_mcps},
          {"random_mdecodes_per_s", r.ra_mdps},
          {"coherent_mdecodes_per_s", r.coh_mdps}};
      if (r.const_share >= 0) o["constant_share"] = r.const_share;
      if (!r.blocks_by_bpw.empty()) o["blocks_by_bpw"] = r.blocks_by_bpw;
      j["results"].push_back(o);
    }
    if (!voxdag::bench::write_json(json_path, j)) return 1;
  }
  return 0;
}
