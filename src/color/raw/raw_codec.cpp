// The uncompressed codec "raw" (layout: docs/codecs.md). Its payload is the color stream itself,
// so encode_stream borrows the stream and the decoder reads the borrowed payload in place.
#include <cstring>

#include <fmt/format.h>

#include "voxdag/color_stream.hpp"

namespace voxdag {
namespace {

class RawDecoder final : public ColorDecoder {
 public:
  RawDecoder(std::span<const std::uint8_t> bytes, std::uint64_t count)
      : bytes_(bytes), count_(count) {}
  std::uint64_t size() const override { return count_; }
  Rgb8 at(std::uint64_t i) const override {
    const std::uint8_t* p = bytes_.data() + 3 * i;
    return {p[0], p[1], p[2]};
  }
  void decode(std::uint64_t first, std::span<Rgb8> out) const override {
    if (!out.empty()) std::memcpy(out.data(), bytes_.data() + 3 * first, 3 * out.size());
  }
  std::size_t memory_bytes() const override { return bytes_.size(); }

 private:
  std::span<const std::uint8_t> bytes_;
  std::uint64_t count_;
};

Result<void> check_no_options(std::string_view options) {
  if (options.empty()) return {};
  return fail(ErrorCode::kInvalidArgument,
              fmt::format("codec raw takes no options, got '{}'", options));
}

class RawCodec final : public ColorCodec {
 public:
  std::string_view name() const override { return "raw"; }
  CodecCapabilities capabilities() const override {
    return {.random_access = true, .streams = true, .lossless = true, .gpu_decodable = true};
  }
  std::size_t encode_bound(std::uint64_t count) const override { return 3 * count; }
  Result<std::size_t> encode(std::span<const Rgb8> colors, std::string_view options,
                             std::span<std::uint8_t> out) const override {
    VOXDAG_RETURN_IF_ERROR(check_no_options(options));
    if (out.size() < 3 * colors.size()) {
      return fail(ErrorCode::kInvalidArgument, "output buffer smaller than encode_bound()");
    }
    if (!colors.empty()) std::memcpy(out.data(), colors.data(), 3 * colors.size());
    return 3 * colors.size();
  }
  // The payload is the stream: no copy, in memory or spilled; compare sees each block twice.
  Result<EncodedPayload> encode_stream(std::shared_ptr<const ColorStream> colors,
                                       std::string_view options,
                                       const StreamEncodeSettings& settings) const override {
    VOXDAG_RETURN_IF_ERROR(check_no_options(options));
    if (settings.compare) {
      auto r = colors->for_each_block(
          [&](std::uint64_t, std::span<const Rgb8> c) { return settings.compare(c, c); });
      VOXDAG_RETURN_IF_ERROR(r);
    }
    EncodedPayload out;
    out.append(std::move(colors));
    return out;
  }
  Result<std::unique_ptr<ColorDecoder>> open(std::span<const std::uint8_t> payload,
                                             std::uint64_t count) const override {
    if (count > payload.size() / 3 || payload.size() != 3 * count) {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("raw colors: payload of {} bytes cannot hold {} colors of 3 bytes",
                              payload.size(), count));
    }
    return std::make_unique<RawDecoder>(payload, count);
  }
};

}  // namespace

const ColorCodec& raw_codec() {
  static const RawCodec codec;
  return codec;
}

}  // namespace voxdag
