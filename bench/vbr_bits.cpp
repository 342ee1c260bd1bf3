// voxdag_vbr_bits — where a vbr payload's bits go, and its random-lookup rate.
//
//   voxdag_vbr_bits [--lookups N] [--json PATH] [--dump PREFIX] SCENE.vdag SPEC...
//
// SCENE's leaf colors (a .vdag, any codec; or a mesh/.vox voxelized at 1024³) are encoded with
// each SPEC ("vbr:psnr=38.5", "vbr:threshold=0.03,version=2", "raw", ...). Per spec: bits per
// color, RGB-PSNR, and for vbr payloads the bits per color of each part of the payload (header
// and macro directory, block headers / shapes, record offsets, block colors, weights, padding;
// vbr_payload_stats), the blocks per width and the mean block length; then N (default 4 Mi)
// random at() lookups (one fixed sequence of uniformly random slots, the same for every spec) and
// their rate on one thread. Rates depend on the machine's load: compare specs of one run. The spec
// "stored" takes SCENE's own payload as it is (no encode; its PSNR is against SCENE's decoded
// colors, so infinite): with `valgrind --tool=callgrind --toggle-collect='*lookup_loop*'` the
// instructions of N lookups of a recoded file, exact whatever the load. --dump writes each spec's
// payload to PREFIX-K.bin (K = the spec's position, from 0) for voxdag_vbr_lookup_ir, which links
// the core component only (callgrind cannot run the image codecs' libraries on this machine).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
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

