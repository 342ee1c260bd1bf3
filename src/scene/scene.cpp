// Scene: an opened .vdag with its color decoder; queries and info.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include <nlohmann/json.hpp>

#include "scene/color_quality.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {

Result<void> ColorQualityAccumulator::add(std::span<const Rgb8> reference,
                                          std::span<const Rgb8> decoded) {
  if (reference.empty()) return {};
  if (reference.data() == decoded.data() && reference.size() == decoded.size()) {
    count_ += reference.size();  // the same colors (a raw payload): no error, nothing to add
    return {};
  }
  auto e = compare_colors(reference, decoded);
  if (!e) return tl::unexpected(e.error());
  const auto n = static_cast<double>(reference.size());
  sq_ += e->mse * n;
  // compare_colors reports luma as a PSNR; its mean squared error comes back from it.
  if (std::isfinite(e->y_psnr)) y_sq_ += 255.0 * 255.0 / std::pow(10.0, e->y_psnr / 10) * n;
  total_.max_abs_error = std::max(total_.max_abs_error, e->max_abs_error);
  total_.max_euclidean_error = std::max(total_.max_euclidean_error, e->max_euclidean_error);
  count_ += reference.size();
  return {};
}

nlohmann::json ColorQualityAccumulator::json(std::string_view reference_kind,
                                             std::uint64_t payload_bytes) const {
  nlohmann::json j{{"reference", reference_kind}};
  if (count_ == 0) return j;
  ColorErrorStats total = total_;
  const auto count = static_cast<double>(count_);
  total.mse = sq_ / count;
  total.rgb_psnr = psnr_from_mse(total.mse);
  total.y_psnr = psnr_from_mse(y_sq_ / count);
  const ColorErrorStats* e = &total;
  auto finite = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  j["rgb_psnr"] = finite(e->rgb_psnr);
  j["y_psnr"] = finite(e->y_psnr);
  j["mse"] = e->mse;
  j["max_abs_error"] = e->max_abs_error;
  j["max_euclidean_error"] = e->max_euclidean_error;
  j["bits_per_color"] = bits_per_color(payload_bytes, count_);
  return j;
}

Result<nlohmann::json> color_quality_json(std::span<const Rgb8> reference, std::string_view codec,
                                          const std::vector<std::uint8_t>& payload,
                                          std::string_view reference_kind, const SlotCodes& codes) {
  if (reference.empty()) return nlohmann::json{{"reference", reference_kind}};
  // Block by block, so that a multi-GiB stream is never decoded whole: the raw codec's payload
  // is read in place (it is the colors), any other codec's through its decoder.
  std::unique_ptr<ColorDecoder> decoder;
  const bool raw = codec == raw_codec().name();
  if (raw) {
    if (payload.size() != reference.size() * sizeof(Rgb8)) {
      return fail(ErrorCode::kCorrupt, "raw payload size does not match the color count");
    }
  } else {
    auto c = find_codec(codec);
    if (!c) return tl::unexpected(c.error());
    auto dec = (*c)->open_with_codes(payload, reference.size(), codes);
    if (!dec) return tl::unexpected(dec.error());
    decoder = std::move(*dec);
  }
  constexpr std::size_t kBlock = ColorStream::kBlockColors;
  std::vector<Rgb8> decoded(std::min<std::size_t>(kBlock, reference.size()));
  ColorQualityAccumulator acc;
  for (std::size_t first = 0; first < reference.size(); first += kBlock) {
    const std::size_t n = std::min(kBlock, reference.size() - first);
    const std::span<Rgb8> block(decoded.data(), n);
    if (raw) {
      std::memcpy(block.data(), payload.data() + first * sizeof(Rgb8), n * sizeof(Rgb8));
    } else {
      decoder->decode(first, block);
    }
    if (auto r = acc.add(reference.subspan(first, n), block); !r) return tl::unexpected(r.error());
  }
  return acc.json(reference_kind, payload.size());
}

