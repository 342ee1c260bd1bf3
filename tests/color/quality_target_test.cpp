// Quality targets (issue 11 §5): the psnr= knob search shared by the lossy codecs
// (color/quality_search.hpp) against slow references, vbr:psnr= reaching its target with no more
// bits than the provably sufficient threshold, image:FORMAT:psnr= reaching its target with the
// smallest q, bc1 refusing psnr=, and the auto specs: an oracle
// property that the chosen codec meets the request and that no candidate, encoded again here on
// its own, is smaller.
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "color/auto_codec.hpp"
#include "color/quality_search.hpp"
#include "color/vbr/vbr_codec.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/metrics.hpp"

namespace voxdag {
namespace {

// Streams: a smooth gradient with noise, a few-color stream in runs, pure noise.
std::vector<Rgb8> smooth_stream(std::uint32_t seed, std::size_t n) {
  std::mt19937 rng(seed);
  std::vector<Rgb8> v(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / 97.0;
    auto ch = [&](double phase) {
      const double x = 128 + 90 * std::sin(t + phase) + static_cast<int>(rng() % 9) - 4;
      return static_cast<std::uint8_t>(std::clamp(x, 0.0, 255.0));
    };
    v[i] = {ch(0), ch(2), ch(4)};
  }
  return v;
}
std::vector<Rgb8> few_color_stream(std::uint32_t seed, std::size_t n) {
  std::mt19937 rng(seed);
  std::vector<Rgb8> palette(6);
  for (auto& c : palette) c = {std::uint8_t(rng()), std::uint8_t(rng()), std::uint8_t(rng())};
  std::vector<Rgb8> v(n);
  for (std::size_t i = 0; i < n;) {
    const Rgb8 c = palette[rng() % palette.size()];
    for (std::size_t k = 1 + rng() % 40; k > 0 && i < n; --k) v[i++] = c;
  }
  return v;
}
std::vector<Rgb8> noise_stream(std::uint32_t seed, std::size_t n) {
  std::mt19937 rng(seed);
  std::vector<Rgb8> v(n);
  for (auto& c : v) c = {std::uint8_t(rng()), std::uint8_t(rng()), std::uint8_t(rng())};
  return v;
}

// PSNR of `payload` (codec `name`) against `colors`, decoded here.
double decoded_psnr(std::string_view name, std::span<const std::uint8_t> payload,
                    std::span<const Rgb8> colors) {
  auto codec = find_codec(name);
  EXPECT_TRUE(codec);
  auto dec = (*codec)->open(payload, colors.size());
  EXPECT_TRUE(dec) << dec.error().to_string();
  if (!dec) return 0;
  std::vector<Rgb8> out(colors.size());
  (*dec)->decode(0, out);
  return detail::psnr_of_sse(detail::rgb_sse(colors, out), colors.size());
}

// ---- the shared search ---------------------------------------------------------------------

TEST(QualitySearch, SampleFromAStreamEqualsSampleFromItsSpan) {
  const auto colors = smooth_stream(1, 5 * 16384 + 777);
  ColorStreamBuilder b(20, false, 16384);  // blocks of 16384: runs of 12288 straddle them
  std::vector<std::uint64_t> codes(colors.size());
  for (std::size_t i = 0; i < codes.size(); ++i) codes[i] = i;
  ASSERT_TRUE(b.add(codes, colors));
  auto stream = b.finish_stream();
  ASSERT_TRUE(stream);
  for (const detail::SampleShape shape :
       {detail::SampleShape{12288, 3}, {4096, 7}, {1000, 1000}, {16384, 2}}) {
    const auto a = detail::quality_sample(std::span<const Rgb8>(colors), shape);
    auto s = detail::quality_sample(*stream, shape);
    ASSERT_TRUE(s);
    EXPECT_EQ(a, *s) << shape.run << "x" << shape.runs;
    // The slow reference: run k starts at floor(k·R/runs)·run.
    std::vector<Rgb8> ref;
    const std::uint64_t runs_in = (colors.size() + shape.run - 1) / shape.run;
    if (runs_in <= shape.runs) {
      ref = colors;
    } else {
      for (std::uint64_t k = 0; k < shape.runs; ++k)
        for (std::uint64_t i = k * runs_in / shape.runs * shape.run;
             i < std::min<std::uint64_t>(colors.size(), (k * runs_in / shape.runs + 1) * shape.run);
             ++i)
          ref.push_back(colors[i]);
    }
    EXPECT_EQ(a, ref);
  }
}

// A synthetic codec whose error falls linearly with the knob: the bisection's answer is within
// its resolution of the exact crossing, on the right side.
TEST(QualitySearch, BisectionFindsTheCheapestKnobWithinItsResolution) {
  const std::vector<Rgb8> sample(100);
  const double psnr = 40, target_sse = detail::mse_for_psnr(psnr) * 3 * 100;
  for (double crossing : {0.01, 0.1, 0.3, 0.49}) {
    // sse(k) = target · k / crossing: meets exactly for k <= crossing.
    int calls = 0;
    auto sse_at = [&](double k, std::span<const Rgb8>) -> Result<double> {
      ++calls;
      return target_sse * k / crossing;
    };
    const detail::KnobRange range{.cheap = 0.5, .dear = 0.005, .log_scale = true, .iterations = 12};
    auto k = detail::search_knob(sample, psnr, range, sse_at);
    ASSERT_TRUE(k);
    EXPECT_LE(*k, crossing);
    EXPECT_GE(*k, crossing * std::pow(0.5 / 0.005, -1.0 / 1024));  // 11 halvings of log range
    EXPECT_LE(calls, 12);
  }
  // Integer knobs (q): the smallest q meeting, found in at most 9 encodes.
  for (int crossing : {0, 1, 37, 99, 100}) {
    int calls = 0;
    auto sse_at = [&](double q, std::span<const Rgb8>) -> Result<double> {
      ++calls;
      return q >= crossing ? target_sse : 2 * target_sse;
    };
    const detail::KnobRange range{.cheap = 0, .dear = 100, .integer = true, .iterations = 9};
    auto q = detail::search_knob(sample, psnr, range, sse_at);
    ASSERT_TRUE(q);
    EXPECT_EQ(*q, crossing);
    EXPECT_LE(calls, 9);
  }
}

TEST(QualitySearch, WholeStreamCheckMovesTheKnobUntilTheTargetIsMet) {
  std::vector<double> tried;
  auto whole = [&](double k) -> Result<double> {
    tried.push_back(k);
    return k <= 0.5 ? 0.0 : 1e12;
  };
  auto k = detail::meet_on_whole(
      1.0, 40, 10, 3, [](double k) { return k * 0.7; }, whole, "t", "k");
  ASSERT_TRUE(k);
  EXPECT_EQ(*k, 0.7 * 0.7);
  EXPECT_EQ(tried.size(), 3u);
  auto never = detail::meet_on_whole(
      1.0, 40, 10, 2, [](double k) { return k; }, [](double) -> Result<double> { return 1e12; },
      "codec x", "q");
  ASSERT_FALSE(never);
  EXPECT_NE(never.error().message.find("codec x: psnr=40 is out of reach"), std::string::npos)
      << never.error().message;
}

// ---- psnr= per codec -----------------------------------------------------------------------

RC_GTEST_PROP(QualityTarget, VbrPsnrReachesTheTargetWithFewerBitsThanTheSafeThreshold, ()) {
  const auto n = *rc::gen::inRange<std::size_t>(1, 9000);
  const auto seed = *rc::gen::inRange<std::uint32_t>(0, 1000);
  const double psnr = *rc::gen::inRange(300, 500) / 10.0;
  const int kind = *rc::gen::inRange(0, 3);
  const auto colors = kind == 0   ? smooth_stream(seed, n)
                      : kind == 1 ? few_color_stream(seed, n)
                                  : noise_stream(seed, n);
  // The paper's test and the options beyond it (error=rms keeps the same PSNR guarantee).
  const std::string extra = *rc::gen::element<std::string>(
      "", ",refine=1", ",error=rms,refine=1", ",error=rms,cap=3", ",luma=4", ",error=max,refine=0",
      ",error=max,refine=0,version=1", ",version=1");
  auto p = encode_colors(colors, fmt::format("vbr:psnr={}{}", psnr, extra));
  RC_ASSERT(p.has_value());
  RC_ASSERT(decoded_psnr("vbr", *p, colors) >= psnr);
  // The threshold that provably reaches the target, with the options psnr= implies (error=rms,
  // refine=1 and version=3 unless given), costs at least as many bits: the search keeps it when it
  // is smaller (bytes are not monotone in the threshold).
  const double safe = std::sqrt(3.0) * std::pow(10.0, -psnr / 20.0);
  std::string implied = extra;
  if (implied.find("error=") == std::string::npos) implied += ",error=rms";
  if (implied.find("refine=") == std::string::npos) implied += ",refine=1";
  if (implied.find("version=") == std::string::npos) implied += ",version=3";
  auto q = encode_colors(colors, fmt::format("vbr:threshold={:.17g}{}", safe, implied));
  RC_ASSERT(q.has_value());
  RC_ASSERT(decoded_psnr("vbr", *q, colors) >= psnr);  // the bound the search relies on
  RC_ASSERT(p->size() <= q->size());
  // A spilled or block-wise stream gives the same bytes (one threshold for the whole stream).
  ColorStreamBuilder b(20, false, 16384);
  std::vector<std::uint64_t> codes(colors.size());
  for (std::size_t i = 0; i < codes.size(); ++i) codes[i] = i;
  RC_ASSERT(b.add(codes, colors).has_value());
  auto stream = b.finish_stream();
  RC_ASSERT(stream.has_value());
  StreamEncodeSettings es;
  es.spec = fmt::format("vbr:psnr={}{}", psnr, extra);
  auto streamed = encode_color_stream(std::make_shared<const ColorStream>(std::move(*stream)), es);
  RC_ASSERT(streamed.has_value());
  auto bytes = streamed->take_buffer();
  RC_ASSERT(bytes.has_value());
  RC_ASSERT(*bytes == *p);
}

TEST(QualityTarget, VbrPsnrOptionErrors) {
  EXPECT_TRUE(parse_vbr_options("psnr=38.5"));
  EXPECT_EQ(parse_vbr_options("psnr=38.5,refine=1")->psnr, 38.5);
  // psnr= implies error=rms and refine=1 unless given; the paper's encoder stays reachable.
  EXPECT_TRUE(parse_vbr_options("psnr=38.5")->rms_error);
  EXPECT_TRUE(parse_vbr_options("psnr=38.5")->refine);
  EXPECT_FALSE(parse_vbr_options("psnr=38.5,error=max,refine=0")->rms_error);
  EXPECT_FALSE(parse_vbr_options("psnr=38.5,error=max,refine=0")->refine);
  EXPECT_FALSE(parse_vbr_options("threshold=0.05")->rms_error);
  EXPECT_EQ(parse_vbr_options("psnr=38.5")->version, 3);
  EXPECT_EQ(parse_vbr_options("psnr=38.5,version=1")->version, 1);
  EXPECT_EQ(parse_vbr_options("threshold=0.05")->version, 1);
  for (const char* bad : {"psnr=5", "psnr=abc", "psnr", "psnr=40,threshold=0.1"}) {
    auto r = parse_vbr_options(bad);
    EXPECT_FALSE(r) << bad;
    if (!r) EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
  }
  EXPECT_EQ(
      parse_vbr_options(vbr_options_string(VbrOptions{.threshold = 0.1234567890123}))->threshold,
      0.1234567890123);
}

TEST(QualityTarget, ImageFormatsReachThePsnrTheyAreAskedFor) {
  const auto colors = smooth_stream(7, 6000);
  for (const char* format : {"avif", "jxl", "jpeg", "webp"}) {
    SCOPED_TRACE(format);
    const double target = std::string_view(format) == "webp" ? 22 : 36;  // webp: 4:2:0
    auto p = encode_colors(colors, fmt::format("image:{}:psnr={}", format, target));
    ASSERT_TRUE(p) << p.error().to_string();
    EXPECT_GE(decoded_psnr("image", *p, colors), target);
    const int q = (*p)[8];  // the quality chosen, recorded in the header
    EXPECT_LT(q, 100);
    // The sample is the whole stream here, so the bisection ended on adjacent q: one less misses.
    if (q > 0) {
      auto cheaper = encode_colors(colors, fmt::format("image:{}:q={}", format, q - 1));
      ASSERT_TRUE(cheaper);
      EXPECT_LT(decoded_psnr("image", *cheaper, colors), target);
    }
  }
  auto unreachable = encode_colors(noise_stream(1, 5000), "image:webp:psnr=60");
  ASSERT_FALSE(unreachable);
  EXPECT_NE(unreachable.error().message.find("out of reach"), std::string::npos);
  for (const char* bad : {"image:png:psnr=40", "image:avif:psnr=40:q=50", "image:avif:psnr=9"}) {
    auto r = encode_colors(colors, bad);
    EXPECT_FALSE(r) << bad;
  }
}

TEST(QualityTarget, Bc1RefusesPsnrAndSaysWhy) {
  auto r = encode_colors(smooth_stream(1, 100), "bc1:psnr=38.5");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(r.error().message.find("fixed-rate"), std::string::npos) << r.error().message;
  EXPECT_FALSE((*find_codec("bc1"))->psnr_options(38.5));  // so auto measures it as it is
}

// ---- auto ----------------------------------------------------------------------------------

std::shared_ptr<const ColorStream> stream_of(const std::vector<Rgb8>& colors) {
  return std::make_shared<const ColorStream>(colors);
}

std::vector<std::uint8_t> bytes_of(const EncodedPayload& p) {
  std::vector<std::uint8_t> out;
  EXPECT_TRUE(p.read([&](std::span<const std::uint8_t> b) -> Result<void> {
    out.insert(out.end(), b.begin(), b.end());
    return {};
  }));
  return out;
}

// The oracle: the chosen codec meets the request on the payload decoded here, and every
// candidate encoded here on its own (encode_colors) that meets it is no smaller.
void check_auto(const std::vector<Rgb8>& colors, const std::string& spec,
                std::optional<double> psnr) {
  auto m = detail::encode_measured(stream_of(colors), spec, {});
  RC_ASSERT(m.has_value());
  RC_ASSERT(m->auto_record.has_value());
  RC_ASSERT(m->auto_record->chosen == m->spec);
  const auto payload = bytes_of(m->payload);
  const std::string chosen = parse_codec_spec(m->spec).name;
  const double got = decoded_psnr(chosen, payload, colors);
  if (psnr) {
    RC_ASSERT(got >= *psnr);
  } else {
    RC_ASSERT(std::isinf(got));
  }
  const auto& candidates = m->auto_record->candidates;
  RC_ASSERT(candidates.size() == detail::auto_candidates({psnr}).size());
  for (const MetaAutoCandidate& c : candidates) {
    auto alone = encode_colors(colors, c.spec);
    if (c.error) {
      RC_ASSERT(!alone.has_value());  // refused alone too
      continue;
    }
    RC_ASSERT(alone.has_value());
    RC_ASSERT(alone->size() == c.bytes);  // measured what the codec gives
    const double p = decoded_psnr(parse_codec_spec(c.spec).name, *alone, colors);
    const bool meets = std::isinf(p) || (psnr && p >= *psnr);
    RC_ASSERT(meets == c.meets);
    if (meets) RC_ASSERT(alone->size() >= payload.size());
  }
}

RC_GTEST_PROP(AutoCodec, PicksTheSmallestCandidateThatMeetsThePsnr, ()) {
  const auto n = *rc::gen::inRange<std::size_t>(1, 6000);
  const auto seed = *rc::gen::inRange<std::uint32_t>(0, 1000);
  const int kind = *rc::gen::inRange(0, 3);
  const double psnr = *rc::gen::inRange(300, 450) / 10.0;
  const auto colors = kind == 0   ? smooth_stream(seed, n)
                      : kind == 1 ? few_color_stream(seed, n)
                                  : noise_stream(seed, n);
  check_auto(colors, fmt::format("auto:psnr={}", psnr), psnr);
}

RC_GTEST_PROP(AutoCodec, PicksTheSmallestLosslessCandidate, ()) {
  const auto n = *rc::gen::inRange<std::size_t>(1, 6000);
  const auto seed = *rc::gen::inRange<std::uint32_t>(0, 1000);
  const bool few = *rc::gen::arbitrary<bool>();
  const auto colors = few ? few_color_stream(seed, n) : smooth_stream(seed, n);
  check_auto(colors, "auto:lossless", std::nullopt);
}

TEST(AutoCodec, CandidatesAndSpecs) {
  const auto lossless = detail::auto_candidates({});
  EXPECT_EQ(lossless,
            (std::vector<std::string>{"raw", "vbr:threshold=0", "palette", "block:lossless"}));
  const auto lossy = detail::auto_candidates({38.5});
  EXPECT_EQ(lossy, (std::vector<std::string>{"raw", "vbr:psnr=38.5", "vbr:threshold=0", "bc1",
                                             "palette", "block:psnr=38.5", "block:lossless"}));
  for (const char* bad : {"auto:psnr=1", "auto:psnr", "auto:q=3", "auto:lossless,psnr=40"}) {
    auto r = detail::parse_auto_spec(bad);
    EXPECT_FALSE(r) << bad;
  }
  EXPECT_FALSE(detail::parse_auto_spec("vbr")->has_value());
  EXPECT_TRUE(detail::parse_auto_spec("auto")->has_value());
  // Noise: only the lossless candidates (raw) and vbr/block at their search reach 38.5 dB.
  auto m = detail::encode_measured(stream_of(noise_stream(3, 100)), "auto:psnr=38.5", {});
  ASSERT_TRUE(m);  // raw always meets
  EXPECT_EQ(m->spec, "raw");
  EXPECT_EQ(m->auto_record->chosen, "raw");
  EXPECT_EQ(m->auto_record->request, "psnr=38.5");
  EXPECT_FALSE(detail::encode_measured(stream_of(noise_stream(3, 100)), "raw", {})->auto_record);
}

}  // namespace
}  // namespace voxdag
