// The viewer's site: embedded assets plus one scene's data files, and export-web.
#include <system_error>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "voxdag/camera.hpp"
#include "voxdag/io.hpp"
#include "voxdag/up_axis.hpp"
#include "voxdag/web.hpp"

namespace voxdag {
namespace {

template <class T>
std::span<const std::uint8_t> as_bytes_of(std::span<const T> v) {
  return {reinterpret_cast<const std::uint8_t*>(v.data()), v.size_bytes()};
}

std::span<const std::uint8_t> as_bytes_of(const std::string& s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

constexpr std::uint64_t k4G = std::uint64_t{1} << 32;

// scene.json: what the viewer needs besides the arrays (see web.hpp).
Result<std::string> scene_json(const Scene& scene, std::string_view name, std::string_view codec,
                               bool transcoded, std::uint64_t payload_bytes) {
  const Dag& dag = scene.dag();
  auto up = metadata_up_axis(scene.metadata_json());
  VOXDAG_RETURN_IF_ERROR(up);
  const Bounds b = occupied_bounds(dag);
  // The cells the automatic views frame (fit_camera), as voxdag render takes them.
  nlohmann::json cells{{"size", 0}, {"lo", nlohmann::json::array()}};
  for (const CellBox& c : occupied_cells(dag)) {
    cells["size"] = c.size;
    for (std::uint32_t v : c.lo) cells["lo"].push_back(v);
  }
  const SceneInfo info = scene.info();
  nlohmann::json j{
      {"name", std::string(name)},
      {"levels", dag.levels()},
      {"resolution", dag.resolution()},
      {"index", std::string(index_variant_name(dag.index_variant()))},
      {"mips", dag.mips()},
      {"voxels", dag.voxel_count()},
      {"slots", dag.slot_count()},
      {"words", dag.words().size()},
      {"bricks", dag.bricks().size()},
      {"big_counts", dag.big_counts().size()},
      {"codec", std::string(codec)},
      {"stored_codec", info.codec_spec.empty() ? scene.codec() : info.codec_spec},
      {"transcoded_from", transcoded ? nlohmann::json(scene.codec()) : nlohmann::json(nullptr)},
      {"payload_bytes", payload_bytes},
      {"up_axis", up->value_or(2)},
      {"bounds",
       {{"lo", {b.lo[0], b.lo[1], b.lo[2]}},
        {"hi", {b.hi[0], b.hi[1], b.hi[2]}},
        {"empty", b.empty}}},
      {"cells", std::move(cells)},
      {"dag_bytes", info.dag_bytes},
      {"color_bytes", info.color_bytes},
      {"bits_per_voxel", info.bits_per_voxel},
      {"bits_per_color", info.bits_per_color}};
  // The file's META as it is (parse_vdag checked that it is a JSON object).
  j["metadata"] = nlohmann::json::parse(scene.metadata_json(), nullptr, false);
  return j.dump(1);
}

}  // namespace

bool gpu_decodes_codec(std::string_view codec) {
  // The codec's own word: the page (web/colors.js) has a decoder for each codec that says
  // gpu_decodable, and the web tests load a file of each.
  const Result<const ColorCodec*> c = find_codec(codec);
  return c && (*c)->capabilities().gpu_decodable;
}

const WebSite::File* WebSite::find(std::string_view path) const {
  if (path == "/") path = "/index.html";
  for (const auto& [p, f] : files_) {
    if (p == path) return &f;
  }
  return nullptr;
}

Result<std::shared_ptr<const WebSite>> make_web_site(std::shared_ptr<const Scene> scene,
                                                     std::string_view name) {
  auto site = std::make_shared<WebSite>();
  const Dag& dag = scene->dag();
  if (dag.slot_count() >= k4G || dag.words().size() >= k4G || dag.bricks().size() >= k4G) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("viewer: {} color slots, {} words, {} bricks: the viewer addresses "
                            "fewer than 2^32 of each",
                            dag.slot_count(), dag.words().size(), dag.bricks().size()));
  }
  std::string codec = scene->codec();
  std::span<const std::uint8_t> payload = scene->payload_bytes();
  if (!gpu_decodes_codec(codec) || !(*find_codec(codec))->gpu_decodes(payload)) {
    // Decoded once to raw: 3 bytes per slot, r g b (the raw codec's payload).
    const std::vector<Rgb8> colors = scene->decoded_colors();
    site->payload_.resize(colors.size() * 3);
    for (std::size_t i = 0; i < colors.size(); ++i) {
      site->payload_[3 * i] = colors[i].r;
      site->payload_[3 * i + 1] = colors[i].g;
      site->payload_[3 * i + 2] = colors[i].b;
    }
    payload = site->payload_;
    codec = "raw";
    site->transcoded_ = true;
  }
  if (payload.size() >= k4G) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("viewer: color payload of {} bytes (the viewer addresses < 4 GiB)",
                            payload.size()));
  }
  auto json = scene_json(*scene, name, codec, site->transcoded_, payload.size());
  VOXDAG_RETURN_IF_ERROR(json);
  site->scene_json_ = std::move(*json);
  for (const WebAsset& a : web_assets()) {
    site->files_.push_back({std::string(a.path), {a.content_type, a.bytes}});
  }
  constexpr std::string_view kBin = "application/octet-stream";
  site->files_.push_back(
      {"/data/scene.json", {"application/json", as_bytes_of(site->scene_json_)}});
  site->files_.push_back({"/data/nodes.bin", {kBin, as_bytes_of(dag.words())}});
  site->files_.push_back({"/data/bricks.bin", {kBin, as_bytes_of(dag.bricks())}});
  site->files_.push_back({"/data/big.bin", {kBin, as_bytes_of(dag.big_counts())}});
  site->files_.push_back({"/data/colors.bin", {kBin, payload}});
  site->scene_ = std::move(scene);
  return std::shared_ptr<const WebSite>(std::move(site));
}

Result<void> export_web_site(const WebSite& site, const std::filesystem::path& dir) {
  for (const auto& [path, file] : site.files()) {
    const std::filesystem::path out = dir / std::filesystem::path(path.substr(1));
    std::error_code ec;
    std::filesystem::create_directories(out.parent_path(), ec);
    if (ec) {
      return fail(ErrorCode::kIo, fmt::format("cannot create folder: {}", ec.message()),
                  out.parent_path().string());
    }
    if (auto w = write_file_atomic(out, file.bytes); !w) return w;
  }
  return {};
}

}  // namespace voxdag