std::optional<ColorErrorStats> read_color_quality(const nlohmann::json& meta,
                                                  std::string* reference_kind) {
  if (!meta.is_object() || !meta.contains("color_quality")) return std::nullopt;
  const auto& q = meta["color_quality"];
  if (!q.is_object() || !q.contains("mse") || !q["mse"].is_number()) return std::nullopt;
  auto num = [&](const char* key, double inf) {
    return q.contains(key) && q[key].is_number() ? q[key].get<double>() : inf;
  };
  ColorErrorStats e;
  e.mse = num("mse", 0);
  e.rgb_psnr = num("rgb_psnr", INFINITY);
  e.y_psnr = num("y_psnr", INFINITY);
  e.max_abs_error = static_cast<int>(num("max_abs_error", 0));
  e.max_euclidean_error = num("max_euclidean_error", 0);
  if (reference_kind) {
    *reference_kind = q.contains("reference") && q["reference"].is_string()
                          ? q["reference"].get<std::string>()
                          : "";
  }
  return e;
}

Result<Scene> Scene::from_contents(VdagContents contents) {
  if (auto r = contents.load_payload(); !r) return tl::unexpected(r.error());
  auto codec = find_codec(contents.codec);
  if (!codec) return tl::unexpected(codec.error());
  if (contents.color_count != contents.dag.slot_count()) {
    return fail(ErrorCode::kCorrupt, "color count differs from the DAG's slot count");
  }
  Scene s;
  s.contents_ = std::make_unique<VdagContents>(std::move(contents));
  const VdagContents& c = *s.contents_;
  auto decoder = (*codec)->open_with_codes(c.color_payload, c.color_count, slot_codes_of(c.dag));
  if (!decoder) return tl::unexpected(decoder.error());
  s.decoder_ = std::move(*decoder);
  return s;
}

SlotCodes slot_codes_of(const Dag& dag) {
  if (dag.mips()) return {};
  return [&dag](std::uint64_t first, std::span<std::uint64_t> codes) {
    dag.voxel_codes(first, codes);
  };
}

Result<Scene> Scene::open(const std::filesystem::path& path) {
  auto contents = read_vdag(path);
  if (!contents) return tl::unexpected(contents.error());
  auto scene = from_contents(std::move(*contents));
  if (!scene) return tl::unexpected(with_file(scene.error(), path.string()));
  return scene;
}

std::optional<Rgb8> Scene::color(std::uint32_t x, std::uint32_t y, std::uint32_t z) const {
  const auto i = dag().voxel_index(x, y, z);
  if (!i) return std::nullopt;
  return decoder_->at(*i);
}

std::optional<Rgb8> Scene::node_color(std::uint32_t level, std::uint32_t x, std::uint32_t y,
                                      std::uint32_t z) const {
  const auto i = dag().node_index(level, x, y, z);
  if (!i) return std::nullopt;
  return decoder_->at(*i);
}

VoxelSet Scene::voxels() const {
  VoxelSet v;
  v.levels = dag().levels();
  v.codes.reserve(dag().voxel_count());
  v.colors.reserve(dag().voxel_count());
  dag().for_each_voxel([&](std::uint64_t code, std::uint64_t slot) {
    v.codes.push_back(code);
    v.colors.push_back(decoder_->at(slot));
  });
  return v;
}

std::vector<Rgb8> Scene::decoded_colors() const {
  std::vector<Rgb8> out(decoder_->size());
  decoder_->decode(0, out);
  return out;
}

