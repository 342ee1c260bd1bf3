// Tests of the vbr codec against a scalar reference decoder written from the layout description.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "color/owned_decoder.hpp"
#include "color/vbr/vbr_codec.hpp"
#include "color/vbr_streams.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/metrics.hpp"

namespace voxdag {
namespace {

using test::clamp_rgb;
using test::euclid01;
using test::random_stream;
using test::structured_stream;

// ---- reference decoder: one bit reader, one field at a time, linear block search ---------------

struct RefVbr {
  const std::vector<std::uint8_t>& p;

  std::uint64_t bits(std::uint64_t pos, int n) const { return test::read_bits_lsb(p, pos, n); }
  std::uint64_t count() const { return bits(8 * 8, 64); }
  std::uint64_t blocks() const { return bits(16 * 8, 64); }

  // Every color, block by block: for each block its start, width, offset and color fields.
  // `ranges`, when given, receives each block's [first, end) color indices.
  std::vector<Rgb8> decode_all(
      std::vector<std::pair<std::uint64_t, std::uint64_t>>* ranges = nullptr) const {
    const std::uint64_t n = count(), nb = blocks();
    const std::uint64_t macros = (n + 16383) / 16384;
    const std::uint64_t macro_base = 40 * 8;
    const std::uint64_t header_base = macro_base + macros * 128;
    const std::uint64_t color_base = header_base + nb * 32;
    const std::uint64_t weight_base = color_base + nb * 32;
    auto expand = [](std::uint64_t v, std::uint64_t max) {
      return static_cast<std::uint8_t>((v * 255 + max / 2) / max);
    };
    std::vector<Rgb8> out;
    for (std::uint64_t m = 0; m < macros; ++m) {
      const std::uint64_t first = bits(macro_base + m * 128, 64);
      const std::uint64_t bit0 = bits(macro_base + m * 128 + 64, 64);
      const std::uint64_t last = m + 1 < macros ? bits(macro_base + (m + 1) * 128, 64) : nb;
      const std::uint64_t msize = std::min<std::uint64_t>(16384, n - m * 16384);
      for (std::uint64_t b = first; b < last; ++b) {
        const std::uint64_t hb = header_base + b * 32, cb = color_base + b * 32;
        const std::uint64_t start = bits(hb, 14);
        const std::uint64_t end = b + 1 < last ? bits(hb + 32, 14) : msize;
        const int bpw = int(bits(hb + 14, 2)) + 1;
        const std::uint64_t off = bits(hb + 16, 16);
        if (ranges) ranges->emplace_back(m * 16384 + start, m * 16384 + end);
        for (std::uint64_t local = start; local < end; ++local) {
          if (off == 0xFFFF) {
            out.push_back({expand(bits(cb, 10), 1023), expand(bits(cb + 10, 12), 4095),
                           expand(bits(cb + 22, 10), 1023)});
            continue;
          }
          const std::uint64_t a[3] = {expand(bits(cb + 11, 5), 31), expand(bits(cb + 5, 6), 63),
                                      expand(bits(cb, 5), 31)};
          const std::uint64_t e[3] = {expand(bits(cb + 27, 5), 31), expand(bits(cb + 21, 6), 63),
                                      expand(bits(cb + 16, 5), 31)};
          const std::uint64_t w = bits(weight_base + bit0 + off + (local - start) * bpw, bpw);
          const std::uint64_t mx = (1u << bpw) - 1;
          std::uint8_t c[3];
          for (int k = 0; k < 3; ++k)
            c[k] = static_cast<std::uint8_t>((a[k] * (mx - w) + e[k] * w + mx / 2) / mx);
          out.push_back({c[0], c[1], c[2]});
        }
      }
    }
    return out;
  }
};

std::vector<std::uint8_t> encode(const std::vector<Rgb8>& colors, std::string_view options) {
  std::vector<std::uint8_t> out(vbr_codec().encode_bound(colors.size()));
  auto n = vbr_codec().encode(colors, options, out);
  EXPECT_TRUE(n) << n.error().to_string();
  out.resize(n ? *n : 0);
  return out;
}

test::OwnedDecoder open_ok(std::vector<std::uint8_t> payload, std::uint64_t count) {
  return test::open_owned(vbr_codec(), std::move(payload), count);
}

const double kThresholds[] = {0.0, 0.01, 0.03, 0.05, 0.12, 0.3};

// Checks reference == random access == sequential on every index, and the error bound.
void check_stream(const std::vector<Rgb8>& colors, double thr, std::uint32_t seed,
                  const std::string& endpoints = "extreme", bool refine = false) {
  const std::string opt =
      "threshold=" + std::to_string(thr) + ",endpoints=" + endpoints + (refine ? ",refine=1" : "");
  std::vector<std::uint8_t> payload = encode(colors, opt);
  RC_ASSERT(payload.size() <= vbr_codec().encode_bound(colors.size()));
  const std::vector<std::uint8_t> copy = payload;
  auto dec = open_ok(std::move(payload), colors.size());
  RC_ASSERT(dec != nullptr);
  RC_ASSERT(dec->size() == colors.size());
  const std::vector<Rgb8> ref = RefVbr{copy}.decode_all();
  RC_ASSERT(ref.size() == colors.size());
  std::vector<Rgb8> seq(colors.size());
  dec->decode(0, seq);
  for (std::size_t i = 0; i < colors.size(); ++i) {
    const Rgb8 r = ref[i];
    RC_ASSERT(dec->at(i) == r);
    RC_ASSERT(seq[i] == r);
    RC_ASSERT(euclid01(r, colors[i]) <= thr + 1e-9);
  }
  // Sequential decoding from arbitrary starts, across block and macro boundaries.
  std::mt19937 rng(seed);
  for (int k = 0; k < 20 && !colors.empty(); ++k) {
    const std::size_t first = rng() % colors.size();
    const std::size_t len = rng() % (colors.size() - first + 1);
    std::vector<Rgb8> part(len);
    dec->decode(first, part);
    for (std::size_t j = 0; j < len; ++j) RC_ASSERT(part[j] == seq[first + j]);
  }
}

RC_GTEST_PROP(Vbr, StructuredStreamsMatchReferenceWithinThreshold, ()) {
  const auto seed = *rc::gen::arbitrary<std::uint32_t>();
  // Mostly short streams; one in five spans two or three macro blocks.
  const auto n = *rc::gen::inRange(0, 5) == 0 ? *rc::gen::inRange<std::size_t>(16385, 40000)
                                              : *rc::gen::inRange<std::size_t>(0, 3000);
  const double thr =
      *rc::gen::elementOf(std::vector<double>(std::begin(kThresholds), std::end(kThresholds)));
  check_stream(structured_stream(seed, n), thr, seed,
               *rc::gen::element<std::string>("extreme", "inset", "lsq"),
               *rc::gen::arbitrary<bool>());
}

// refine=1 keeps the blocks (same payload size, same block headers) and the bound, and never
// raises the squared error.
RC_GTEST_PROP(Vbr, RefineKeepsSizeAndBoundAndLowersError, ()) {
  const auto seed = *rc::gen::arbitrary<std::uint32_t>();
  const auto n = *rc::gen::inRange<std::size_t>(1, 20000);
  const double thr =
      *rc::gen::elementOf(std::vector<double>(std::begin(kThresholds), std::end(kThresholds)));
  const auto colors = structured_stream(seed, n);
  const std::string opt = "threshold=" + std::to_string(thr);
  const auto plain = encode(colors, opt), refined = encode(colors, opt + ",refine=1");
  RC_ASSERT(plain.size() == refined.size());
  const auto a = RefVbr{plain}.decode_all(), b = RefVbr{refined}.decode_all();
  RC_ASSERT(a.size() == n && b.size() == n);
  double ea = 0, eb = 0;
  for (std::size_t i = 0; i < n; ++i) {
    RC_ASSERT(euclid01(b[i], colors[i]) <= thr + 1e-9);
    ea += euclid01(a[i], colors[i]) * euclid01(a[i], colors[i]);
    eb += euclid01(b[i], colors[i]) * euclid01(b[i], colors[i]);
  }
  RC_ASSERT(eb <= ea + 1e-9);
}

RC_GTEST_PROP(Vbr, RandomStreamsMatchReferenceWithinThreshold, ()) {
  const auto seed = *rc::gen::arbitrary<std::uint32_t>();
  const auto n = *rc::gen::inRange(0, 10) == 0 ? *rc::gen::inRange<std::size_t>(16000, 20000)
                                               : *rc::gen::inRange<std::size_t>(0, 2000);
  const double thr =
      *rc::gen::elementOf(std::vector<double>(std::begin(kThresholds), std::end(kThresholds)));
  check_stream(random_stream(seed, n), thr, seed);
}

// The error the encoder bounds, from its description (docs/codecs.md): sqrt(|Δrgb|² +
// 3·(luma − 1)·ΔY²) with ΔY = (Δr + 2Δg + Δb)/4, channels on a 0–1 scale.
double luma_error01(Rgb8 a, Rgb8 b, int luma) {
  const double dr = a.r - b.r, dg = a.g - b.g, db = a.b - b.b, dy = (dr + 2 * dg + db) / 4;
  return std::sqrt(dr * dr + dg * dg + db * db + 3.0 * (luma - 1) * dy * dy) / 255.0;
}

// error=rms: every block's RMS error within the threshold and every color within cap times it,
// so the whole stream's RMS RGB error is within the threshold; luma=W measures the error with
// the luma penalty, which the RGB distance never exceeds. Random access == sequential ==
// reference decode.
RC_GTEST_PROP(Vbr, RmsErrorAndLumaKeepTheirBounds, ()) {
  const auto seed = *rc::gen::arbitrary<std::uint32_t>();
  const auto n = *rc::gen::inRange(0, 5) == 0 ? *rc::gen::inRange<std::size_t>(16385, 40000)
                                              : *rc::gen::inRange<std::size_t>(1, 3000);
  const double thr = *rc::gen::element(0.0, 0.01, 0.03, 0.05, 0.12);
  const bool rms = *rc::gen::arbitrary<bool>();
  const double cap = *rc::gen::element(1.0, 2.0, 3.5);
  const int luma = *rc::gen::element(1, 2, 4, 16);
  const bool refine = *rc::gen::arbitrary<bool>();
  const auto colors =
      *rc::gen::arbitrary<bool>() ? structured_stream(seed, n) : random_stream(seed, n);
  std::string opt = "threshold=" + std::to_string(thr) + ",luma=" + std::to_string(luma);
  if (rms) opt += ",error=rms,cap=" + std::to_string(cap);
  if (refine) opt += ",refine=1";
  const auto payload = encode(colors, opt);
  RC_ASSERT(!payload.empty());
  std::vector<std::pair<std::uint64_t, std::uint64_t>> ranges;
  const auto ref = RefVbr{payload}.decode_all(&ranges);
  RC_ASSERT(ref.size() == n);
  auto dec = open_ok(payload, n);
  RC_ASSERT(dec != nullptr);
  std::vector<Rgb8> seq(n);
  dec->decode(0, seq);
  const double t = std::stod(std::to_string(thr));  // the value the options string carries
  const double per_color = rms ? t * cap : t;
  double total_rgb2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    RC_ASSERT(dec->at(i) == ref[i]);
    RC_ASSERT(seq[i] == ref[i]);
    RC_ASSERT(luma_error01(ref[i], colors[i], luma) <= per_color + 1e-9);
    RC_ASSERT(euclid01(ref[i], colors[i]) <= luma_error01(ref[i], colors[i], luma) + 1e-12);
    total_rgb2 += euclid01(ref[i], colors[i]) * euclid01(ref[i], colors[i]);
  }
  for (const auto& [first, end] : ranges) {
    double sum = 0;
    for (std::uint64_t i = first; i < end; ++i)
      sum += luma_error01(ref[i], colors[i], luma) * luma_error01(ref[i], colors[i], luma);
    RC_ASSERT(sum <= double(end - first) * t * t + 1e-9);
  }
  RC_ASSERT(total_rgb2 <= double(n) * t * t + 1e-9);
  // threshold=0 stays lossless in every mode.
  if (thr == 0)
    for (std::size_t i = 0; i < n; ++i) RC_ASSERT(ref[i] == colors[i]);
}

// The paper's encoder is the default: spelled-out defaults give the same bytes. On structured
// streams error=rms at the same threshold is smaller (its blocks may hold colors up to twice the
// threshold), and cap=1 bounds every color by the threshold like the paper's test.
TEST(Vbr, DefaultsAreThePapersEncoderAndRmsIsSmaller) {
  const auto colors = structured_stream(5, 60000);
  for (double t : {0.02, 0.05, 0.12}) {
    const std::string th = "threshold=" + std::to_string(t);
    const auto plain = encode(colors, th);
    EXPECT_EQ(plain, encode(colors, th + ",error=max,luma=1")) << t;
    EXPECT_LT(encode(colors, th + ",error=rms").size(), plain.size()) << t;
    auto dec = open_ok(encode(colors, th + ",error=rms,cap=1"), colors.size());
    ASSERT_TRUE(dec);
    for (std::size_t i = 0; i < colors.size(); ++i)
      ASSERT_LE(euclid01(dec->at(i), colors[i]), std::stod(std::to_string(t)) + 1e-9) << i;
  }
}

TEST(Vbr, ThresholdZeroIsLossless) {
  const auto colors = structured_stream(7, 50000);
  auto dec = open_ok(encode(colors, "threshold=0"), colors.size());
  ASSERT_TRUE(dec);
  for (std::size_t i = 0; i < colors.size(); ++i) ASSERT_EQ(dec->at(i), colors[i]) << i;
}

TEST(Vbr, ConstantStreamUsesOneConstantBlockPerMacro) {
  const std::vector<Rgb8> colors(100000, Rgb8{12, 200, 77});
  auto payload = encode(colors, "");
  auto st = vbr_payload_stats(payload, colors.size());
  ASSERT_TRUE(st) << st.error().to_string();
  EXPECT_EQ(st->blocks, 7u);  // ceil(100000 / 16384)
  EXPECT_EQ(st->constant_colors, 100000u);
  EXPECT_EQ(st->weight_bits, 0u);
  EXPECT_EQ(payload.size(), 40u + 7 * 16 + 7 * 8 + 8);
  auto dec = open_ok(payload, colors.size());
  for (std::uint64_t i : {0ull, 16383ull, 16384ull, 99999ull}) EXPECT_EQ(dec->at(i), colors[0]);
}

TEST(Vbr, RampsUseWeightedBlocks) {
  auto tri = [](int x) { return std::abs((x % 510) - 255); };  // 0..255..0
  std::vector<Rgb8> colors;
  for (int i = 0; i < 40000; ++i) colors.push_back(clamp_rgb(tri(i), tri(2 * i + 40) / 2.0, 90));
  auto payload = encode(colors, "threshold=0.05");
  auto st = vbr_payload_stats(payload, colors.size());
  ASSERT_TRUE(st);
  const std::uint64_t weighted =
      st->blocks_by_bpw[1] + st->blocks_by_bpw[2] + st->blocks_by_bpw[3] + st->blocks_by_bpw[4];
  std::printf("ramp: %.3f bits/color, blocks %llu (bpw0..4: %llu %llu %llu %llu %llu)\n",
              bits_per_color(payload.size(), colors.size()), (unsigned long long)st->blocks,
              (unsigned long long)st->blocks_by_bpw[0], (unsigned long long)st->blocks_by_bpw[1],
              (unsigned long long)st->blocks_by_bpw[2], (unsigned long long)st->blocks_by_bpw[3],
              (unsigned long long)st->blocks_by_bpw[4]);
  EXPECT_GT(weighted, 0u);
  // Inset endpoints let 1-bit blocks span twice the range of a constant block: cheaper here.
  auto inset = encode(colors, "threshold=0.05,endpoints=inset");
  auto ist = vbr_payload_stats(inset, colors.size());
  ASSERT_TRUE(ist);
  EXPECT_GT(ist->blocks_by_bpw[1], 0u);
  EXPECT_LT(inset.size(), payload.size());
  EXPECT_LT(bits_per_color(payload.size(), colors.size()), 4.0);
  auto dec = open_ok(payload, colors.size());
  std::vector<Rgb8> out(colors.size());
  dec->decode(0, out);
  auto m = compare_colors(colors, out);
  ASSERT_TRUE(m);
  EXPECT_LE(m->max_euclidean_error, 0.05 + 1e-9);
}

TEST(Vbr, LooserThresholdNeverCostsMore) {
  const auto colors = structured_stream(11, 60000);
  std::size_t prev = SIZE_MAX;
  for (double t : {0.0, 0.02, 0.05, 0.12, 0.3}) {
    const std::size_t size = encode(colors, "threshold=" + std::to_string(t)).size();
    EXPECT_LE(size, prev) << t;
    prev = size;
  }
}

TEST(Vbr, RegistryAndOptions) {
  auto c = find_codec("vbr");
  ASSERT_TRUE(c);
  EXPECT_EQ((*c)->name(), "vbr");
  const auto colors = structured_stream(3, 1000);
  auto p = encode_colors(colors, "vbr:threshold=0.03");
  ASSERT_TRUE(p) << p.error().to_string();
  auto dec = (*c)->open(*p, colors.size());
  ASSERT_TRUE(dec);
  for (std::size_t i = 0; i < colors.size(); ++i)
    EXPECT_LE(euclid01((*dec)->at(i), colors[i]), 0.03 + 1e-9);
  for (const char* bad :
       {"vbr:foo=1", "vbr:threshold=abc", "vbr:threshold=-0.1", "vbr:threshold", "vbr:threshold=2",
        "vbr:threshold=0.03x", "vbr:threshold=nan", "vbr:endpoints=middle", "vbr:threshold=0.03,",
        "vbr:threshold=0.03;x=1"}) {
    auto r = encode_colors(colors, bad);
    ASSERT_FALSE(r) << bad;
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument) << bad;
  }
  auto o = parse_vbr_options("threshold=0.08");
  ASSERT_TRUE(o);
  EXPECT_DOUBLE_EQ(o->threshold, 0.08);
  EXPECT_DOUBLE_EQ(parse_vbr_options("")->threshold, 0.05);
  EXPECT_FALSE(parse_vbr_options("")->inset_endpoints);
  EXPECT_FALSE(parse_vbr_options("")->refine);
  EXPECT_TRUE(parse_vbr_options("refine=1")->refine);
  EXPECT_FALSE(parse_vbr_options("refine=2"));
  EXPECT_FALSE(parse_vbr_options("refine"));
  EXPECT_TRUE(parse_vbr_options("endpoints=lsq")->lsq_endpoints);
  EXPECT_FALSE(parse_vbr_options("endpoints=lsq")->inset_endpoints);
  EXPECT_FALSE(parse_vbr_options("")->rms_error);
  EXPECT_EQ(parse_vbr_options("")->luma, 1);
  EXPECT_TRUE(parse_vbr_options("error=rms")->rms_error);
  EXPECT_DOUBLE_EQ(parse_vbr_options("error=rms")->cap, 2.0);
  EXPECT_DOUBLE_EQ(parse_vbr_options("error=rms,cap=3.5")->cap, 3.5);
  EXPECT_EQ(parse_vbr_options("luma=4")->luma, 4);
  for (const char* bad : {"error=mean", "error", "cap=2", "error=rms,cap=0.5", "error=rms,cap=17",
                          "error=rms,cap=x", "luma=0", "luma=17", "luma=2.5", "luma=x", "luma"})
    EXPECT_FALSE(parse_vbr_options(bad)) << bad;
  const VbrOptions every{.threshold = 0.0312345,
                         .lsq_endpoints = true,
                         .refine = true,
                         .rms_error = true,
                         .cap = 2.75,
                         .luma = 3};
  auto back = parse_vbr_options(vbr_options_string(every));
  ASSERT_TRUE(back) << vbr_options_string(every);
  EXPECT_EQ(vbr_options_string(*back), vbr_options_string(every));
  EXPECT_TRUE(back->rms_error && back->lsq_endpoints && back->refine);
  EXPECT_DOUBLE_EQ(back->cap, 2.75);
  EXPECT_EQ(back->luma, 3);
  auto both = parse_vbr_options("endpoints=inset,threshold=0.02");
  ASSERT_TRUE(both);
  EXPECT_TRUE(both->inset_endpoints);
  EXPECT_DOUBLE_EQ(both->threshold, 0.02);
}

