// build_part, merge_parts and their shared steps (voxdag/partition.hpp, partition_merge.hpp).
#include <algorithm>
#include <chrono>
#include <optional>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <xxhash.h>

#include "core/threads.hpp"
#include "scene/mesh_build.hpp"
#include "scene/partition_merge.hpp"
#include "scene/stream_build.hpp"
#include "voxdag/metadata.hpp"
#include "voxdag/partition.hpp"
#include "voxdag/process_stats.hpp"
#include "voxdag/up_axis.hpp"
#include "voxdag/voxelize.hpp"

namespace voxdag {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// XXH3-64 of a file's bytes (mapped, released as it goes). kIo.
Result<std::uint64_t> file_hash(const std::filesystem::path& path) {
  auto f = FileBytes::open(path);
  VOXDAG_RETURN_IF_ERROR(f);
  XXH3_state_t* state = XXH3_createState();
  XXH3_64bits_reset(state);
  const auto b = (*f)->bytes();
  constexpr std::size_t kStep = 64 << 20;
  for (std::size_t at = 0; at < b.size(); at += kStep) {
    const std::size_t n = std::min(kStep, b.size() - at);
    XXH3_64bits_update(state, b.data() + at, n);
    (*f)->release(at, n);
  }
  const std::uint64_t h = XXH3_64bits_digest(state);
  XXH3_freeState(state);
  return h;
}

// The scene id: the input file's hash, and for a .gltf also the hashes of the external files its
// buffers and images name (scene.bin, textures), so that parts of an edited scene differ.
Result<std::uint64_t> scene_hash(const std::filesystem::path& input) {
  auto h = file_hash(input);
  if (!h || lower_extension(input) != ".gltf") return h;
  auto bytes = read_file_bytes(input);
  VOXDAG_RETURN_IF_ERROR(bytes);
  const auto j = nlohmann::json::parse(bytes->begin(), bytes->end(), nullptr, false);
  if (j.is_discarded()) return h;  // the mesh loader reports it
  std::vector<std::uint64_t> all{*h};
  for (const char* list : {"buffers", "images"}) {
    if (!j.contains(list) || !j[list].is_array()) continue;
    for (const auto& e : j[list]) {
      if (!e.is_object() || !e.contains("uri") || !e["uri"].is_string()) continue;
      const std::string uri = e["uri"].get<std::string>();
      if (uri.rfind("data:", 0) == 0) continue;
      auto f = file_hash(input.parent_path() / uri);
      if (f) all.push_back(*f);  // a missing file: the mesh loader decides
    }
  }
  return XXH3_64bits(all.data(), all.size() * sizeof all[0]);
}

// Refuses what a part cannot hold (see partition.hpp).
Result<void> check_partitionable(const BuildSettings& settings) {
  if (settings.mips) {
    return fail(ErrorCode::kInvalidArgument,
                "--part and --mpi build leaf colors only: with --mips a color above the chunk "
                "level averages voxels of several parts");
  }
  const CodecSpec spec = parse_codec_spec(settings.codec);
  if (spec.name == "auto") {  // auto_codec.hpp: a single build may choose palette, a merge cannot
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("codec {} cannot be partitioned: it chooses a codec by measuring "
                            "candidates on the whole stream, and a merge could not pick those "
                            "that encode it at once (palette), so the merged file could differ "
                            "from a single build; name a codec that streams (block:lossless, "
                            "raw, vbr, bc1, block), or recode the merged file with --codec {}",
                            settings.codec, settings.codec));
  }
  auto codec = find_codec(spec.name);
  VOXDAG_RETURN_IF_ERROR(codec);
  if (!(*codec)->capabilities().streams) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("codec {} cannot be partitioned: it encodes the whole color stream at "
                            "once (image: one 2D image; palette: one global palette), so the "
                            "merge would hold every color; use raw, vbr, bc1 or block, or recode "
                            "the merged file",
                            spec.name));
  }
  return {};
}

// Figures a part records about itself.
nlohmann::json part_figures(const PartHeader& h, double seconds, std::uint64_t estimate_part,
                            std::uint64_t estimate_total) {
  return {{"index", h.part.index},
          {"count", h.part.count},
          {"chunk_first", h.chunk_first},
          {"chunk_end", h.chunk_end},
          {"voxels", h.voxel_count},
          {"estimated_voxels", estimate_part},
          {"estimated_total", estimate_total},
          {"seconds", seconds},
          {"peak_rss_bytes", peak_rss_bytes()}};
}

}  // namespace

