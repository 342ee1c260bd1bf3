// color_quality.hpp (private) — the "color_quality" object of the .vdag metadata: the error of
// the stored colors against a reference, measured by builds (through encode_stream's compare)
// and Scene::recode, and read back by scene_info.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "voxdag/color_stream.hpp"
#include "voxdag/metrics.hpp"

namespace voxdag {

// The error figures accumulated block by block (blocks in stream order; the same blocks give the
// same JSON whoever cuts them).
class ColorQualityAccumulator {
 public:
  // Adds one block; reference.size() == decoded.size(). Errors: compare_colors'. The same span
  // twice (a lossless codec's encode_stream passes the exact colors as decoded) counts as
  // identical without comparing.
  Result<void> add(std::span<const Rgb8> reference, std::span<const Rgb8> decoded);
  // {"reference", "rgb_psnr", "y_psnr", "mse", "max_abs_error", "max_euclidean_error",
  // "bits_per_color"} for `payload_bytes` of payload, PSNRs null when the colors are identical;
  // an empty stream gives an object with the reference only.
  nlohmann::json json(std::string_view reference_kind, std::uint64_t payload_bytes) const;

 private:
  std::uint64_t count_ = 0;
  ColorErrorStats total_;
  double sq_ = 0, y_sq_ = 0;  // summed squared errors (all channels / luma)
};

// The "color_quality" object of `reference` against what `decoder` decodes, compared in blocks
// of ColorStream::kBlockColors colors (never the whole stream at once); payload_bytes gives
// bits_per_color. decoder.size() == reference.size(). Errors: compare_colors'.
Result<nlohmann::json> color_quality_json(std::span<const Rgb8> reference,
                                          const ColorDecoder& decoder, std::uint64_t payload_bytes,
                                          std::string_view reference_kind);

// The figures of a metadata object's "color_quality", nullopt when absent or malformed;
// `reference_kind` receives its "reference".
std::optional<ColorErrorStats> read_color_quality(const nlohmann::json& meta,
                                                  std::string* reference_kind);

}  // namespace voxdag
