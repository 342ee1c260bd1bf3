// The vbr color codec: variable-bit-rate blocks in the layout of Dolonius et al. (i3D 2017).
// See vbr_codec.hpp for the payload and docs/codecs.md for the encoder. The codec object lives
// here; validation in vbr_format.cpp, decoding in vbr_decode.cpp, encoding in vbr_encode.cpp
// (streams: vbr_stream.cpp), option parsing in vbr_options.cpp.
#include "vbr_format.hpp"

namespace voxdag {
namespace {

class VbrCodec final : public ColorCodec {
 public:
  std::string_view name() const override { return "vbr"; }
  CodecCapabilities capabilities() const override {
    return {.random_access = true, .streams = true, .lossless = false, .gpu_decodable = true};
  }

  // Every version's worst case is one block per color. Per color: at most 36 endpoint bits + 4
  // weight bits of record, plus its share of the block's shape (v2: 16 bits + a u32 offset per 8
  // blocks; v3: 13 header bits + a 128-bit header and a u16 start per 8 blocks): under 64 bits.
  // Per macro block: the u64 directory entry, the chunk's 4-byte head, at most 7 bytes of
  // alignment after the group starts, one partial group (16 + 2 bytes) and 7 bytes of rounding
  // of the records: under 48 bytes, so 64 is safe for every version.
  std::size_t encode_bound(std::uint64_t count) const override {
    const std::uint64_t macros = count / kVbrMacroSize + 1;
    return kVbrHeaderBytes + macros * 64 + count * 8 + (count * 4 + 7) / 8 + kVbrWeightPadding;
  }

  Result<std::size_t> encode(std::span<const Rgb8> colors, std::string_view options,
                             std::span<std::uint8_t> out) const override {
    auto parsed = parse_vbr_options(options);
    VOXDAG_RETURN_IF_ERROR(parsed);
    // detail::vbr::encode refuses a buffer smaller than the exact payload (computed before it
    // writes); encode_bound is what callers allocate, not what is checked.
    auto opt = vbr_resolve_psnr(colors, *parsed);  // psnr=: the threshold reaching it
    VOXDAG_RETURN_IF_ERROR(opt);
    return detail::vbr::encode(colors, *opt, out);
  }

  Result<EncodedPayload> encode_stream(std::shared_ptr<const ColorStream> colors,
                                       std::string_view options,
                                       const StreamEncodeSettings& settings) const override {
    auto parsed = parse_vbr_options(options);
    VOXDAG_RETURN_IF_ERROR(parsed);
    if (parsed->psnr == 0) return vbr_encode_stream(*this, std::move(colors), options, settings);
    // psnr=: one threshold for the whole stream, then every block encodes at it.
    auto resolved = vbr_resolve_psnr(*colors, *parsed);
    VOXDAG_RETURN_IF_ERROR(resolved);
    return vbr_encode_stream(*this, std::move(colors), vbr_options_string(*resolved), settings);
  }

  // The viewer's shader (web/colors.js) reads payload version 1 only.
  bool gpu_decodes(std::span<const std::uint8_t> payload) const override {
    return payload.size() >= 8 && bytes::load_le<std::uint32_t>(payload.data() + 4) == kVbrVersion;
  }

  // psnr= searches one threshold on the whole stream (vbr_resolve_psnr), which a process
  // holding one range cannot: such streams are encoded by one process.
  std::uint64_t range_unit(std::string_view options) const override {
    auto parsed = parse_vbr_options(options);
    return parsed && parsed->psnr == 0 ? kVbrMacroSize : 0;
  }
  Result<EncodedPayload> encode_range(std::shared_ptr<const ColorStream> range, std::uint64_t,
                                      std::uint64_t total, std::string_view options,
                                      const StreamEncodeSettings& settings,
                                      const RangeCollective& collective) const override {
    if (range_unit(options) == 0)
      return ColorCodec::encode_range(range, 0, total, options, settings, collective);
    return vbr_encode_range(*this, std::move(range), total, options, settings, collective);
  }

  // threshold=0: every color within distance 0 of its decoded value.
  std::optional<std::string> lossless_options() const override { return "threshold=0"; }

  Result<std::unique_ptr<ColorDecoder>> open(std::span<const std::uint8_t> payload,
                                             std::uint64_t count) const override {
    auto l = detail::vbr::validate(payload, count);
    VOXDAG_RETURN_IF_ERROR(l);
    if (l->version == 1) return detail::vbr::make_decoder(payload, *l);
    if (l->version == 2) return detail::vbr::make_decoder_v2(payload, *l);
    return detail::vbr::make_decoder_v3(payload, *l);
  }
};

}  // namespace

const ColorCodec& vbr_codec() {
  static const VbrCodec codec;
  return codec;
}

}  // namespace voxdag
