// Tests of vbr payload version 3 (docs/codecs.md "vbr — payload, version 3") against a scalar
// reference decoder written from the byte specification: round trips within the bound the
// encoder's validity test promises, random access == sequential == reference decode, the pair
// modes and the 1024-color block limit, and corrupted payloads refused with the offset of the bad
// field. Its golden payloads are checked with the other versions' in vbr_v2_test.cpp.
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "color/vbr/vbr_codec.hpp"
#include "color/vbr_checks.hpp"
#include "color/vbr_streams.hpp"
#include "voxdag/color_stream.hpp"

namespace voxdag {
namespace {

using test::expect_refused;
using test::smooth_stream;
using test::structured_stream;
using test::vbr_encode;

// ---- reference decoder: one bit at a time, every block in order --------------------------------

struct RefVbr3 {
  const std::vector<std::uint8_t>& p;
  std::uint64_t modes[8] = {};  // blocks per mode

  std::uint64_t bits(std::uint64_t pos, int n) const { return test::read_bits_lsb(p, pos, n); }
  std::uint64_t bytes(std::uint64_t at, int n) const { return bits(8 * at, 8 * n); }

  // Every color; *index_ok: every group start and record offset equals the colors and record
  // bits before it, and every block ends inside its macro block.
  std::vector<Rgb8> decode_all(bool* index_ok) {
    *index_ok = true;
    const std::uint64_t n = bytes(8, 8);
    const std::uint64_t macros = (n + 16383) / 16384;
    auto expand6 = [](std::uint64_t v) { return static_cast<std::uint8_t>((v * 255 + 31) / 63); };
    std::vector<Rgb8> out;
    for (std::uint64_t m = 0; m < macros; ++m) {
      const std::uint64_t chunk = bytes(32 + 8 * m, 8);
      const std::uint64_t nb = bytes(chunk, 2), groups = (nb + 7) / 8;
      const std::uint64_t headers = chunk + (4 + 2 * groups + 7) / 8 * 8;
      const std::uint64_t records = headers + 16 * groups;
      const std::uint64_t msize = std::min<std::uint64_t>(16384, n - m * 16384);
      std::uint64_t bit = 8 * records, start = 0;
      for (std::uint64_t b = 0; b < nb; ++b) {
        const std::uint64_t hb = 8 * (headers + 16 * (b / 8));
        if (b % 8 == 0) {
          if (bits(hb, 20) != bit - 8 * records) *index_ok = false;
          if (bytes(chunk + 4 + 2 * (b / 8), 2) != start) *index_ok = false;
        }
        const std::uint64_t mode = bits(hb + 20 + 13 * (b % 8), 3);
        const std::uint64_t len = bits(hb + 23 + 13 * (b % 8), 10) + 1;
        ++modes[mode];
        start += len;
        if (start > msize) *index_ok = false;
        if (mode == 0) {
          const Rgb8 c{std::uint8_t(bits(bit, 8)), std::uint8_t(bits(bit + 8, 8)),
                       std::uint8_t(bits(bit + 16, 8))};
          bit += 24;
          for (std::uint64_t i = 0; i < len; ++i) out.push_back(c);
          continue;
        }
        // Endpoint a in bits 0-17, b in 18-35; in each r in the top 6 bits, b in the low 6.
        const std::uint64_t a[3] = {expand6(bits(bit + 12, 6)), expand6(bits(bit + 6, 6)),
                                    expand6(bits(bit, 6))};
        const std::uint64_t e[3] = {expand6(bits(bit + 30, 6)), expand6(bits(bit + 24, 6)),
                                    expand6(bits(bit + 18, 6))};
        bit += 36;
        const bool pairs = mode >= 5;
        const int bpw = pairs ? int(mode) - 4 : int(mode);
        const std::uint64_t mx = (1u << bpw) - 1;
        const std::uint64_t weights = pairs ? (len + 1) / 2 : len;
        for (std::uint64_t i = 0; i < len; ++i) {
          const std::uint64_t w = bits(bit + (pairs ? i / 2 : i) * bpw, bpw);
          std::uint8_t c[3];
          for (int k = 0; k < 3; ++k)
            c[k] = static_cast<std::uint8_t>((a[k] * (mx - w) + e[k] * w + mx / 2) / mx);
          out.push_back({c[0], c[1], c[2]});
        }
        bit += weights * bpw;
      }
      if (start != msize) *index_ok = false;
    }
    return out;
  }
};

// The reference decode, checked against the codec's decoders; *modes (when given) the blocks per
// mode.
std::vector<Rgb8> check_decoders(const std::vector<std::uint8_t>& payload, std::size_t n,
                                 std::uint32_t seed, std::uint64_t* modes = nullptr) {
  RefVbr3 r{payload};
  bool index_ok = false;
  const std::vector<Rgb8> ref = r.decode_all(&index_ok);
  RC_ASSERT(index_ok);
  RC_ASSERT(ref.size() == n);
  test::check_vbr_decoders(payload, ref, seed);
  if (modes) std::memcpy(modes, r.modes, sizeof r.modes);
  return ref;
}

// Version 3 keeps the encoder's validity test, so its bound is version 1's: error=max every color
// within the threshold; error=rms every color within cap·threshold and the whole stream's mean
// squared error within threshold² (each block's is). threshold=0 lossless.
RC_GTEST_PROP(VbrV3, StreamsMatchReferenceWithinTheBound, ()) {
  const test::BoundCase c = test::gen_bound_case(3, true);
  const auto payload = vbr_encode(c.colors, c.options);
  RC_ASSERT(payload.size() <= vbr_codec().encode_bound(c.colors.size()));
  RC_ASSERT(bytes::load_le<std::uint32_t>(payload.data() + 4) == 3u);
  test::check_within_bound(c, check_decoders(payload, c.colors.size(), c.seed));
}

// Smooth gradients use the pair modes (5..7) and long runs stop at 1024 colors; both decode as
// the reference says. A 20 000-color constant stream is 20 constant blocks (16 + 4 per macro
// block).
TEST(VbrV3, PairModesAndTheBlockLimit) {
  std::uint64_t modes[8] = {};
  const auto smooth = smooth_stream(3, 40000);
  const auto p = vbr_encode(smooth, "threshold=0.02,version=3");
  (void)check_decoders(p, smooth.size(), 3, modes);
  EXPECT_GT(modes[5] + modes[6] + modes[7], 0u);
  const std::vector<Rgb8> flat(20000, Rgb8{10, 200, 30});
  const auto q = vbr_encode(flat, "threshold=0.03,version=3");
  auto st = vbr_payload_stats(q, flat.size());
  ASSERT_TRUE(st) << st.error().to_string();
  EXPECT_EQ(st->blocks, 20u);
  EXPECT_EQ(st->constant_blocks, 20u);
  auto d = test::open_owned(vbr_codec(), q, flat.size());
  ASSERT_TRUE(d);
  for (std::size_t i = 0; i < flat.size(); i += 7) EXPECT_EQ(d->at(i), flat[i]);
}

// Version 3 is smaller than version 2 at the same options on smooth streams. On the structured
// streams' long exact ramps, few long weighted blocks, its 4 more endpoint bits per weighted
// block can cost more than the pair modes save: at most 5 % more there.
TEST(VbrV3, SmallerThanVersion2AtTheSameOptions) {
  for (std::uint32_t seed : {1u, 2u, 3u}) {
    for (const char* opt : {"threshold=0.02", "threshold=0.05,error=rms,refine=1"}) {
      const auto smooth = smooth_stream(seed, 50000), structured = structured_stream(seed, 50000);
      const std::string v2 = std::string(opt) + ",version=2", v3 = std::string(opt) + ",version=3";
      EXPECT_LT(vbr_encode(smooth, v3).size(), vbr_encode(smooth, v2).size()) << seed << " " << opt;
      EXPECT_LE(double(vbr_encode(structured, v3).size()),
                1.05 * double(vbr_encode(structured, v2).size()))
          << seed << " " << opt;
    }
  }
}

// encode_bound holds for every version on the streams that make the most blocks per color: short
// random ones (a one-color stream was 80 bytes against a bound of 73 before the bound was fixed),
// lossless and lossy, and one macro block plus one color. Bytes past the bound stay untouched.
TEST(VbrV3, EveryVersionFitsItsEncodeBound) {
  std::mt19937 rng(20261218);
  std::vector<std::size_t> sizes;
  for (std::size_t n = 1; n <= 40; ++n) sizes.push_back(n);
  sizes.push_back(kVbrMacroSize + 1);
  for (const std::size_t n : sizes) {
    std::vector<Rgb8> colors(n);
    for (auto& c : colors)
      c = {static_cast<std::uint8_t>(rng()), static_cast<std::uint8_t>(rng()),
           static_cast<std::uint8_t>(rng())};
    for (const char* opt : {"threshold=0", "threshold=0.05,version=2", "threshold=0,version=2",
                            "threshold=0.05,version=3", "threshold=0,version=3"}) {
      const std::size_t bound = vbr_codec().encode_bound(n);
      std::vector<std::uint8_t> out(bound + 64, 0xA5);
      auto size = vbr_codec().encode(colors, opt, std::span(out).first(bound));
      ASSERT_TRUE(size) << size.error().to_string();
      EXPECT_LE(*size, bound) << n << " colors, " << opt;
      for (std::size_t i = bound; i < out.size(); ++i)
        ASSERT_EQ(out[i], 0xA5) << "byte " << i << " past the bound written: " << n << " colors, "
                                << opt;
    }
  }
}

// The lookup index's extremes: noise at threshold=0 makes about one block per color (up to 16 384
// blocks and 2048 groups in a full chunk, buckets spanning 32 groups), a constant stream one block
// per 1024 colors (every bucket inside one block), a slow lossy ramp; at(), at_many() and decode()
// equal the reference decode at every index, across three macro blocks.
TEST(VbrV3, LookupIndexExtremes) {
  const std::size_t n = 2 * kVbrMacroSize + 777;
  std::vector<std::vector<Rgb8>> streams(3, std::vector<Rgb8>(n));
  std::mt19937 rng(7);
  for (std::size_t i = 0; i < n; ++i) {
    streams[0][i] = {static_cast<std::uint8_t>(rng()), static_cast<std::uint8_t>(rng()),
                     static_cast<std::uint8_t>(rng())};
    streams[1][i] = {40, 90, 200};
    const auto t = static_cast<std::uint8_t>((i / 7) % 256);
    streams[2][i] = {t, static_cast<std::uint8_t>(255 - t), static_cast<std::uint8_t>(t / 2)};
  }
  const char* options[3] = {"version=3,threshold=0", "version=3,threshold=0",
                            "version=3,threshold=0.03,error=rms,refine=1"};
  for (int k = 0; k < 3; ++k) {
    const auto p = vbr_encode(streams[k], options[k]);
    std::uint64_t modes[8] = {};
    (void)check_decoders(p, n, 11, modes);
    std::uint64_t blocks = 0;
    for (const std::uint64_t b : modes) blocks += b;
    if (k == 0) EXPECT_GT(blocks, n * 99 / 100);  // about one block per color
    if (k == 1) EXPECT_EQ(blocks, 2 * kVbrMacroSize / kVbr3MaxBlock + 1);
  }
}

// encode() computes the payload's exact size before writing: a buffer of exactly that size gives
// the same bytes as one of encode_bound, a buffer one byte smaller is refused (kInvalidArgument)
// with every byte of it untouched, for every version, lossless and lossy, empty streams included.
RC_GTEST_PROP(VbrV3, EncodeRefusesABufferSmallerThanThePayload, ()) {
  const auto seed = *rc::gen::arbitrary<std::uint32_t>();
  const auto n = *rc::gen::element<std::size_t>(0, 1, 2, 7, 40, 300, kVbrMacroSize + 1);
  const auto colors =
      *rc::gen::inRange(0, 2) == 0 ? structured_stream(seed, n) : smooth_stream(seed, n);
  const std::string opt = *rc::gen::element<std::string>(
      "threshold=0", "threshold=0.05", "threshold=0,version=2", "threshold=0.05,version=2",
      "threshold=0,version=3", "threshold=0.05,version=3", "psnr=38.5");
  std::vector<std::uint8_t> full(vbr_codec().encode_bound(n));
  auto size = vbr_codec().encode(colors, opt, full);
  RC_ASSERT(size.has_value());
  full.resize(*size);
  std::vector<std::uint8_t> exact(*size, 0xA5);
  auto again = vbr_codec().encode(colors, opt, exact);
  RC_ASSERT(again.has_value());
  RC_ASSERT(*again == *size);
  RC_ASSERT(exact == full);
  std::vector<std::uint8_t> small(*size - 1, 0xA5);
  auto refused = vbr_codec().encode(colors, opt, small);
  RC_ASSERT(!refused.has_value());
  RC_ASSERT(refused.error().code == ErrorCode::kInvalidArgument);
  RC_ASSERT(refused.error().message.find(std::to_string(*size)) != std::string::npos);
  for (const std::uint8_t b : small) RC_ASSERT(b == 0xA5);
}

TEST(VbrV3, EmptyStreamAndStats) {
  const std::vector<Rgb8> none;
  const auto p = vbr_encode(none, "version=3");
  EXPECT_EQ(p.size(), kVbr2HeaderBytes + kVbrWeightPadding);
  auto d = test::open_owned(vbr_codec(), p, 0);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->size(), 0u);
  EXPECT_FALSE(vbr_codec().open(p, 1));
  const auto colors = structured_stream(4, 40000);
  const auto q = vbr_encode(colors, "threshold=0.03,version=3");
  auto st = vbr_payload_stats(q, colors.size());
  ASSERT_TRUE(st) << st.error().to_string();
  EXPECT_EQ(st->version, 3u);
  EXPECT_EQ(st->header_bits + st->shape_bits + st->index_bits + st->color_bits + st->weight_bits +
                st->pad_bits,
            8 * q.size());
  std::uint64_t blocks = 0;
  for (std::uint64_t b : st->blocks_by_bpw) blocks += b;
  for (std::uint64_t b : st->pair_blocks_by_bpw) blocks += b;
  EXPECT_EQ(blocks, st->blocks);
}

// ---- corrupted payloads -----------------------------------------------------------------------

struct Fixture {
  std::vector<Rgb8> colors = structured_stream(5, 40000);  // three macro blocks
  std::vector<std::uint8_t> payload = vbr_encode(colors, "threshold=0.03,version=3");
  std::uint64_t chunk(std::uint64_t m) const {
    return bytes::load_le<std::uint64_t>(payload.data() + 32 + 8 * m);
  }
  std::uint32_t blocks(std::uint64_t m) const {
    return bytes::load_le<std::uint16_t>(payload.data() + chunk(m));
  }
  std::uint32_t groups(std::uint64_t m) const { return (blocks(m) + 7) / 8; }
  std::size_t start_at(std::uint64_t m, std::uint32_t g) const { return chunk(m) + 4 + 2 * g; }
  std::size_t header_at(std::uint64_t m, std::uint32_t g) const {
    return chunk(m) + (4 + 2 * groups(m) + 7) / 8 * 8 + 16 * g;
  }
  std::size_t records_at(std::uint64_t m) const { return header_at(m, groups(m)); }
  // Flips bit `bit` of group g's header.
  void flip(std::uint64_t m, std::uint32_t g, int bit) {
    payload[header_at(m, g) + bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
  }
  // The length field (length − 1, 10 bits) of slot k of group g's header.
  unsigned __int128 header(std::uint64_t m, std::uint32_t g) const {
    return (unsigned __int128)get<std::uint64_t>(header_at(m, g) + 8) << 64 |
           get<std::uint64_t>(header_at(m, g));
  }
  std::uint32_t len_field(std::uint64_t m, std::uint32_t g, std::uint32_t k) const {
    return static_cast<std::uint32_t>(header(m, g) >> (23 + 13 * k)) & 1023;
  }
  void set_len_field(std::uint64_t m, std::uint32_t g, std::uint32_t k, std::uint32_t v) {
    unsigned __int128 h = header(m, g);
    h &= ~((unsigned __int128)1023 << (23 + 13 * k));
    h |= (unsigned __int128)v << (23 + 13 * k);
    set<std::uint64_t>(header_at(m, g), static_cast<std::uint64_t>(h));
    set<std::uint64_t>(header_at(m, g) + 8, static_cast<std::uint64_t>(h >> 64));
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

TEST(VbrV3Corrupt, FieldsAreCheckedWithTheirOffsets) {
  {
    Fixture f;
    ASSERT_TRUE(vbr_codec().open(f.payload, f.colors.size()));
    ASSERT_GT(f.blocks(1), 17u);
    ASSERT_NE(f.blocks(2) % 8, 0u);  // a last group with unused slots
  }
  {
    Fixture f;  // a directory entry that does not follow the previous chunk
    f.set<std::uint64_t>(32 + 8, f.chunk(1) + 8);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, 32 + 8);
  }
  {
    Fixture f;  // no blocks in a chunk; more blocks than colors
    const std::size_t c = f.chunk(1);
    f.set<std::uint16_t>(c, 0);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, std::int64_t(c));
    Fixture g;
    g.set<std::uint16_t>(g.chunk(0), 16385);
    expect_refused(g.payload, g.colors.size(), ErrorCode::kCorrupt, std::int64_t(g.chunk(0)));
  }
  {
    Fixture f;  // the chunk's reserved field
    const std::size_t c = f.chunk(2);
    f.set<std::uint16_t>(c + 2, 1);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, std::int64_t(c + 2));
  }
  {
    Fixture f;  // a group start that disagrees with the blocks before it; the first not 0
    const std::size_t s = f.start_at(1, 2);
    f.set<std::uint16_t>(s, std::uint16_t(f.get<std::uint16_t>(s) + 1));
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, std::int64_t(s));
    Fixture g;
    g.set<std::uint16_t>(g.start_at(0, 0), 1);
    expect_refused(g.payload, g.colors.size(), ErrorCode::kCorrupt, std::int64_t(g.start_at(0, 0)));
  }
  {
    Fixture f;  // a record offset that disagrees with the blocks before it
    f.flip(1, 1, 0);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt,
                   std::int64_t(f.header_at(1, 1)));
  }
  {
    Fixture f;  // a block length changed: the next group's start no longer adds up
    f.flip(1, 0, 20 + 3);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, std::int64_t(f.start_at(1, 1)));
  }
  {
    Fixture f;  // a block mode changed by one: the next group's record offset no longer adds up
    f.flip(1, 0, 20 + 13 * 3);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt,
                   std::int64_t(f.header_at(1, 1)));
  }
  {
    Fixture f;  // the last block of the last group made 1024 colors long: past the macro block
    const std::uint32_t g = f.groups(2) - 1, k = (f.blocks(2) - 1) % 8;
    ASSERT_LT(f.len_field(2, g, k), 1023u);
    f.set_len_field(2, g, k, 1023);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt,
                   std::int64_t(f.header_at(2, g) + (20 + 13 * k) / 8));
  }
  {
    Fixture f;  // ... or 1 color long: the blocks end before the macro block
    const std::uint32_t g = f.groups(0) - 1, k = (f.blocks(0) - 1) % 8;
    ASSERT_GT(f.len_field(0, g, k), 0u);
    f.set_len_field(0, g, k, 0);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt,
                   std::int64_t(f.header_at(0, g)));
  }
  {
    Fixture f;  // an unused slot of the last group, and header bits 124-127
    const std::uint32_t g = f.groups(2) - 1, k = 7;
    f.flip(2, g, 20 + 13 * int(k));
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt,
                   std::int64_t(f.header_at(2, g) + (20 + 13 * k) / 8));
    Fixture h;
    h.flip(1, 0, 125);
    expect_refused(h.payload, h.colors.size(), ErrorCode::kCorrupt,
                   std::int64_t(h.header_at(1, 0) + 15));
  }
  {
    Fixture f;  // non-zero padding after the group starts
    if ((4 + 2 * f.groups(1)) % 8 != 0) {
      const std::size_t z = f.chunk(1) + 4 + 2 * f.groups(1);
      f.payload[z] = 1;
      expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, std::int64_t(z));
    }
  }
  {
    Fixture f;  // non-zero padding after a chunk's records
    const std::size_t z = f.chunk(2) - 1;
    f.payload[z] |= 0x80;
    auto d = vbr_codec().open(f.payload, f.colors.size());
    ASSERT_FALSE(d);
    EXPECT_EQ(d.error().code, ErrorCode::kCorrupt);
    EXPECT_LE(d.error().offset, std::int64_t(z));
    EXPECT_GE(d.error().offset, std::int64_t(f.records_at(1)));
  }
  {
    Fixture f;  // the header's block count; reserved field; count
    f.set<std::uint64_t>(24, f.get<std::uint64_t>(24) + 1);
    expect_refused(f.payload, f.colors.size(), ErrorCode::kCorrupt, 24);
    Fixture g;
    g.set<std::uint32_t>(20, 1);
    expect_refused(g.payload, g.colors.size(), ErrorCode::kCorrupt, 20);
    Fixture h;
    expect_refused(h.payload, h.colors.size() + 1, ErrorCode::kCorrupt, 8);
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
}

TEST(VbrV3Corrupt, EveryTruncationIsRefused) {
  const Fixture f;
  test::expect_truncations_refused(f.payload, f.colors.size());
}

// Any version-3 payload that open() accepts decodes every index alike through at() and decode()
// without reading out of bounds (the sanitizer build turns such a read into a failure).
RC_GTEST_PROP(VbrV3Corrupt, MutatedPayloadsFailCleanlyOrStayInBounds, ()) {
  static const std::vector<Rgb8> colors = smooth_stream(9, 20000);
  static const std::vector<std::uint8_t> good = vbr_encode(colors, "threshold=0.05,version=3");
  test::check_mutated_payload(good, colors.size());
}

}  // namespace
}  // namespace voxdag