TEST(Vbr, EmptyStream) {
  auto payload = encode({}, "");
  EXPECT_EQ(payload.size(), 40u + 8);
  auto dec = open_ok(payload, 0);
  ASSERT_TRUE(dec);
  EXPECT_EQ(dec->size(), 0u);
  EXPECT_FALSE(vbr_codec().open(payload, 1));
  // No colors, yet weight bits: corrupt.
  std::vector<std::uint8_t> bad = payload;
  bad[24] = 3;
  bad.push_back(0);
  EXPECT_EQ(vbr_codec().open(bad, 0).error().code, ErrorCode::kCorrupt);
}

// ---- corrupted payloads
// --------------------------------------------------------------------------

struct Fixture {
  std::vector<Rgb8> colors = structured_stream(5, 40000);  // three macro blocks
  std::vector<std::uint8_t> payload = encode(colors, "threshold=0.03");
  std::uint64_t blocks() const { return RefVbr{payload}.blocks(); }
  std::size_t macro_off(std::uint64_t m) const { return 40 + m * 16; }
  std::size_t header_off(std::uint64_t b) const { return 40 + 3 * 16 + b * 4; }
  std::uint32_t header(std::uint64_t b) const {
    std::uint32_t h;
    std::memcpy(&h, payload.data() + header_off(b), 4);
    return h;
  }
  void set_header(std::uint64_t b, std::uint32_t h) {
    std::memcpy(payload.data() + header_off(b), &h, 4);
  }
  void set_u64(std::size_t off, std::uint64_t v) { std::memcpy(payload.data() + off, &v, 8); }
};

