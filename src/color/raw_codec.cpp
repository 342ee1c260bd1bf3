// The uncompressed codec: payload = r g b bytes per color, nothing else.
#include <cstring>

#include <fmt/format.h>

#include "voxdag/codec.hpp"

namespace voxdag {
namespace {

class RawDecoder final : public ColorDecoder {
 public:
  RawDecoder(std::vector<std::uint8_t> bytes, std::uint64_t count)
      : bytes_(std::move(bytes)), count_(count) {}
  std::uint64_t size() const override { return count_; }
  Rgb8 at(std::uint64_t i) const override {
    const std::uint8_t* p = bytes_.data() + 3 * i;
    return {p[0], p[1], p[2]};
  }
  void decode(std::uint64_t first, std::span<Rgb8> out) const override {
    if (!out.empty()) std::memcpy(out.data(), bytes_.data() + 3 * first, 3 * out.size());
  }
  std::size_t memory_bytes() const override { return bytes_.capacity(); }

 private:
  std::vector<std::uint8_t> bytes_;
  std::uint64_t count_;
};

class RawCodec final : public ColorCodec {
 public:
  std::string_view name() const override { return "raw"; }
  std::size_t encode_bound(std::uint64_t count) const override { return 3 * count; }
  Result<std::size_t> encode(std::span<const Rgb8> colors, std::string_view options,
                             std::span<std::uint8_t> out) const override {
    if (!options.empty()) {
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("codec raw takes no options, got '{}'", options));
    }
    if (out.size() < 3 * colors.size()) {
      return fail(ErrorCode::kInvalidArgument, "output buffer smaller than encode_bound()");
    }
    if (!colors.empty()) std::memcpy(out.data(), colors.data(), 3 * colors.size());
    return 3 * colors.size();
  }
  Result<std::unique_ptr<ColorDecoder>> open(std::vector<std::uint8_t> payload,
                                             std::uint64_t count) const override {
    if (count > payload.size() / 3 || payload.size() != 3 * count) {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("raw colors: payload of {} bytes cannot hold {} colors of 3 bytes",
                              payload.size(), count));
    }
    return std::make_unique<RawDecoder>(std::move(payload), count);
  }
};

}  // namespace

const ColorCodec& raw_codec() {
  static const RawCodec codec;
  return codec;
}

}  // namespace voxdag
