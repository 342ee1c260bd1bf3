// Parsing the block codec's options (see parse_block_options in block_codec.hpp).
#include <charconv>
#include <string_view>

#include <fmt/format.h>

#include "block_codec.hpp"
#include "color/codec_options.hpp"

namespace voxdag {
namespace {

Result<double> parse_number(std::string_view key, std::string_view value, double lo, double hi) {
  double x = 0;
  const auto r = std::from_chars(value.data(), value.data() + value.size(), x);
  if (r.ec != std::errc() || r.ptr != value.data() + value.size() || !(x >= lo && x <= hi))
    return fail(
        ErrorCode::kInvalidArgument,
        fmt::format("block option {}={}: expected a number in [{}, {}]", key, value, lo, hi));
  return x;
}

}  // namespace

Result<BlockOptions> parse_block_options(std::string_view options) {
  BlockOptions o;
  bool step_given = false, psnr_given = false, version_given = false;
  for (const auto& [key, value, has_value] : detail::split_codec_options(options)) {
    if (key == "lossless") {  // "lossless", "lossless=1" or "lossless=0"
      if (has_value && value != "0" && value != "1")
        return fail(ErrorCode::kInvalidArgument,
                    fmt::format("block option lossless={}: expected 0 or 1", value));
      o.lossless = !has_value || value == "1";
      continue;
    }
    if (!has_value)
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("block option '{}' needs a value (e.g. psnr=38.5)", key));
    Result<double> x = 0.0;
    if (key == "psnr") {
      x = parse_number(key, value, 10, 99);
      if (x) o.psnr = *x, psnr_given = true;
    } else if (key == "step") {
      x = parse_number(key, value, 0.05, 10000);
      if (x) o.step = *x, step_given = true;
    } else if (key == "block") {
      x = parse_number(key, value, kBlockMinColors, kBlockMaxColors);
      if (x) {
        o.block = static_cast<std::uint32_t>(*x);
        if (o.block != *x || (o.block & (o.block - 1)) != 0)
          return fail(
              ErrorCode::kInvalidArgument,
              fmt::format("block option block={}: expected a power of two in [64, 65536]", value));
      }
    } else if (key == "round") {
      x = parse_number(key, value, 0, 0.5);
      if (x) o.rounding = *x;
    } else if (key == "chroma") {
      x = parse_number(key, value, 0.25, 8);
      if (x) o.chroma = *x;
    } else if (key == "predict") {
      if (value != "0" && value != "1")
        return fail(ErrorCode::kInvalidArgument,
                    fmt::format("block option predict={}: expected 0 or 1", value));
      o.predict = value == "1";
    } else if (key == "version") {
      if (value != "1" && value != "3" && value != "4")
        return fail(ErrorCode::kInvalidArgument,
                    fmt::format("block option version={}: expected 1, 3 or 4", value));
      o.version = static_cast<std::uint32_t>(value[0] - '0');
      version_given = true;
    } else if (key == "keys") {
      if (value != "position" && value != "morton" && value != "auto")
        return fail(ErrorCode::kInvalidArgument,
                    fmt::format("block option keys={}: expected position, morton or auto", value));
      if (value == "auto") {
        o.keys.reset();
      } else {
        o.keys = value == "morton" ? BlockKeys::kMorton : BlockKeys::kPositions;
      }
    } else {
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("unknown block option '{}' (known: psnr, step, lossless, block, "
                              "round, chroma, predict, keys, version)",
                              key));
    }
    VOXDAG_RETURN_IF_ERROR(x);
  }
  if (step_given && psnr_given)
    return fail(ErrorCode::kInvalidArgument, "block options psnr and step exclude each other");
  if (step_given) o.psnr = 0;
  if (o.lossless) {
    if (step_given || psnr_given || o.predict || version_given)
      return fail(ErrorCode::kInvalidArgument,
                  "block option lossless excludes psnr, step, predict=1 and version");
    o.psnr = 0;
    o.step = 1;
  }
  return o;
}

}  // namespace voxdag