ErrorCode open_error(std::vector<std::uint8_t> p, std::uint64_t count) {
  auto d = vbr_codec().open(p, count);
  return d ? ErrorCode::kOk : d.error().code;
}

TEST(VbrCorrupt, Truncated) {
  Fixture f;
  ASSERT_EQ(open_error(f.payload, f.colors.size()), ErrorCode::kOk);
  for (std::size_t cut : {std::size_t(0), std::size_t(39), std::size_t(41), std::size_t(100),
                          f.payload.size() / 2, f.payload.size() - 9, f.payload.size() - 1}) {
    std::vector<std::uint8_t> p(f.payload.begin(), f.payload.begin() + cut);
    EXPECT_EQ(open_error(p, f.colors.size()), ErrorCode::kTruncated) << cut;
  }
  std::vector<std::uint8_t> longer = f.payload;
  longer.push_back(0);
  EXPECT_EQ(open_error(longer, f.colors.size()), ErrorCode::kCorrupt);
}

TEST(VbrCorrupt, WrongCount) {
  Fixture f;
  EXPECT_EQ(open_error(f.payload, f.colors.size() + 1), ErrorCode::kCorrupt);
  EXPECT_EQ(open_error(f.payload, f.colors.size() - 1), ErrorCode::kCorrupt);
  f.set_u64(8, f.colors.size() + 1);  // the header disagrees with the caller
  EXPECT_EQ(open_error(f.payload, f.colors.size()), ErrorCode::kCorrupt);
}

