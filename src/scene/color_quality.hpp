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

#include "voxdag/metrics.hpp"

namespace voxdag {

// Opens `payload` with the codec `codec`, decodes every color and compares with `reference`;
// {"reference", "rgb_psnr", "y_psnr", "mse", "max_abs_error", "max_euclidean_error",
// "bits_per_color"}, PSNRs null when the colors are identical. An empty stream gives an object
// with the reference only. Errors: the codec's.
Result<nlohmann::json> color_quality_json(std::span<const Rgb8> reference, std::string_view codec,
                                          const std::vector<std::uint8_t>& payload,
                                          std::string_view reference_kind);

// The figures of a metadata object's "color_quality", nullopt when absent or malformed;
// `reference_kind` receives its "reference".
std::optional<ColorErrorStats> read_color_quality(const nlohmann::json& meta,
                                                  std::string* reference_kind);

}  // namespace voxdag
