// parse_vbr_options: the option list of a vbr codec spec (vbr_codec.hpp).
#include <charconv>
#include <cmath>
#include <string>

#include <fmt/format.h>

#include "color/codec_options.hpp"
#include "color/quality_search.hpp"
#include "vbr_codec.hpp"

namespace voxdag {

namespace {

// True and *v when `value` is exactly a finite number in [lo, hi].
bool parse_number(std::string_view value, double lo, double hi, double* v) {
  const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), *v);
  return ec == std::errc{} && end == value.data() + value.size() && std::isfinite(*v) && *v >= lo &&
         *v <= hi;
}

}  // namespace

Result<VbrOptions> parse_vbr_options(std::string_view options) {
  VbrOptions o;
  bool psnr_given = false, threshold_given = false, cap_given = false, error_given = false,
       refine_given = false, version_given = false;
  for (const auto& [key, value, has_value] : detail::split_codec_options(options)) {
    if (key != "threshold" && key != "psnr" && key != "endpoints" && key != "refine" &&
        key != "error" && key != "cap" && key != "luma" && key != "version")
      return fail(ErrorCode::kInvalidArgument,
                  "unknown vbr option '" + std::string(key) +
                      "' (known: threshold, psnr, endpoints, refine, error, cap, luma, version)");
    if (!has_value)
      return fail(ErrorCode::kInvalidArgument, "vbr option " + std::string(key) + " needs a value");
    if (key == "psnr") {
      auto p = detail::parse_psnr_value("vbr", value);
      VOXDAG_RETURN_IF_ERROR(p);
      o.psnr = *p;
      psnr_given = true;
      continue;
    }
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
      refine_given = true;
      continue;
    }
    if (key == "version") {
      if (value != "1" && value != "2" && value != "3")
        return fail(ErrorCode::kInvalidArgument,
                    "vbr version '" + std::string(value) + "' is not 1, 2 or 3");
      o.version = value[0] - '0';
      version_given = true;
      continue;
    }
    if (key == "error") {
      if (value != "max" && value != "rms")
        return fail(ErrorCode::kInvalidArgument,
                    "vbr error '" + std::string(value) + "' is not max or rms");
      o.rms_error = value == "rms";
      error_given = true;
      continue;
    }
    if (key == "cap" || key == "luma") {
      double v = 0;
      const bool number = parse_number(value, 1, 16, &v);
      if (key == "cap") {
        if (!number)
          return fail(ErrorCode::kInvalidArgument,
                      "vbr cap '" + std::string(value) + "' is not a number in [1, 16]");
        o.cap = v;
        cap_given = true;
      } else {
        if (!number || v != std::floor(v))
          return fail(ErrorCode::kInvalidArgument,
                      "vbr luma '" + std::string(value) + "' is not an integer in [1, 16]");
        o.luma = static_cast<int>(v);
      }
      continue;
    }
    double t = 0;
    if (!parse_number(value, 0, std::sqrt(3.0), &t))
      return fail(ErrorCode::kInvalidArgument,
                  "vbr threshold '" + std::string(value) + "' is not a number in [0, 1.732]");
    o.threshold = t;
    threshold_given = true;
  }
  if (psnr_given && threshold_given)
    return fail(ErrorCode::kInvalidArgument, "vbr options threshold and psnr exclude each other");
  // psnr=: error=rms and refine=1 unless given (fewer bits at the same PSNR, docs/codecs.md).
  if (psnr_given && !error_given) o.rms_error = true;
  if (psnr_given && !refine_given) o.refine = true;
  if (psnr_given && !version_given) o.version = 3;
  if (cap_given && !o.rms_error)
    return fail(ErrorCode::kInvalidArgument, "vbr option cap needs error=rms");
  return o;
}

std::string vbr_options_string(const VbrOptions& o) {
  std::string s = fmt::format("threshold={:.17g}", o.threshold);
  if (o.inset_endpoints) s += ",endpoints=inset";
  if (o.lsq_endpoints) s += ",endpoints=lsq";
  if (o.refine) s += ",refine=1";
  if (o.rms_error) s += fmt::format(",error=rms,cap={:.17g}", o.cap);
  if (o.luma != 1) s += fmt::format(",luma={}", o.luma);
  if (o.version != 1) s += fmt::format(",version={}", o.version);
  return s;
}

}  // namespace voxdag