TEST(VbrCorrupt, BlockStartOutOfOrder) {
  Fixture f;
  ASSERT_GT(f.blocks(), 4u);
  // Block 2 starts at or before block 1.
  const std::uint32_t h1 = f.header(1);
  f.set_header(2, (f.header(2) & ~0x3FFFu) | (h1 & 0x3FFF));
  EXPECT_EQ(open_error(f.payload, f.colors.size()), ErrorCode::kCorrupt);
  Fixture g;
  g.set_header(0, g.header(0) | 5);  // the first block must start at 0
  EXPECT_EQ(open_error(g.payload, g.colors.size()), ErrorCode::kCorrupt);
}

TEST(VbrCorrupt, WeightOffsetPastTheEnd) {
  Fixture f;
  std::uint64_t b = 0;
  while (b < f.blocks() && (f.header(b) >> 16) == 0xFFFF) ++b;
  ASSERT_LT(b, f.blocks()) << "fixture needs a weighted block";
  f.set_header(b, (f.header(b) & 0xFFFF) | 0xFFFEu << 16);
  EXPECT_EQ(open_error(f.payload, f.colors.size()), ErrorCode::kCorrupt);
}

TEST(VbrCorrupt, MacroHeaderOutOfRange) {
  {
    Fixture f;
    f.set_u64(f.macro_off(1), f.blocks() + 10);  // first block index past the table
    EXPECT_EQ(open_error(f.payload, f.colors.size()), ErrorCode::kCorrupt);
  }
  {
    Fixture f;
    f.set_u64(f.macro_off(2) + 8, ~0ull);  // weight offset past the stream
    EXPECT_EQ(open_error(f.payload, f.colors.size()), ErrorCode::kCorrupt);
  }
  {
    Fixture f;
    f.set_u64(f.macro_off(1), 0);  // macro 1 starts at block 0, overlapping macro 0
    EXPECT_EQ(open_error(f.payload, f.colors.size()), ErrorCode::kCorrupt);
  }
  {
    Fixture f;
    f.set_u64(16, ~0ull);  // block count absurd
    EXPECT_NE(open_error(f.payload, f.colors.size()), ErrorCode::kOk);
    Fixture g;
    g.set_u64(24, ~0ull);  // weight bit count absurd
    EXPECT_NE(open_error(g.payload, g.colors.size()), ErrorCode::kOk);
  }
}

