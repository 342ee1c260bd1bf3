// libFuzzer target for one color codec (VOXDAG_FUZZ_CODEC names it; one executable per codec).
// Input byte 0 picks the mode:
//   even: decoder — bytes 1..4 are the color count, the rest the payload. An accepted payload
//         must decode the same through at() (random access), at_many() (batched, slots in
//         reverse order with repeats) and decode() (sequential), over the whole stream and over a
//         sub-range.
//   odd:  encoder round trip — byte 1 picks the options, the rest are r g b colors. Encoding
//         must fit encode_bound(), the payload must open, and decode within the codec's promise
//         (lossless codecs, vbr:threshold=0, lossless image and block:lossless exact; vbr
//         within its threshold).
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz_util.hpp"
#include "voxdag/color_stream.hpp"

namespace voxdag::fuzz {
namespace {

const ColorCodec& codec() {
  static const ColorCodec* c = *find_codec(VOXDAG_FUZZ_CODEC);
  return *c;
}

// Decodes everything the three ways and compares; a sub-range [first, first + n) too.
void check_decoder(const ColorDecoder& d, std::uint64_t first, std::uint64_t n) {
  const std::uint64_t count = d.size();
  std::vector<Rgb8> seq(count);
  d.decode(0, seq);
  for (std::uint64_t i = 0; i < count; ++i) VOXDAG_FUZZ_CHECK(d.at(i) == seq[i]);
  if (count == 0) return;
  // Every slot from the last to the first, then slot 0 again and the last again.
  std::vector<std::uint64_t> slots;
  slots.reserve(count + 2);
  for (std::uint64_t i = count; i-- > 0;) slots.push_back(i);
  slots.push_back(0);
  slots.push_back(count - 1);
  std::vector<Rgb8> many(slots.size());
  d.at_many(slots, many);
  for (std::size_t k = 0; k < slots.size(); ++k) VOXDAG_FUZZ_CHECK(many[k] == seq[slots[k]]);
  first %= count;
  n %= count - first + 1;
  std::vector<Rgb8> part(n);
  d.decode(first, part);
  for (std::uint64_t i = 0; i < n; ++i) VOXDAG_FUZZ_CHECK(part[i] == seq[first + i]);
}

void decode_mode(Bytes& in) {
  const std::uint32_t count = in.u32();
  const std::uint32_t first = in.u32(), n = in.u32();
  const auto rest = in.rest();
  // A copy of exactly the payload's size, so that ASan sees any read past its end.
  const std::vector<std::uint8_t> payload(rest.begin(), rest.end());
  auto d = codec().open(std::span<const std::uint8_t>(payload), count);
  if (!d) {
    VOXDAG_FUZZ_CHECK(d.error().code != ErrorCode::kOk && !d.error().message.empty());
    return;
  }
  VOXDAG_FUZZ_CHECK((*d)->size() == count);
  if (count <= (1u << 20)) check_decoder(**d, first, n);
}

void encode_mode(Bytes& in) {
  const std::uint8_t pick = in.u8();
  std::string options;
  double threshold = -1;  // < 0: no error promise checked
  const std::string name(codec().name());
  if (codec().capabilities().lossless) {  // raw, palette
    threshold = 0;
  } else if (name == "vbr") {
    static const double kThresholds[] = {0, 0.01, 0.05, 0.2, 1.0};
    threshold = kThresholds[pick % 5];
    options = "threshold=" + std::to_string(threshold);
    if (pick & 8) options += ",endpoints=inset";
    // Payload versions 2 and 3 (threshold: the same promise).
    if (pick & 16) options += (pick & 32) ? ",version=3" : ",version=2";
  } else if (name == "image") {
    // Fast efforts keep executions short; png, webp and jxl without q are lossless.
    static const char* const kOptions[] = {"png",       "webp:effort=0",       "jxl:effort=1",
                                           "webp:q=50", "avif:q=60,effort=10", "jpeg:q=80"};
    options = kOptions[pick % 6];
    if (pick % 6 < 3) threshold = 0;
  } else if (name == "block") {
    static const char* const kOptions[] = {"psnr=38.5",         "step=0.05,block=64",
                                           "step=20,predict=1", "psnr=30,block=256,round=0.2",
                                           "lossless",          "lossless,block=64"};
    options = kOptions[pick % 6];
    if (pick % 6 >= 4) threshold = 0;
    // Payload versions 1 and 3 beside the default 4 (lossy: the same promise).
    if (pick % 6 < 4 && (pick & 16)) options += (pick & 32) ? ",version=3" : ",version=1";
  }
  const auto rest = in.rest();
  std::vector<Rgb8> colors(rest.size() / 3);
  for (std::size_t i = 0; i < colors.size(); ++i) {
    colors[i] = {rest[3 * i], rest[3 * i + 1], rest[3 * i + 2]};
  }
  std::vector<std::uint8_t> out(codec().encode_bound(colors.size()));
  auto written = codec().encode(colors, options, out);
  VOXDAG_FUZZ_CHECK(written.has_value());
  VOXDAG_FUZZ_CHECK(*written <= out.size());
  out.resize(*written);
  auto d = codec().open(std::span<const std::uint8_t>(out), colors.size());  // out outlives d
  VOXDAG_FUZZ_CHECK(d.has_value());
  VOXDAG_FUZZ_CHECK((*d)->size() == colors.size());
  check_decoder(**d, pick, colors.size() / 2);
  if (threshold < 0) return;
  // The encoders' promise: squared 8-bit RGB distance at most floor((threshold * 255)^2).
  const auto limit = static_cast<std::int64_t>(std::floor(threshold * 255 * threshold * 255));
  for (std::size_t i = 0; i < colors.size(); ++i) {
    const Rgb8 a = colors[i], b = (*d)->at(i);
    const std::int64_t dr = a.r - b.r, dg = a.g - b.g, db = a.b - b.b;
    VOXDAG_FUZZ_CHECK(dr * dr + dg * dg + db * db <= limit);
  }
}

}  // namespace
}  // namespace voxdag::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  voxdag::fuzz::Bytes in(data, size);
  if (in.u8() & 1) {
    voxdag::fuzz::encode_mode(in);
  } else {
    voxdag::fuzz::decode_mode(in);
  }
  return 0;
}
