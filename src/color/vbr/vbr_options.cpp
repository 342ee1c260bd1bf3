// parse_vbr_options: the option list of a vbr codec spec (vbr_codec.hpp).
#include <charconv>
#include <cmath>
#include <string>

#include "color/codec_options.hpp"
#include "vbr_codec.hpp"

namespace voxdag {

Result<VbrOptions> parse_vbr_options(std::string_view options) {
  VbrOptions o;
  for (const auto& [key, value, has_value] : detail::split_codec_options(options)) {
    if (key != "threshold" && key != "endpoints" && key != "refine")
      return fail(ErrorCode::kInvalidArgument, "unknown vbr option '" + std::string(key) +
                                                   "' (known: threshold, endpoints, refine)");
    if (!has_value)
      return fail(ErrorCode::kInvalidArgument, "vbr option " + std::string(key) + " needs a value");
    if (key == "endpoints") {
      if (value != "extreme" && value != "inset" && value != "lsq")
        return fail(ErrorCode::kInvalidArgument,
                    "vbr endpoints '" + std::string(value) + "' is not extreme, inset or lsq");
      o.inset_endpoints = value == "inset";
      o.lsq_endpoints = value == "lsq";
      continue;
    }
    if (key == "refine") {
      if (value != "0" && value != "1")
        return fail(ErrorCode::kInvalidArgument,
                    "vbr refine '" + std::string(value) + "' is not 0 or 1");
      o.refine = value == "1";
      continue;
    }
    double t = 0;
    const auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), t);
    if (ec != std::errc{} || ptr != value.data() + value.size() || !std::isfinite(t) || t < 0 ||
        t > std::sqrt(3.0))
      return fail(ErrorCode::kInvalidArgument,
                  "vbr threshold '" + std::string(value) + "' is not a number in [0, 1.732]");
    o.threshold = t;
  }
  return o;
}

}  // namespace voxdag
