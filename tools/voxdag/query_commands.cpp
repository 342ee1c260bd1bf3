// The commands of the voxdag tool that only open and read a .vdag, info and query, and what the
// other commands share with them: the error printers, the output checks, the info table. Linked
// into both binaries (tools/voxdag/CMakeLists.txt): `voxdag`, which runs these itself and hands
// every other command to `voxdag-full` (forward.cpp), and `voxdag-full`, which runs them all.
// Only voxdag::query (core, format, query) is used here, so `voxdag` loads no codec, mesh, MPI
// or HTTP library at start.
#include <array>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "voxdag/format.hpp"
#include "voxdag/inspect.hpp"
#include "voxdag/io.hpp"
#include "voxdag/metadata.hpp"

namespace voxdag::cli {

// 1234567 -> "1,234,567".
std::string grouped(std::uint64_t v) {
  std::string s = std::to_string(v);
  for (int i = static_cast<int>(s.size()) - 3; i > 0; i -= 3)
    s.insert(static_cast<std::size_t>(i), ",");
  return s;
}

std::string human_bytes(std::uint64_t b) {
  if (b < 10 * 1024) return fmt::format("{} B", b);
  if (b < 10 * 1024 * 1024) return fmt::format("{:.1f} KiB", b / 1024.0);
  if (b < 10ull * 1024 * 1024 * 1024) return fmt::format("{:.1f} MiB", b / (1024.0 * 1024));
  return fmt::format("{:.2f} GiB", b / (1024.0 * 1024 * 1024));
}

namespace {

// "build" lines: the seconds of each stage the metadata records, in pipeline order, and the peak
// memory (after each stage where recorded).
void print_build_costs(const VdagMetadata& meta) {
  std::string line;
  for (const char* stage :
       {"import", "load", "bin", "voxelize", "dag", "dag_finish", "color_stream", "color_encode"}) {
    const auto s = meta.seconds.find(stage);
    if (s == meta.seconds.end()) continue;
    line += fmt::format("{}{} {:.2f} s", line.empty() ? "" : ", ", stage, s->second);
  }
  if (!line.empty()) fmt::print("build     {}\n", line);
  if (meta.peak_rss_bytes) {
    std::string after;
    for (const char* stage : {"load", "voxelize"}) {
      const auto a = meta.peak_rss_bytes_after.find(stage);
      if (a == meta.peak_rss_bytes_after.end()) continue;
      after +=
          fmt::format("{}{} {}", after.empty() ? " (after " : ", ", stage, human_bytes(a->second));
    }
    if (!after.empty()) after += ")";
    fmt::print("memory    peak {}{}\n", human_bytes(*meta.peak_rss_bytes), after);
  }
  // --memory builds: the budget and what went to temporary files.
  if (meta.memory && meta.memory->budget_bytes) {
    const MetaMemory& m = *meta.memory;
    fmt::print("          budget {}, spilled {} to temporary files{}\n",
               human_bytes(m.budget_bytes), human_bytes(m.spilled_bytes),
               m.spilled_after_colors
                   ? fmt::format(" (from color {})", grouped(m.spilled_after_colors))
                   : "");
  }
}

// "bounds    x 3-60, y 0-63, z 10-41 (58 x 64 x 32)" or "bounds    empty".
void print_bounds(const Dag& dag) {
  const auto b = voxel_box(dag);
  if (!b) {
    fmt::print("bounds    empty\n");
    return;
  }
  fmt::print("bounds    x {}-{}, y {}-{}, z {}-{} ({} x {} x {} voxels)\n", b->min.x, b->max.x,
             b->min.y, b->max.y, b->min.z, b->max.z, b->max.x - b->min.x + 1,
             b->max.y - b->min.y + 1, b->max.z - b->min.z + 1);
}

}  // namespace

// {"min": [x, y, z], "max": [x, y, z]} (inclusive), null when empty.
nlohmann::json bounds_json(const Dag& dag) {
  const auto b = voxel_box(dag);
  if (!b) return nullptr;
  return {{"min", {b->min.x, b->min.y, b->min.z}}, {"max", {b->max.x, b->max.y, b->max.z}}};
}

void print_info(const std::string& file, const VdagContents& contents) {
  const SceneInfo i = scene_info(contents);
  const VdagMetadata meta = metadata_from_json(contents.metadata_json);
  fmt::print("file      {}\n", file);
  if (meta.source) fmt::print("source    {}\n", *meta.source);
  fmt::print("grid      {}^3 ({} levels)\n", i.resolution, i.levels);
  fmt::print("voxels    {}\n", grouped(i.voxel_count));
  print_bounds(contents.dag);
  fmt::print("DAG       {} nodes, {}, {:.3f} bits/voxel, index {}, variant {}\n",
             grouped(i.node_count), human_bytes(i.dag_bytes), i.bits_per_voxel, i.index,
             i.dag_variant);
  fmt::print("DAG bytes masks {}, counts {}, pointers {}, mirror bits {}, bricks {}\n",
             grouped(i.dag_parts.masks), grouped(i.dag_parts.counts), grouped(i.dag_parts.pointers),
             grouped(i.dag_parts.mirrors), grouped(i.dag_parts.bricks));
  fmt::print("colors    {} {} ({}), codec {}, {:.2f} bits/color\n", grouped(i.color_count),
             i.mips ? "slots at all levels" : "leaf colors", human_bytes(i.color_bytes),
             i.codec_spec, i.bits_per_color);
  if (i.color_error && i.color_error->mse == 0) {
    fmt::print("          lossless ({})\n", i.color_error_reference == "exact"
                                                ? "identical to the exact colors"
                                                : "identical to the colors it was recoded from");
  } else if (i.color_error) {
    fmt::print(
        "          RGB-PSNR {:.2f} dB, Y-PSNR {:.2f} dB, max error {} ({:.4f}) vs. {}\n",
        i.color_error->rgb_psnr, i.color_error->y_psnr, i.color_error->max_abs_error,
        i.color_error->max_euclidean_error,
        i.color_error_reference == "exact" ? "the exact colors" : "the colors it was recoded from");
  }
  print_build_costs(meta);
  // What the mesh loader worked around, one line each.
  for (const std::string& w : meta.warnings) fmt::print("warning   {}\n", w);
  fmt::print("\nlevel  cell size        nodes        bytes\n");
  for (std::size_t d = 0; d < i.nodes_per_level.size(); ++d) {
    const bool brick = d + 1 == i.nodes_per_level.size();
    fmt::print("{:>5}  {:>9}  {:>11}  {:>11}{}\n", d, 1ull << (i.levels - d),
               grouped(i.nodes_per_level[d]), grouped(i.bytes_per_level[d]),
               brick ? "  (4^3 bricks)" : "");
  }
}

namespace {

// Parses "x y z" (non-negative integers, blank-separated, nothing else but a trailing comment
// after '#'); nullopt otherwise.
std::optional<std::array<std::uint32_t, 3>> parse_point(const std::string& line) {
  std::istringstream in(line.substr(0, line.find('#')));
  std::array<std::int64_t, 3> v{};
  if (!(in >> v[0] >> v[1] >> v[2])) return std::nullopt;
  std::string rest;
  if (in >> rest) return std::nullopt;
  std::array<std::uint32_t, 3> out{};
  for (int k = 0; k < 3; ++k) {
    if (v[k] < 0 || v[k] > 0xffffffffLL) return std::nullopt;
    out[k] = static_cast<std::uint32_t>(v[k]);
  }
  return out;
}

bool is_blank(const std::string& line) {
  return line.substr(0, line.find('#')).find_first_not_of(" \t\r") == std::string::npos;
}

// One query (x, y, z at `level`, a level Scene::check_lookup_level accepts), printed as
// run_query documents. Returns the exit code: 2 when the cell lies outside the grid at that level.
int query_one(const Scene& scene, std::uint32_t level, std::uint32_t x, std::uint32_t y,
              std::uint32_t z, bool json, const std::string& where) {
  const auto hit = scene.lookup(level, x, y, z);
  if (!hit) return usage_error(where + hit.error().message);
  nlohmann::json j{{"x", x}, {"y", y}, {"z", z}, {"level", level}};
  if (!*hit) {
    j["empty"] = true;
    fmt::print("{}\n", json ? j.dump() : "empty");
    return 0;
  }
  const auto [slot, c] = **hit;
  if (json) {
    j["empty"] = false;
    j["slot"] = slot;
    j["rgb"] = {c.r, c.g, c.b};
    j["hex"] = fmt::format("#{:02x}{:02x}{:02x}", c.r, c.g, c.b);
    fmt::print("{}\n", j.dump());
  } else {
    fmt::print("{} {} {}  #{:02x}{:02x}{:02x}  (slot {})\n", c.r, c.g, c.b, c.r, c.g, c.b, slot);
  }
  return 0;
}

// Scene::open of `file`, with the codec looked up in this binary's registry first: a codec it
// does not hold is handed to unregistered_codec (forward.cpp in `voxdag`: `voxdag-full` runs the
// whole command), whose exit code is then stored in `handed` (the scene is then an error not to
// print); commands.cpp in `voxdag-full` holds every codec.
Result<Scene> open_scene(const std::string& file, const VdagOpenSettings& settings,
                         std::optional<int>& handed) {
  auto contents = open_vdag(file, settings);
  VOXDAG_RETURN_IF_ERROR(contents);
  if (!find_codec(contents->codec)) {
    handed = unregistered_codec(contents->codec);
    if (handed) return fail(ErrorCode::kUnsupported, "handed to voxdag-full", file);
  }
  auto scene = Scene::from_contents(std::move(*contents));
  if (!scene) return tl::unexpected(with_file(scene.error(), file));
  return scene;
}

}  // namespace

void print_built(bool json, const std::string& output, const VdagContents& contents) {
  // Printed from the contents, not an opened Scene: the payload may be in temporary files or be
  // the color stream itself, and is never copied for this.
  if (json) {
    auto j = nlohmann::json::parse(scene_info_json(contents));
    j["file"] = output;
    j["occupied_bounds"] = bounds_json(contents.dag);
    fmt::print("{}\n", j.dump());
  } else {
    print_info(output, contents);
  }
}

int print_error(std::string_view what, int exit_code) {
  fmt::print(stderr, "voxdag: error: {}\n", what);
  return exit_code;
}

int report_error(const Error& e) {
  return print_error(e.to_string(), e.code == ErrorCode::kInvalidArgument ? 2 : 1);
}

int usage_error(const std::string& msg) {
  return print_error(msg, 2);
}

int check_output(const std::string& path, const char* what, std::vector<std::string> exts,
                 bool stdout_ok) {
  if (path == "-") {
    if (stdout_ok) return 0;
    return usage_error(fmt::format("{} -: this output cannot go to stdout; name a file", what));
  }
  if (exts.empty()) return 0;
  const std::string ext = lower_extension(path);
  for (const std::string& e : exts)
    if (ext == e) return 0;
  std::string list;
  for (const std::string& e : exts) list += (list.empty() ? "" : ", ") + e;
  return usage_error(fmt::format("{} {}: the file name must end in {}{}", what, path, list,
                                 stdout_ok ? " (or be - for stdout)" : ""));
}

int check_vdag_memory(const GlobalOptions& g, const std::string& file) {
  if (g.max_memory == 0) return 0;
  const auto need = vdag_open_memory(file);
  if (!need || *need <= g.max_memory) return 0;  // a bad file: the command names its error
  return report_error(Error{ErrorCode::kTooLarge,
                            fmt::format("opening this .vdag needs about {} bytes of memory (its "
                                        "DAG, the checks' scratch and the codec's needs), more "
                                        "than --max-memory {} bytes",
                                        *need, g.max_memory),
                            file, -1});
}

int run_info(const GlobalOptions&, const InfoOptions& o) {
  std::optional<int> handed;
  auto scene = open_scene(o.file, {.verify_colors = o.verify}, handed);
  if (handed) return *handed;
  if (!scene) return report_error(scene.error());
  if (o.json) {
    auto j = nlohmann::json::parse(scene->info_json());
    j["occupied_bounds"] = bounds_json(scene->dag());
    fmt::print("{}\n", j.dump());
  } else {
    print_info(o.file, scene->contents());
  }
  return 0;
}

int run_query(const GlobalOptions&, const QueryOptions& o) {
  std::optional<int> handed;
  auto scene = open_scene(o.file, {.verify_colors = o.verify}, handed);
  if (handed) return *handed;
  if (!scene) return report_error(scene.error());
  const std::uint32_t level = o.level.value_or(scene->dag().levels());
  // Once for a batch, before its first line.
  if (auto r = scene->check_lookup_level(level); !r) {
    return report_error(with_file(r.error(), o.file));
  }
  if (o.points.empty()) return query_one(*scene, level, o.x, o.y, o.z, o.json, "");
  // Batch: one output line per input line; a bad line stops with a usage error naming it.
  std::ifstream file;
  if (o.points != "-") {
    file.open(o.points);
    if (!file) {
      return report_error(Error{ErrorCode::kIo, "cannot open the points file", o.points});
    }
  }
  std::istream& in = o.points == "-" ? std::cin : file;
  const std::string name = o.points == "-" ? "stdin" : o.points;
  std::string line;
  for (std::uint64_t n = 1; std::getline(in, line); ++n) {
    if (is_blank(line)) continue;
    const auto p = parse_point(line);
    if (!p) return usage_error(fmt::format("{}:{}: expected 'x y z', got '{}'", name, n, line));
    const int c = query_one(*scene, level, (*p)[0], (*p)[1], (*p)[2], o.json,
                            fmt::format("{}:{}: ", name, n));
    if (c != 0) return c;
  }
  return 0;
}

}  // namespace voxdag::cli
