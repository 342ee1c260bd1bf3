// The run-time registry of color codecs, the spec parser and the ColorDecoder defaults.
#include <array>
#include <atomic>
#include <mutex>

#include <fmt/format.h>

#include "bc1/bc1_codec.hpp"
#include "block/block_codec.hpp"
#include "palette/palette_codec.hpp"
#include "vbr/vbr_codec.hpp"
#include "voxdag/color_stream.hpp"

namespace voxdag {
namespace {

// The codecs of voxdag::core, in the order `voxdag --help` lists them. A new codec with no
// external library is one line here (its folder under src/color/ and its line in
// src/color/sources.cmake aside); one that needs a library is its own component with a
// register_<name>_codec() call (as src/color/image/).
constexpr std::string_view kListOrder[] = {"raw", "vbr", "bc1", "palette", "image", "block"};

std::size_t list_rank(std::string_view name) {
  for (std::size_t i = 0; i < std::size(kListOrder); ++i)
    if (kListOrder[i] == name) return i;
  return std::size(kListOrder);
}

struct Registry {
  Registry() {
    for (const ColorCodec* c :
         {&raw_codec(), &vbr_codec(), &bc1_codec(), &palette_codec(), &block_codec()})
      codecs[count++] = c;
  }
  static constexpr std::size_t kCapacity = 32;
  std::mutex mutex;                                   // serializes register_codec
  std::array<const ColorCodec*, kCapacity> codecs{};  // [0, count) in list order
  std::atomic<std::size_t> count{0};
};

Registry& registry() {
  static Registry r;
  return r;
}

std::span<const ColorCodec* const> registered() {
  Registry& r = registry();
  return {r.codecs.data(), r.count.load(std::memory_order_acquire)};
}

}  // namespace

Result<void> register_codec(const ColorCodec& codec) {
  Registry& r = registry();
  std::lock_guard lock(r.mutex);
  const std::size_t n = r.count.load(std::memory_order_relaxed);
  for (std::size_t i = 0; i < n; ++i) {
    if (r.codecs[i] == &codec) return {};
    if (r.codecs[i]->name() == codec.name())
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("another color codec is registered as '{}'", codec.name()));
  }
  if (n == Registry::kCapacity)
    return fail(ErrorCode::kInvalidArgument, "the color codec registry is full");
  // Insert in list order; readers see the new entry once count is published.
  std::size_t at = n;
  while (at > 0 && list_rank(r.codecs[at - 1]->name()) > list_rank(codec.name())) {
    r.codecs[at] = r.codecs[at - 1];
    --at;
  }
  r.codecs[at] = &codec;
  r.count.store(n + 1, std::memory_order_release);
  return {};
}

void ColorDecoder::decode(std::uint64_t first, std::span<Rgb8> out) const {
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = at(first + i);
}

void ColorDecoder::at_many(std::span<const std::uint64_t> slots, std::span<Rgb8> out) const {
  for (std::size_t k = 0; k < slots.size(); ++k) out[k] = at(slots[k]);
}

std::optional<std::string> ColorCodec::lossless_options() const {
  if (capabilities().lossless) return std::string();
  return std::nullopt;
}

std::optional<std::string> ColorCodec::psnr_options(double psnr) const {
  if (capabilities().lossless) return std::nullopt;
  return fmt::format("psnr={}", psnr);
}

CodecSpec parse_codec_spec(std::string_view spec) {
  const auto colon = spec.find(':');
  if (colon == std::string_view::npos) return {std::string(spec), {}};
  return {std::string(spec.substr(0, colon)), std::string(spec.substr(colon + 1))};
}

std::span<const ColorCodec* const> all_codecs() {
  return registered();
}

Result<const ColorCodec*> find_codec(std::string_view name) {
  std::string known;
  for (const ColorCodec* c : registered()) {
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
