// color_quality.hpp (private) — the "color_quality" object of the .vdag metadata: the error of
// the stored colors against a reference, recorded by build_contents and Scene::recode and read
// back by Scene::info.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "voxdag/codec.hpp"
#include "voxdag/metrics.hpp"

namespace voxdag {

// Opens `payload` with the codec `codec`, decodes every color and compares with `reference`;
// {"reference", "rgb_psnr", "y_psnr", "mse", "max_abs_error", "max_euclidean_error",
// "bits_per_color"}, PSNRs null when the colors are identical. An empty stream gives an object
// with the reference only. Errors: the codec's.
Result<nlohmann::json> color_quality_json(std::span<const Rgb8> reference, std::string_view codec,
                                          const std::vector<std::uint8_t>& payload,
                                          std::string_view reference_kind,
                                          const SlotCodes& codes = {});

// The same figures accumulated block by block (blocks in stream order; color_quality_json uses
// blocks of ColorStream::kBlockColors colors, and the same blocks give the same JSON).
class ColorQualityAccumulator {
 public:
  // Adds one block; reference.size() == decoded.size(). Errors: compare_colors'. The same span
  // twice (raw: the payload is the stream) counts as identical without comparing.
  Result<void> add(std::span<const Rgb8> reference, std::span<const Rgb8> decoded);
  // The "color_quality" object for `payload_bytes` of payload; as color_quality_json.
  nlohmann::json json(std::string_view reference_kind, std::uint64_t payload_bytes) const;

 private:
  std::uint64_t count_ = 0;
  ColorErrorStats total_;
  double sq_ = 0, y_sq_ = 0;  // summed squared errors (all channels / luma)
};

// The figures of a metadata object's "color_quality", nullopt when absent or malformed;
// `reference_kind` receives its "reference".
std::optional<ColorErrorStats> read_color_quality(const nlohmann::json& meta,
                                                  std::string* reference_kind);

}  // namespace voxdag
