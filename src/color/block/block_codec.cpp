// The "block" color codec: its ColorCodec entry points over the encoder and decoder (see
// block_codec.hpp and docs/codecs.md).
#include "block_codec.hpp"

#include <cstring>

#include "block_encoder.hpp"
#include "block_payload.hpp"
#include "core/bytes.hpp"  // bytes::copy_bytes

namespace voxdag {
namespace {

using block::kIndexEntryBytes;

class BlockCodec final : public ColorCodec {
 public:
  std::string_view name() const override { return "block"; }
  CodecCapabilities capabilities() const override {
    CodecCapabilities c;
    c.random_access = false;  // at() decodes a whole block (cached per thread)
    c.streams = true;         // encode_stream: sample pass, quantization passes, coding pass
    c.lossless = false;
    c.gpu_decodable = false;
    c.uses_geometry = true;
    return c;
  }
  // block:lossless (payload version 2); auto:lossless measures it (color/auto_codec.hpp).
  std::optional<std::string> lossless_options() const override { return "lossless"; }
  std::size_t encode_bound(std::uint64_t count) const override {
    // Header, the longest table (version 4's), index at the smallest block size, and per color
    // at most a merge flag and 3 x (zero, sign, two flags, a 22-bit Exp-Golomb code of 45 bits)
    // = 148 bits <= 19 bytes; 64 per block for the DC and the coder's flush.
    static_assert(block::kAllContexts >= block::kLosslessContexts);
    const std::uint64_t blocks = count / kBlockMinColors + 1;
    return kBlockHeaderBytes + block::kAllContexts + blocks * (kIndexEntryBytes + 64) + count * 19;
  }
  Result<std::size_t> encode(std::span<const Rgb8> colors, std::string_view options,
                             std::span<std::uint8_t> out) const override {
    return encode_with_codes(colors, options, {}, out);
  }
  Result<std::size_t> encode_with_codes(std::span<const Rgb8> colors, std::string_view options,
                                        const SlotCodes& codes,
                                        std::span<std::uint8_t> out) const override {
    auto opt = parse_block_options(options);
    VOXDAG_RETURN_IF_ERROR(opt);
    auto payload = encode_block_payload(colors, codes, *opt);
    VOXDAG_RETURN_IF_ERROR(payload);
    if (payload->size() > out.size())
      return fail(ErrorCode::kInvalidArgument, "block output buffer smaller than encode_bound");
    bytes::copy_bytes(out.data(), std::span<const std::uint8_t>(*payload));
    return payload->size();
  }
  Result<EncodedPayload> encode_stream(std::shared_ptr<const ColorStream> colors,
                                       std::string_view options,
                                       const StreamEncodeSettings& settings) const override {
    auto opt = parse_block_options(options);
    VOXDAG_RETURN_IF_ERROR(opt);
    return block::encode_block_range(*colors, 0, colors->size(), *opt, settings, RangeCollective{});
  }
  // Ranges of whole blocks encode apart once the root's sample has fixed the step and table.
  std::uint64_t range_unit(std::string_view options) const override {
    auto opt = parse_block_options(options);
    return opt ? opt->block : 0;
  }
  Result<EncodedPayload> encode_range(std::shared_ptr<const ColorStream> range, std::uint64_t first,
                                      std::uint64_t total, std::string_view options,
                                      const StreamEncodeSettings& settings,
                                      const RangeCollective& collective) const override {
    auto opt = parse_block_options(options);
    VOXDAG_RETURN_IF_ERROR(opt);
    return block::encode_block_range(*range, first, total, *opt, settings, collective);
  }
  Result<std::unique_ptr<ColorDecoder>> open(std::span<const std::uint8_t> payload,
                                             std::uint64_t count) const override {
    return open_block_payload(payload, count);
  }
  Result<std::unique_ptr<ColorDecoder>> open_with_codes(std::span<const std::uint8_t> payload,
                                                        std::uint64_t count,
                                                        SlotCodes codes) const override {
    return open_block_payload(payload, count, std::move(codes));
  }
};

}  // namespace

const ColorCodec& block_codec() {
  static const BlockCodec codec;
  return codec;
}

}  // namespace voxdag
