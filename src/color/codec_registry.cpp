// The run-time registry of color codecs, the spec parser and the ColorDecoder defaults.
#include <array>

#include <fmt/format.h>

#include "bc1/bc1_codec.hpp"
#include "block/block_codec.hpp"
#include "image/image_codec.hpp"
#include "palette/palette_codec.hpp"
#include "vbr/vbr_codec.hpp"
#include "voxdag/codec.hpp"

namespace voxdag {
namespace {

// Every codec, in the order `voxdag --help` lists them. A new codec is one line here (its folder
// under src/color/ and its line in src/color/sources.cmake aside).
const std::array<const ColorCodec*, 6>& registry() {
  static const std::array<const ColorCodec*, 6> codecs{&raw_codec(), &vbr_codec(), &bc1_codec(),
                                                       &palette_codec(), &image_codec(), &block_codec()};
  return codecs;
}

}  // namespace

void ColorDecoder::decode(std::uint64_t first, std::span<Rgb8> out) const {
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = at(first + i);
}

CodecSpec parse_codec_spec(std::string_view spec) {
  const auto colon = spec.find(':');
  if (colon == std::string_view::npos) return {std::string(spec), {}};
  return {std::string(spec.substr(0, colon)), std::string(spec.substr(colon + 1))};
}

std::span<const ColorCodec* const> all_codecs() {
  return registry();
}

Result<const ColorCodec*> find_codec(std::string_view name) {
  std::string known;
  for (const ColorCodec* c : registry()) {
    if (c->name() == name) return c;
    known += known.empty() ? "" : ", ";
    known += c->name();
  }
  return fail(ErrorCode::kInvalidArgument,
              fmt::format("unknown color codec '{}' (known: {})", name, known));
}

Result<std::vector<std::uint8_t>> encode_colors(std::span<const Rgb8> colors, std::string_view spec,
                                                const SlotCodes& codes) {
  const CodecSpec s = parse_codec_spec(spec);
  auto codec = find_codec(s.name);
  VOXDAG_RETURN_IF_ERROR(codec);
  std::vector<std::uint8_t> out((*codec)->encode_bound(colors.size()));
  auto n = (*codec)->encode_with_codes(colors, s.options, codes, out);
  VOXDAG_RETURN_IF_ERROR(n);
  out.resize(*n);
  out.shrink_to_fit();
  return out;
}

}  // namespace voxdag
