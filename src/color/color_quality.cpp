// The "color_quality" metadata object: accumulation block by block, and reading it back.
#include "color/color_quality.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace voxdag {

Result<void> ColorQualityAccumulator::add(std::span<const Rgb8> reference,
                                          std::span<const Rgb8> decoded) {
  if (reference.empty()) return {};
  if (reference.data() == decoded.data() && reference.size() == decoded.size()) {
    count_ += reference.size();  // the same colors (a lossless stream): no error, nothing to add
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
  auto finite = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  j["rgb_psnr"] = finite(total.rgb_psnr);
  j["y_psnr"] = finite(total.y_psnr);
  j["mse"] = total.mse;
  j["max_abs_error"] = total.max_abs_error;
  j["max_euclidean_error"] = total.max_euclidean_error;
  j["bits_per_color"] = bits_per_color(payload_bytes, count_);
  return j;
}

Result<nlohmann::json> color_quality_json(std::span<const Rgb8> reference,
                                          const ColorDecoder& decoder, std::uint64_t payload_bytes,
                                          std::string_view reference_kind) {
  constexpr std::size_t kBlock = ColorStream::kBlockColors;
  std::vector<Rgb8> decoded(std::min<std::size_t>(kBlock, reference.size()));
  ColorQualityAccumulator acc;
  for (std::size_t first = 0; first < reference.size(); first += kBlock) {
    const std::span<Rgb8> block(decoded.data(), std::min(kBlock, reference.size() - first));
    decoder.decode(first, block);
    if (auto r = acc.add(reference.subspan(first, block.size()), block); !r)
      return tl::unexpected(r.error());
  }
  return acc.json(reference_kind, payload_bytes);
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

}  // namespace voxdag