int main(int argc, char** argv) {
  std::size_t lookups = 4u << 20;
  std::string json_path, scene, dump;
  std::vector<std::string> specs;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--lookups" && i + 1 < argc) {
      lookups = std::strtoull(argv[++i], nullptr, 10);
    } else if (a == "--dump" && i + 1 < argc) {
      dump = argv[++i];
    } else if (a == "--json" && i + 1 < argc) {
      json_path = argv[++i];
    } else if (a.starts_with("--")) {
      std::fputs("usage: voxdag_vbr_bits [--lookups N] [--json PATH] SCENE SPEC...\n", stderr);
      return a == "--help" ? 0 : 2;
    } else if (scene.empty()) {
      scene = a;
    } else {
      specs.push_back(a);
    }
  }
  if (scene.empty() || specs.empty()) {
    std::fputs("usage: voxdag_vbr_bits [--lookups N] [--json PATH] SCENE SPEC...\n", stderr);
    return 2;
  }
  std::optional<voxdag::Scene> stored;
  auto voxels = [&]() -> voxdag::Result<voxdag::VoxelSet> {
    if (std::filesystem::path(scene).extension() == ".vdag") {
      auto s = voxdag::Scene::open(scene);
      if (!s) return tl::unexpected(s.error());
      stored.emplace(std::move(*s));
      return stored->voxels();
    }
    voxdag::BuildSettings load;
    load.resolution = 1024;
    return voxdag::load_voxels(scene, load);
  }();
  if (!voxels) {
    fmt::print(stderr, "{}\n", voxels.error().to_string());
    return 1;
  }
  const std::vector<voxdag::Rgb8> colors = voxdag::build_color_stream(*voxels, false);
  std::mt19937_64 rng(12345);
  std::vector<std::uint64_t> order(lookups);
  for (auto& i : order) i = colors.empty() ? 0 : rng() % colors.size();
  const double n = static_cast<double>(colors.size());
  fmt::print("scene {}: {} colors\n", scene, colors.size());
  fmt::print(
      "| spec | bits/color | RGB-PSNR dB | header | block headers | record offsets | block colors "
      "| weights | padding | blocks (const/1/2/3/4) | mean length | encode s | random M/s |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  nlohmann::json rows = nlohmann::json::array();
  for (const std::string& spec : specs) {
    std::vector<std::uint8_t> payload;
    double enc_s = 0;
    const std::size_t colon = spec.find(':');
    const bool use_stored = spec == "stored" && stored;
    auto codec = voxdag::find_codec(use_stored ? stored->codec() : spec.substr(0, colon));
    if (!codec) {
      fmt::print(stderr, "{}\n", codec.error().to_string());
      return 1;
    }
    const std::string options = colon == std::string::npos ? "" : spec.substr(colon + 1);
    if (use_stored) {
      payload.assign(stored->payload_bytes().begin(), stored->payload_bytes().end());
    } else {
      payload.resize((*codec)->encode_bound(colors.size()));
      voxdag::Result<std::size_t> size = 0;
      enc_s = voxdag::bench::time_s([&] { size = (*codec)->encode(colors, options, payload); });
      if (!size) {
        fmt::print(stderr, "{}: {}\n", spec, size.error().to_string());
        return 1;
      }
      payload.resize(*size);
    }
    if (!dump.empty()) {
      const auto path = fmt::format("{}-{}.bin", dump, rows.size());
      if (auto w = voxdag::write_file_atomic(path, payload); !w) {
        fmt::print(stderr, "{}\n", w.error().to_string());
        return 1;
      }
    }
    auto dec = (*codec)->open(payload, colors.size());
    if (!dec) {
      fmt::print(stderr, "{}: {}\n", spec, dec.error().to_string());
      return 1;
    }
    std::vector<voxdag::Rgb8> out(colors.size());
    (*dec)->decode(0, out);
    auto q = voxdag::compare_colors(colors, out);
    std::uint64_t sink = 0;
    const double look_s =
        voxdag::bench::time_s([&] { sink = voxdag::bench::lookup_loop(**dec, order); });
    if (sink == 1) std::puts("");
    const double bpc = 8.0 * payload.size() / n, mrate = order.size() / look_s / 1e6;
    nlohmann::json row{{"spec", spec},
                       {"bits_per_color", bpc},
                       {"rgb_psnr", q ? q->rgb_psnr : 0.0},
                       {"encode_s", enc_s},
                       {"random_mlookups_per_s", mrate}};
    auto st = voxdag::vbr_payload_stats(payload, colors.size());
    if ((*codec)->name() == "vbr" && st) {
      auto per = [&](std::uint64_t bits) { return bits / n; };
      fmt::print(
          "| {} | {:.3f} | {:.2f} | {:.3f} | {:.3f} | {:.3f} | {:.3f} | {:.3f} | {:.3f} | "
          "{}/{}/{}/{}/{}{} | {:.1f} | {:.2f} | {:.2f} |\n",
          spec, bpc, q ? q->rgb_psnr : 0.0, per(st->header_bits), per(st->shape_bits),
          per(st->index_bits), per(st->color_bits), per(st->weight_bits), per(st->pad_bits),
          st->blocks_by_bpw[0], st->blocks_by_bpw[1], st->blocks_by_bpw[2], st->blocks_by_bpw[3],
          st->blocks_by_bpw[4],
          st->version < 3 ? std::string()
                          : fmt::format(" pairs {}/{}/{}", st->pair_blocks_by_bpw[1],
                                        st->pair_blocks_by_bpw[2], st->pair_blocks_by_bpw[3]),
          n / st->blocks, enc_s, mrate);
      row["version"] = st->version;
      row["blocks"] = st->blocks;
      row["blocks_by_bpw"] = st->blocks_by_bpw;
      if (st->version >= 3) row["pair_blocks_by_bpw"] = st->pair_blocks_by_bpw;
      row["bits"] = {{"header", st->header_bits},        {"block_headers", st->shape_bits},
                     {"record_offsets", st->index_bits}, {"block_colors", st->color_bits},
                     {"weights", st->weight_bits},       {"padding", st->pad_bits}};
    } else {
      fmt::print("| {} | {:.3f} | {:.2f} | | | | | | | | | {:.2f} | {:.2f} |\n", spec, bpc,
                 q ? q->rgb_psnr : 0.0, enc_s, mrate);
    }
    std::fflush(stdout);
    rows.push_back(row);
  }
  if (!json_path.empty()) {
    nlohmann::json j{{"scene", scene}, {"colors", colors.size()}, {"rows", rows}};
    if (!voxdag::bench::write_json(json_path, j)) return 1;
  }
  return 0;
}