std::string partition_settings_json(const BuildSettings& s) {
  nlohmann::json j = {{"resolution", s.resolution},
                      {"index", index_variant_name(s.index)},
                      {"mips", s.mips},
                      {"codec", s.codec},
                      {"chunk_size", s.chunk_size},
                      {"blend_cutoff", s.blend_cutoff}};
  j["up_axis"] = s.up_axis ? nlohmann::json(std::string(1, "xyz"[*s.up_axis % 3])) : nullptr;
  return j.dump();  // nlohmann::json objects keep their keys sorted
}

Result<PartContents> build_part_unbounded(const std::filesystem::path& input,
                                          const BuildSettings& settings, PartId part);

Result<PartContents> build_part(const std::filesystem::path& input, const BuildSettings& settings,
                                PartId part) {
  VOXDAG_RETURN_IF_ERROR(check_partitionable(settings));
  if (part.count == 0 || part.index >= part.count)
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("part {}/{} does not exist", part.index, part.count));
  return detail::with_thread_bound(settings.threads,
                                   [&] { return build_part_unbounded(input, settings, part); });
}

Result<PartContents> build_part_unbounded(const std::filesystem::path& input,
                                          const BuildSettings& settings, PartId part) {
  const auto t0 = Clock::now();
  auto scene_id = scene_hash(input);
  VOXDAG_RETURN_IF_ERROR(scene_id);

  PartContents out;
  PartHeader& h = out.header;
  h.part = part;
  h.scene_id = *scene_id;
  const std::string settings_json = partition_settings_json(settings);
  h.settings_id = XXH3_64bits(settings_json.data(), settings_json.size());
  nlohmann::json input_meta;
  std::optional<detail::SceneStreamBuilder::BuiltPart> built;
  std::uint64_t estimate_part = 0, estimate_total = 0;
  if (is_mesh_file(input)) {
    auto m = detail::stream_mesh(input, settings, settings.chunk_size, part);
    VOXDAG_RETURN_IF_ERROR(m);
    input_meta = nlohmann::json::parse(to_json(detail::streamed_mesh_meta(input, *m, settings)));
    h.chunk_first = m->stats.chunk_first;
    h.chunk_end = m->stats.chunk_end;
    estimate_part = m->stats.estimate_part;
    estimate_total = m->stats.estimate_total;
    built = std::move(m->part);
  } else {
    auto voxels = load_voxels(input, settings);
    VOXDAG_RETURN_IF_ERROR(voxels);
    // Voxel files: the cuts balance the voxels counted per chunk.
    const std::uint32_t bits = detail::voxel_set_chunk_bits(voxels->levels);
    const unsigned shift = 3 * bits;
    std::vector<ChunkWeight> weights;
    for (const std::uint64_t code : voxels->codes) {
      const std::uint64_t chunk = shift >= 64 ? 0 : code >> shift;
      if (weights.empty() || weights.back().chunk != chunk) weights.push_back({chunk, 0});
      ++weights.back().weight;
    }
    const std::uint64_t total = std::uint64_t{1} << 3 * (voxels->levels - bits);
    const auto cuts = balanced_chunk_cuts(weights, part.count, total);
    h.chunk_first = cuts[part.index];
    h.chunk_end = cuts[part.index + 1];
    estimate_total = voxels->codes.size();
    auto b = detail::SceneStreamBuilder::create(settings);
    VOXDAG_RETURN_IF_ERROR(b);
    auto r = detail::add_voxel_chunks(*b, *voxels, settings, h.chunk_first, h.chunk_end);
    if (!r) return tl::unexpected(with_file(r.error(), input.string()));
    *voxels = {};
    auto p = b->finish_part();
    VOXDAG_RETURN_IF_ERROR(p);
    built = std::move(*p);
    estimate_part = built->dag.voxel_count;
    input_meta = {{"source", input.filename().string()}};
  }
  out.dag = std::move(built->dag);
  out.colors = std::move(built->stream);
  h.levels = out.dag.levels;
  h.chunk_bits = out.dag.chunk_bits;
  h.voxel_count = out.dag.voxel_count;
  h.color_count = out.colors->size();
  nlohmann::json meta;
  meta["settings"] = nlohmann::json::parse(settings_json);
  meta["input"] = std::move(input_meta);
  meta["part"] = part_figures(h, seconds_since(t0), estimate_part, estimate_total);
  meta["part"]["spilled_after_colors"] = built->spilled_after_colors;
  out.meta_json = meta.dump();
  return out;
}