TEST(VbrCorrupt, BadMagicAndVersion) {
  Fixture f;
  f.payload[0] ^= 1;
  EXPECT_EQ(open_error(f.payload, f.colors.size()), ErrorCode::kBadMagic);
  Fixture g;
  g.payload[4] = 9;
  EXPECT_EQ(open_error(g.payload, g.colors.size()), ErrorCode::kUnsupported);
}

// Any payload that open() accepts decodes every index without reading out of bounds (the sanitizer
// build turns an out-of-bounds read into a failure).
RC_GTEST_PROP(VbrCorrupt, MutatedPayloadsFailCleanlyOrStayInBounds, ()) {
  static const std::vector<Rgb8> colors = structured_stream(9, 20000);
  static const std::vector<std::uint8_t> good = encode(colors, "threshold=0.05");
  std::vector<std::uint8_t> p = good;
  const auto flips = *rc::gen::inRange(1, 8);
  for (int k = 0; k < flips; ++k) {
    const auto pos = *rc::gen::inRange<std::size_t>(0, p.size());
    p[pos] ^= *rc::gen::inRange<int>(1, 256);
  }
  const std::uint64_t count = colors.size();
  auto d = vbr_codec().open(p, count);
  if (!d) {
    RC_ASSERT(!d.error().message.empty());
    return;
  }
  std::vector<Rgb8> all(count);
  (*d)->decode(0, all);
  for (std::uint64_t i = 0; i < count; ++i) RC_ASSERT((*d)->at(i) == all[i]);
}