Result<VdagContents> Scene::recode(const std::string& spec) const {
  const std::vector<Rgb8> colors = decoded_colors();
  const SlotCodes codes = slot_codes_of(contents_->dag);
  auto payload = encode_colors(colors, spec, codes);
  if (!payload) return tl::unexpected(payload.error());
  VdagContents c;
  c.dag = contents_->dag;
  c.codec = parse_codec_spec(spec).name;
  c.color_count = colors.size();
  c.color_payload = std::move(*payload);
  auto meta = nlohmann::json::parse(contents_->metadata_json, nullptr, false);
  if (!meta.is_object()) meta = nlohmann::json::object();
  meta["recoded"] = {{"from_codec", contents_->codec}, {"to_codec", spec}};
  meta["settings"]["codec"] = spec;
  // Against the exact colors only when this file's colors were exact (lossless or raw); else
  // against the colors this file held.
  std::string previous_kind;
  const auto previous = read_color_quality(meta, &previous_kind);
  const bool exact =
      contents_->codec == "raw" || (previous && previous_kind == "exact" && previous->mse == 0);
  auto quality =
      color_quality_json(colors, c.codec, c.color_payload, exact ? "exact" : "recoded-from", codes);
  if (!quality) return tl::unexpected(quality.error());
  meta["color_quality"] = std::move(*quality);
  c.metadata_json = meta.dump();
  return c;
}

SceneInfo Scene::info() const {
  return scene_info(*contents_);
}

std::string Scene::info_json() const {
  return scene_info_json(*contents_);
}

SceneInfo scene_info(const VdagContents& contents) {
  const Dag& d = contents.dag;
  SceneInfo i;
  i.resolution = d.resolution();
  i.levels = d.levels();
  i.voxel_count = d.voxel_count();
  i.node_count = d.node_count();
  i.nodes_per_level = d.nodes_per_level();
  i.bytes_per_level = d.bytes_per_level();
  i.dag_bytes = d.byte_size();
  i.color_count = contents.color_count;
  i.color_bytes = contents.payload_size();
  i.bits_per_voxel = i.voxel_count ? 8.0 * static_cast<double>(i.dag_bytes) / i.voxel_count : 0;
  i.bits_per_color = i.color_count ? 8.0 * static_cast<double>(i.color_bytes) / i.color_count : 0;
  i.codec = contents.codec;
  const auto meta = nlohmann::json::parse(contents.metadata_json, nullptr, false);
  i.codec_spec = i.codec;
  if (meta.is_object() && meta.contains("settings") && meta["settings"].is_object() &&
      meta["settings"].contains("codec") && meta["settings"]["codec"].is_string()) {
    i.codec_spec = meta["settings"]["codec"].get<std::string>();
  }
  i.color_error = read_color_quality(meta, &i.color_error_reference);
  i.index = std::string(index_variant_name(d.index_variant()));
  i.mips = d.mips();
  return i;
}

std::string scene_info_json(const VdagContents& contents) {
  const SceneInfo i = scene_info(contents);
  nlohmann::json j;
  j["resolution"] = i.resolution;
  j["levels"] = i.levels;
  j["voxel_count"] = i.voxel_count;
  j["node_count"] = i.node_count;
  j["nodes_per_level"] = i.nodes_per_level;
  j["bytes_per_level"] = i.bytes_per_level;
  j["dag_bytes"] = i.dag_bytes;
  j["color_count"] = i.color_count;
  j["color_bytes"] = i.color_bytes;
  j["bits_per_voxel"] = i.bits_per_voxel;
  j["bits_per_color"] = i.bits_per_color;
  j["codec"] = i.codec;
  j["codec_spec"] = i.codec_spec;
  if (i.color_error) {
    auto finite = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
    j["color_error"] = {{"reference", i.color_error_reference},
                        {"rgb_psnr", finite(i.color_error->rgb_psnr)},
                        {"y_psnr", finite(i.color_error->y_psnr)},
                        {"max_abs_error", i.color_error->max_abs_error},
                        {"max_euclidean_error", i.color_error->max_euclidean_error}};
  }
  j["index"] = i.index;
  j["mips"] = i.mips;
  j["metadata"] = nlohmann::json::parse(contents.metadata_json, nullptr, false);
  return j.dump(2);
}

}  // namespace voxdag