namespace detail {

Result<BuildSettings> settings_of_part(const std::string& meta_json, const std::string& name) {
  try {
    const nlohmann::json s = nlohmann::json::parse(meta_json).at("settings");
    BuildSettings b;
    b.resolution = s.at("resolution").get<std::uint32_t>();
    auto index = parse_index_variant(s.at("index").get<std::string>());
    if (!index) return tl::unexpected(with_file(index.error(), name));
    b.index = *index;
    b.mips = s.at("mips").get<bool>();
    b.codec = s.at("codec").get<std::string>();
    b.chunk_size = s.at("chunk_size").get<std::uint32_t>();
    b.blend_cutoff = s.at("blend_cutoff").get<float>();
    if (!s.at("up_axis").is_null()) {
      auto up = parse_up_axis(s.at("up_axis").get<std::string>());
      if (!up) return tl::unexpected(with_file(up.error(), name));
      b.up_axis = *up;
    }
    if (b.mips) return fail(ErrorCode::kCorrupt, "part META: mips parts do not exist", name);
    return b;
  } catch (const nlohmann::json::exception& e) {
    return fail(ErrorCode::kCorrupt, fmt::format("part META settings unreadable: {}", e.what()),
                name);
  }
}

Result<std::vector<std::size_t>> check_part_set(std::span<const PartHeader> headers,
                                                std::span<const std::string> names) {
  if (headers.empty()) return fail(ErrorCode::kInvalidArgument, "merge: no parts given");
  const PartHeader& a = headers[0];
  for (std::size_t i = 1; i < headers.size(); ++i) {
    const PartHeader& b = headers[i];
    auto differ = [&](const char* what) {
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("{} and {} are parts of different builds: their {} differ", names[0],
                              names[i], what));
    };
    if (b.version != a.version) return differ("format versions");
    if (b.scene_id != a.scene_id) return differ("scenes (input file contents)");
    if (b.settings_id != a.settings_id) return differ("build settings");
    if (b.part.count != a.part.count)
      return differ(fmt::format("part counts ({} and {})", a.part.count, b.part.count).c_str());
    if (b.levels != a.levels || b.chunk_bits != a.chunk_bits) return differ("grids");
  }
  std::vector<std::size_t> order(a.part.count, headers.size());
  for (std::size_t i = 0; i < headers.size(); ++i) {
    std::size_t& slot = order[headers[i].part.index];
    if (slot != headers.size()) {
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("part {}/{} given twice: {} and {}", headers[i].part.index,
                              a.part.count, names[slot], names[i]));
    }
    slot = i;
  }
  std::vector<std::string> missing;
  for (std::uint32_t k = 0; k < a.part.count; ++k)
    if (order[k] == headers.size()) missing.push_back(fmt::format("{}/{}", k, a.part.count));
  if (!missing.empty()) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("merge: part{} {} missing", missing.size() > 1 ? "s" : "",
                            fmt::join(missing, ", ")));
  }
  const std::uint64_t total = std::uint64_t{1} << 3 * (a.levels - a.chunk_bits);
  for (std::uint32_t k = 0; k < a.part.count; ++k) {
    const PartHeader& h = headers[order[k]];
    const std::uint64_t want = k == 0 ? 0 : headers[order[k - 1]].chunk_end;
    if (h.chunk_first != want || (k + 1 == a.part.count && h.chunk_end != total))
      return fail(ErrorCode::kCorrupt,
                  fmt::format("part {} covers chunks [{}, {}), which do not follow the other "
                              "parts' ranges (expected to start at {}, the last to end at {})",
                              k, h.chunk_first, h.chunk_end, want, total),
                  names[order[k]]);
  }
  return order;
}

Result<std::shared_ptr<const ColorStream>> spill_feed(const ColorFeed& colors,
                                                      std::uint64_t expected, std::uint32_t levels,
                                                      const MergeSettings& settings) {
  ColorStreamBuilder stream(levels, false);
  VOXDAG_RETURN_IF_ERROR(stream.spill(settings.spill_dir));
  std::uint64_t done = 0;
  auto r = colors([&](std::span<const Rgb8> c) -> Result<void> {
    if (auto a = stream.add({}, c); !a) return a;
    done += c.size();
    if (!report(settings.progress, "merge", done, expected))
      return fail(ErrorCode::kInterrupted, "interrupted");
    return {};
  });
  VOXDAG_RETURN_IF_ERROR(r);
  if (done != expected) {
    return fail(
        ErrorCode::kCorrupt,
        fmt::format("merge: the parts hold {} colors, their DAGs {} voxels", done, expected));
  }
  auto s = stream.finish_stream();
  VOXDAG_RETURN_IF_ERROR(s);
  return std::make_shared<const ColorStream>(std::move(*s));
}