RC_GTEST_PROP(VbrCorrupt, RandomBytesFailCleanlyOrStayInBounds, ()) {
  auto bytes = *rc::gen::container<std::vector<std::uint8_t>>(*rc::gen::inRange(0, 300),
                                                              rc::gen::arbitrary<std::uint8_t>());
  const auto count = *rc::gen::inRange<std::uint64_t>(0, 2000);
  if (bytes.size() >= 40 && *rc::gen::arbitrary<bool>()) {
    // Give the header a chance to pass: right magic, version, count, small sizes.
    const std::uint32_t magic = kVbrMagic, version = 1, zero = 0;
    const std::uint64_t blocks = bytes[16] % 8, wbits = bytes[24] % 64;
    std::memcpy(bytes.data(), &magic, 4);
    std::memcpy(bytes.data() + 4, &version, 4);
    std::memcpy(bytes.data() + 8, &count, 8);
    std::memcpy(bytes.data() + 16, &blocks, 8);
    std::memcpy(bytes.data() + 24, &wbits, 8);
    std::memcpy(bytes.data() + 36, &zero, 4);
  }
  auto d = vbr_codec().open(bytes, count);
  if (!d) return;
  std::vector<Rgb8> all(count);
  (*d)->decode(0, all);
  for (std::uint64_t i = 0; i < count; ++i) RC_ASSERT((*d)->at(i) == all[i]);
}

}  // namespace
}  // namespace voxdag
