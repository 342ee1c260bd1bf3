// Tests of vbr payload version 2 (docs/codecs.md "vbr — payload, version 2") against a scalar
// reference decoder written from the byte specification: round trips within the bound the
// encoder's validity test promises, random access == sequential == reference decode, version 1
// still reachable, golden payloads of both versions (tests/data/color/vbr-v*.bin, regenerated with
// VOXDAG_REGENERATE_GOLDEN=1), and corrupted payloads refused with the offset of the bad field.
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "color/owned_decoder.hpp"
#include "color/vbr/vbr_codec.hpp"
#include "color/vbr_checks.hpp"
#include "color/vbr_streams.hpp"
#include "test_util.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/io.hpp"

namespace voxdag {
namespace {

using test::structured_stream;

// ---- reference decoder: one bit at a time, every block in order --------------------------------

struct RefVbr2 {
  const std::vector<std::uint8_t>& p;

  std::uint64_t bits(std::uint64_t pos, int n) const { return test::read_bits_lsb(p, pos, n); }
  std::uint64_t bytes(std::uint64_t at, int n) const { return bits(8 * at, 8 * n); }

  // Every color; *offsets_ok: every chunk's record offsets equal the record bits before them.
  std::vector<Rgb8> decode_all(bool* offsets_ok) const {
    *offsets_ok = true;
    const std::uint64_t n = bytes(8, 8);
    const std::uint64_t macros = (n + 16383) / 16384;
    auto expand = [](std::uint64_t v, std::uint64_t max) {
      return static_cast<std::uint8_t>((v * 255 + max / 2) / max);
    };
    std::vector<Rgb8> out;
    for (std::uint64_t m = 0; m < macros; ++m) {
      const std::uint64_t chunk = bytes(32 + 8 * m, 8);
      const std::uint64_t nb = bytes(chunk, 2), table = bytes(chunk + 2, 2);
      const int width[4] = {0, int(table & 15), int((table >> 4) & 15), int((table >> 8) & 15)};
      const std::uint64_t groups = chunk + (4 + 2 * nb + 3) / 4 * 4;
      const std::uint64_t records = groups + 4 * ((nb + 7) / 8);
      const std::uint64_t msize = std::min<std::uint64_t>(16384, n - m * 16384);
      std::uint64_t bit = 8 * records;
      for (std::uint64_t b = 0; b < nb; ++b) {
        const std::uint64_t shape = bytes(chunk + 4 + 2 * b, 2);
        const std::uint64_t start = shape & 0x3FFF;
        const std::uint64_t end = b + 1 < nb ? bytes(chunk + 6 + 2 * b, 2) & 0x3FFF : msize;
        const int bpw = width[shape >> 14];
        if (b % 8 == 0 && bytes(groups + 4 * (b / 8), 4) != bit - 8 * records) *offsets_ok = false;
        if (bpw == 0) {
          const Rgb8 c{std::uint8_t(bits(bit, 8)), std::uint8_t(bits(bit + 8, 8)),
                       std::uint8_t(bits(bit + 16, 8))};
          bit += 24;
          for (std::uint64_t i = start; i < end; ++i) out.push_back(c);
          continue;
        }
        const std::uint64_t a[3] = {expand(bits(bit + 11, 5), 31), expand(bits(bit + 5, 6), 63),
                                    expand(bits(bit, 5), 31)};
        const std::uint64_t e[3] = {expand(bits(bit + 27, 5), 31), expand(bits(bit + 21, 6), 63),
                                    expand(bits(bit + 16, 5), 31)};
        bit += 32;
        const std::uint64_t mx = (1u << bpw) - 1;
        for (std::uint64_t i = start; i < end; ++i, bit += bpw) {
          const std::uint64_t w = bits(bit, bpw);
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

using test::smooth_stream;
using test::vbr_encode;

// Reference == random access == sequential (from arbitrary starts) for every index; returns the
// reference decode.
std::vector<Rgb8> check_decoders(const std::vector<std::uint8_t>& payload, std::size_t n,
                                 std::uint32_t seed) {
  bool offsets_ok = false;
  const std::vector<Rgb8> ref = RefVbr2{payload}.decode_all(&offsets_ok);
  RC_ASSERT(offsets_ok);
  RC_ASSERT(ref.size() == n);
  test::check_vbr_decoders(payload, ref, seed);
  return ref;
}

// Version 2 keeps version 1's bound exactly (same validity test, same decoding arithmetic):
// error=max every color within the threshold; error=rms every color within cap·threshold and the
// whole stream's mean squared error within threshold² (each block's is). threshold=0 lossless.
RC_GTEST_PROP(VbrV2, StreamsMatchReferenceWithinTheBound, ()) {
  const test::BoundCase c = test::gen_bound_case(2, false);
  const auto payload = vbr_encode(c.colors, c.options);
  RC_ASSERT(payload.size() <= vbr_codec().encode_bound(c.colors.size()));
  RC_ASSERT(bytes::load_le<std::uint32_t>(payload.data() + 4) == 2u);
  test::check_within_bound(c, check_decoders(payload, c.colors.size(), c.seed));
}

// Version 2 changes how blocks are stored, not how colors decode: at a given set of blocks both
// versions decode alike, and its cut minimizes its own (cheaper) block cost. On structured and
// smooth streams it is smaller than version 1 at the same options.
TEST(VbrV2, SmallerThanVersion1AtTheSameOptions) {
  for (std::uint32_t seed : {1u, 2u, 3u}) {
    for (const auto& colors : {structured_stream(seed, 50000), smooth_stream(seed, 50000)}) {
      for (const char* opt : {"threshold=0.02", "threshold=0.05,error=rms,refine=1"}) {
        const auto v1 = vbr_encode(colors, opt),
                   v2 = vbr_encode(colors, std::string(opt) + ",version=2");
        EXPECT_LT(v2.size(), v1.size()) << seed << " " << opt;
      }
    }
  }
}

TEST(VbrV2, OptionsAndDefaults) {
  EXPECT_EQ(parse_vbr_options("")->version, 1);  // the paper's layout stays the default
  EXPECT_EQ(parse_vbr_options("threshold=0.03")->version, 1);
  EXPECT_EQ(parse_vbr_options("psnr=38.5")->version, 3);
  EXPECT_EQ(parse_vbr_options("psnr=38.5,version=1")->version, 1);
  EXPECT_EQ(parse_vbr_options("psnr=38.5,version=2")->version, 2);
  for (const char* bad : {"version=4", "version=0", "version", "version=2.0"}) {
    auto r = parse_vbr_options(bad);
    ASSERT_FALSE(r) << bad;
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
  }
  VbrOptions o;
  o.version = 2;
  EXPECT_EQ(parse_vbr_options(vbr_options_string(o))->version, 2);
  // The empty stream: header, no chunks, padding.
  const std::vector<Rgb8> none;
  const auto p = vbr_encode(none, "version=2");
  EXPECT_EQ(p.size(), kVbr2HeaderBytes + kVbrWeightPadding);
  auto d = test::open_owned(vbr_codec(), p, 0);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->size(), 0u);
  EXPECT_FALSE(vbr_codec().open(p, 1));
}

TEST(VbrV2, StatsAddUpToThePayload) {
  const auto colors = structured_stream(4, 40000);
  for (const char* opt : {"threshold=0.03", "threshold=0.03,version=2"}) {
    const auto p = vbr_encode(colors, opt);
    auto st = vbr_payload_stats(p, colors.size());
    ASSERT_TRUE(st) << st.error().to_string();
    EXPECT_EQ(st->header_bits + st->shape_bits + st->index_bits + st->color_bits + st->weight_bits +
                  st->pad_bits,
              8 * p.size())
        << opt;
    std::uint64_t blocks = 0;
    for (std::uint64_t b : st->blocks_by_bpw) blocks += b;
    EXPECT_EQ(blocks, st->blocks);
  }
}

// ---- golden payloads --------------------------------------------------------------------------

std::vector<Rgb8> golden_stream() {
  auto c = structured_stream(21, 10000);  // two macro blocks
  const auto s = smooth_stream(22, 7000);
  c.insert(c.end(), s.begin(), s.end());
  return c;
}

// Golden payloads are kept forever: each must decode to its .rgb, and today's encoder must write
// them byte for byte (VOXDAG_REGENERATE_GOLDEN=1 rewrites them). The lossless one decodes to the
// stream itself (no .rgb).
TEST(VbrV2, GoldenPayloadsDecode) {
  const bool regen = std::getenv("VOXDAG_REGENERATE_GOLDEN") &&
                     std::string_view(std::getenv("VOXDAG_REGENERATE_GOLDEN")) == "1";
  const auto colors = golden_stream();
  const std::pair<const char*, const char*> cases[] = {
      {"v1-t03", "threshold=0.03"},
      {"v1-rms-refine", "threshold=0.03,error=rms,refine=1"},
      {"v2-t03", "threshold=0.03,version=2"},
      {"v2-rms-refine", "threshold=0.03,error=rms,refine=1,version=2"},
      {"v2-lossless", "threshold=0,version=2"},
      {"v3-t03", "threshold=0.03,version=3"},
      {"v3-rms-refine", "threshold=0.03,error=rms,refine=1,version=3"},
      {"v3-lossless", "threshold=0,version=3"}};
  for (const auto& [name, opt] : cases) {
    const bool lossless = std::string_view(name).ends_with("-lossless");
    SCOPED_TRACE(name);
    const auto path = test::test_data() / "color" / fmt::format("vbr-{}.bin", name);
    const auto decoded_path = test::test_data() / "color" / fmt::format("vbr-{}.rgb", name);
    const auto p = vbr_encode(colors, opt);
    if (regen) {
      ASSERT_TRUE(write_file_atomic(path, p));
    }
    if (regen && !lossless) {
      auto d = test::open_owned(vbr_codec(), p, colors.size());
      ASSERT_TRUE(d);
      std::vector<Rgb8> out(colors.size());
      d->decode(0, out);
      std::vector<std::uint8_t> raw(out.size() * 3);
      std::memcpy(raw.data(), out.data(), raw.size());
      ASSERT_TRUE(write_file_atomic(decoded_path, raw));
    }
    auto bytes = read_file_bytes(path);
    ASSERT_TRUE(bytes) << bytes.error().to_string() << " (VOXDAG_REGENERATE_GOLDEN=1 creates it)";
    std::vector<std::uint8_t> expect(colors.size() * 3);
    std::memcpy(expect.data(), colors.data(), expect.size());
    if (!lossless) {
      auto rgb = read_file_bytes(decoded_path);
      ASSERT_TRUE(rgb) << rgb.error().to_string();
      expect = *rgb;
    }
    EXPECT_EQ(p, *bytes) << "the encoder's output changed: add a payload version or a golden case";
    auto d = test::open_owned(vbr_codec(), *bytes, colors.size());
    ASSERT_TRUE(d);
    std::vector<Rgb8> out(colors.size());
    d->decode(0, out);
    ASSERT_EQ(out.size() * 3, expect.size());
    EXPECT_EQ(std::memcmp(out.data(), expect.data(), expect.size()), 0);
  }
}

// ---- corrupted payloads -----------------------------------------------------------------------

struct Fixture {
  std::vector<Rgb8> colors = structured_stream(5, 40000);  // three macro blocks
  std::vector<std::uint8_t> payload = vbr_encode(colors, "threshold=0.03,version=2");
  std::uint64_t chunk(std::uint64_t m) const {
    return bytes::load_le<std::uint64_t>(payload.data() + 32 + 8 * m);
  }
  std::uint32_t blocks(std::uint64_t m) const {
    return bytes::load_le<std::uint16_t>(payload.data() + chunk(m));
  }
  std::size_t shape_at(std::uint64_t m, std::uint32_t b) const { return chunk(m) + 4 + 2 * b; }
  std::size_t group_at(std::uint64_t m, std::uint32_t g) const {
    return chunk(m) + (4 + 2 * blocks(m) + 3) / 4 * 4 + 4 * g;
  }
  template <class T>
  void set(std::size_t at, T v) {
    std::memcpy(payload.data() + at, &v, sizeof v);
  }
  template <class T>
  T get(std::size_t at) const {
    return bytes::load_le<T>(payload.data() + at);
  }
};

using test::expect_refused;

TEST(VbrV2Corrupt, FieldsAreCheckedWithTheirOffsets) {
  {
    Fixture f;
    ASSERT_TRUE(vbr_codec().open(f.payload, f.colors.size()));
    ASSERT_GT(f.blocks(1), 9u);
  }
  {
    Fixture f;  // a directory entry that does not follow the previous chunk
    f.set<std::uint64_t>(32 + 8, f.chunk(1) + 8);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, 32 + 8);
  }
  {
    Fixture f;  // no blocks in a chunk
    const std::size_t c = f.chunk(1);
    f.set<std::uint16_t>(c, 0);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, std::int64_t(c));
  }
  for (std::uint16_t table : {0x0123, 0x0111, 0x0521, 0x1321, 0x0000}) {
    Fixture f;  // widths not increasing in 1..4, or a fourth nibble
    const std::size_t c = f.chunk(2);
    f.set<std::uint16_t>(c + 2, table);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, std::int64_t(c + 2));
  }
  {
    Fixture f;  // block starts out of order
    const std::size_t s = f.shape_at(1, 3);
    f.set<std::uint16_t>(s, std::uint16_t((f.get<std::uint16_t>(s) & 0xC000) |
                                          (f.get<std::uint16_t>(f.shape_at(1, 2)) & 0x3FFF)));
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, std::int64_t(f.shape_at(1, 2)));
  }
  {
    Fixture f;  // the first block must start at 0
    const std::size_t s = f.shape_at(0, 0);
    f.set<std::uint16_t>(s, std::uint16_t(f.get<std::uint16_t>(s) | 1));
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, std::int64_t(s));
  }
  {
    Fixture f;  // a record offset that disagrees with the blocks before it
    const std::size_t g = f.group_at(1, 1);
    f.set<std::uint32_t>(g, f.get<std::uint32_t>(g) + 1);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, std::int64_t(g));
  }
  {
    Fixture f;  // a weight width code changed: the record offsets no longer add up
    const std::size_t s = f.shape_at(2, 0);
    f.set<std::uint16_t>(s, std::uint16_t(f.get<std::uint16_t>(s) ^ 0x4000));
    auto d = vbr_codec().open(f.payload, f.colors.size());
    ASSERT_FALSE(d);
    EXPECT_EQ(d.error().code, ErrorCode::kCorrupt);
  }
  {
    Fixture f;  // the header's block count
    f.set<std::uint64_t>(24, f.get<std::uint64_t>(24) + 1);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, 24);
  }
  {
    Fixture f;  // reserved field, count
    f.set<std::uint32_t>(20, 1);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, 20);
    Fixture g;
    expect_refused(g.payload, g.colors.size() + 1, ErrorCode::kCorrupt, 8);
  }
  {
    Fixture f;  // non-zero final padding; a trailing byte
    f.payload.back() = 1;
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt,
                   std::int64_t(f.payload.size() - 1));
    Fixture g;
    g.payload.push_back(0);
    expect_refused(g.payload, g.colors.size(), ErrorCode::kCorrupt,
                   std::int64_t(g.payload.size() - 1));
  }
  {
    Fixture f;  // an unknown version
    f.set<std::uint32_t>(4, 4);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kUnsupported, 4);
  }
}

TEST(VbrV2Corrupt, EveryTruncationIsRefused) {
  const Fixture f;
  test::expect_truncations_refused(f.payload, f.colors.size());
}

// Any version-2 payload that open() accepts decodes every index alike through at() and decode()
// without reading out of bounds (the sanitizer build turns such a read into a failure).
RC_GTEST_PROP(VbrV2Corrupt, MutatedPayloadsFailCleanlyOrStayInBounds, ()) {
  static const std::vector<Rgb8> colors = structured_stream(9, 20000);
  static const std::vector<std::uint8_t> good = vbr_encode(colors, "threshold=0.05,version=2");
  test::check_mutated_payload(good, colors.size());
}

}  // namespace
}  // namespace voxdag