Result<VdagContents> contents_of_merge(DagBuilder dag, const BuildSettings& build,
                                       const MergeSettings& settings,
                                       std::shared_ptr<const ColorStream> colors,
                                       VdagMetadata meta) {
  auto t0 = Clock::now();
  auto merged = dag.finish();
  VOXDAG_RETURN_IF_ERROR(merged);
  const double dag_seconds = seconds_since(t0);
  if (colors->size() != merged->slot_count()) {
    return fail(ErrorCode::kCorrupt,
                fmt::format("merge: the parts hold {} colors, their DAGs {} voxels", colors->size(),
                            merged->slot_count()));
  }
  BuildSettings b = build;
  b.memory_budget = settings.memory_budget;
  b.spill_dir = settings.spill_dir;
  b.threads = settings.threads;
  b.progress = settings.progress;
  detail::SceneStreamBuilder::Built built{std::move(*merged), std::move(colors), 0, dag_seconds, 0};
  return detail::finish_contents(std::move(built), b, std::move(meta));
}

}  // namespace detail

Result<VdagContents> merge_parts_unbounded(std::vector<PartFile> parts,
                                           const MergeSettings& settings);

Result<VdagContents> merge_parts(std::vector<PartFile> parts, const MergeSettings& settings) {
  return detail::with_thread_bound(
      settings.threads, [&] { return merge_parts_unbounded(std::move(parts), settings); });
}

Result<VdagContents> merge_parts_unbounded(std::vector<PartFile> parts,
                                           const MergeSettings& settings) {
  const auto t0 = Clock::now();
  std::vector<PartHeader> headers;
  std::vector<std::string> names;
  for (const PartFile& p : parts) {
    headers.push_back(p.header());
    names.push_back(p.name());
  }
  auto order = detail::check_part_set(headers, names);
  VOXDAG_RETURN_IF_ERROR(order);
  const PartFile& first = parts[(*order)[0]];
  auto build = detail::settings_of_part(first.meta_json(), first.name());
  VOXDAG_RETURN_IF_ERROR(build);
  DagBuildSettings ds;
  ds.index = build->index;
  ds.threads = settings.threads;
  auto dag = DagBuilder::create(first.header().levels, first.header().chunk_bits, ds);
  VOXDAG_RETURN_IF_ERROR(dag);
  nlohmann::json figures = nlohmann::json::array();
  for (const std::size_t i : *order) {
    PartFile& p = parts[i];
    if (auto r = dag->add_partial(p.take_dag()); !r)
      return tl::unexpected(with_file(r.error(), p.name()));
    figures.push_back(nlohmann::json::parse(p.meta_json())["part"]);
    if (!report(settings.progress, "merge", 0, 1))
      return fail(ErrorCode::kInterrupted, "interrupted");
  }
  const double dag_seconds = seconds_since(t0);
  VdagMetadata meta = metadata_from_json(nlohmann::json::parse(first.meta_json())["input"].dump());
  // The parts' colors in place, one after another: the merged stream is never copied.
  std::vector<ColorStream::Borrowed> ranges;
  for (const std::size_t i : *order) ranges.push_back(parts[i].colors_in_place());
  auto stream = std::make_shared<const ColorStream>(ColorStream::borrow(std::move(ranges)));
  auto c = detail::contents_of_merge(std::move(*dag), *build, settings, std::move(stream),
                                     std::move(meta));
  if (!c) return c;
  nlohmann::json m = nlohmann::json::parse(c->metadata_json);
  m["parts"] = {{"count", headers[0].part.count},           {"engine", "merge"},
                {"hash_cons_seconds", dag_seconds},         {"merge_seconds", seconds_since(t0)},
                {"merge_peak_rss_bytes", peak_rss_bytes()}, {"parts", std::move(figures)}};
  c->metadata_json = m.dump();
  return c;
}

Result<void> merge_part_files(std::span<const std::filesystem::path> paths,
                              const std::filesystem::path& output, const MergeSettings& settings) {
  std::vector<PartFile> parts;
  for (const auto& p : paths) {
    auto f = PartFile::open(p);
    VOXDAG_RETURN_IF_ERROR(f);
    parts.push_back(std::move(*f));
  }
  auto c = merge_parts(std::move(parts), settings);
  VOXDAG_RETURN_IF_ERROR(c);
  return write_vdag(output, *c);
}

}  // namespace voxdag
