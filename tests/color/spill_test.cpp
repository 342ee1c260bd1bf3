// The color stream out of memory: ColorStreamBuilder spilled to a temporary file against the
// in-memory builder, encode_color_stream against encode_colors (byte-identical payloads for raw,
// vbr and bc1, in memory and in temporary files), and SpillFile's errors.
#include <sys/stat.h>

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "color/color_quality.hpp"
#include "test_util.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/spill.hpp"

namespace voxdag {
namespace {

constexpr std::uint64_t kSmallBlock = 16384;  // the smallest block: one vbr macro block

std::vector<std::uint8_t> payload_bytes(const EncodedPayload& p) {
  std::vector<std::uint8_t> out;
  auto r = p.read([&](std::span<const std::uint8_t> b) -> Result<void> {
    out.insert(out.end(), b.begin(), b.end());
    return {};
  });
  EXPECT_TRUE(r.has_value());
  return out;
}

// A random normalized voxel set with enough voxels to fill several small blocks.
VoxelSet random_voxels(std::uint32_t levels, std::size_t count) {
  const std::uint32_t n = 1u << levels;
  VoxelSet v;
  v.levels = levels;
  const auto seed = *rc::gen::resize(100, rc::gen::arbitrary<std::uint32_t>());
  std::uint64_t s = seed | 1;
  auto next = [&] {  // xorshift: rapidcheck per voxel would be slow at 10^5 voxels
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
  };
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint64_t r = next();
    v.add(static_cast<std::uint32_t>(r % n), static_cast<std::uint32_t>((r >> 20) % n),
          static_cast<std::uint32_t>((r >> 40) % n),
          Rgb8{static_cast<std::uint8_t>(r >> 8), static_cast<std::uint8_t>(r >> 16),
               static_cast<std::uint8_t>(r >> 24)});
  }
  EXPECT_TRUE(v.normalize(DuplicateRule::kLast).has_value());
  return v;
}

// Spilled at a random point, fed in random pieces, with small blocks: the same stream as
// build_color_stream (the mip slots of nodes open when their block went to the file included).
RC_GTEST_PROP(SpilledColorStream, EqualsTheInMemoryStream, ()) {
  // At full size (rapidcheck scales ranges with its size): sets of up to 50000 voxels, which
  // fill several 16384-color blocks.
  const auto levels = *rc::gen::resize(100, rc::gen::inRange<std::uint32_t>(2, 10));
  const auto count = *rc::gen::resize(100, rc::gen::inRange<std::size_t>(0, 50000));
  const VoxelSet v = random_voxels(levels, count);
  test::TempDir dir;
  for (bool mips : {false, true}) {
    ColorStreamBuilder b(levels, mips, kSmallBlock);
    const std::size_t spill_at =
        *rc::gen::resize(100, rc::gen::inRange<std::size_t>(0, v.size() + 1));
    std::size_t i = 0;
    bool spilled = false;
    while (i < v.size() || !spilled) {
      if (!spilled && i >= spill_at) {
        RC_ASSERT(b.spill(dir.path).has_value());
        spilled = true;
        continue;
      }
      const std::size_t piece = *rc::gen::inRange<std::size_t>(1, v.size() - i + 1);
      RC_ASSERT(b.add(std::span(v.codes).subspan(i, piece), std::span(v.colors).subspan(i, piece))
                    .has_value());
      i += piece;
    }
    RC_ASSERT(b.spilled());
    auto s = b.finish_stream();
    RC_ASSERT(s.has_value());
    RC_ASSERT(s->spilled());
    const auto expected = build_color_stream(v, mips);
    RC_CLASSIFY(expected.size() > 2 * kSmallBlock,
                mips ? "mips, several blocks" : "several blocks");
    RC_ASSERT(s->size() == expected.size());
    RC_ASSERT(s->spilled_bytes() == 3 * expected.size());
    auto back = s->to_vector();
    RC_ASSERT(back.has_value());
    RC_ASSERT(*back == expected);
  }
  // Nothing is left in the folder: the files never had a name there.
  RC_ASSERT(std::filesystem::is_empty(dir.path));
}

// Colors with runs and gradients, so that vbr cuts blocks of every width.
std::vector<Rgb8> smooth_colors(std::size_t n, std::uint32_t seed) {
  std::vector<Rgb8> c(n);
  std::uint32_t s = seed | 1;
  for (std::size_t i = 0; i < n; ++i) {
    s = s * 1664525u + 1013904223u;
    const double t = static_cast<double>(i) / 97.0;
    const int noise = static_cast<int>(s >> 29);  // 0..7
    c[i] = Rgb8{
        static_cast<std::uint8_t>(128 + 100 * std::sin(t)),
        static_cast<std::uint8_t>((i / 300) * 37 % 256),
        static_cast<std::uint8_t>(std::clamp(100 + noise * (i % 5000 < 2500 ? 20 : 1), 0, 255))};
  }
  return c;
}

ColorStream stream_of(const std::vector<Rgb8>& colors, bool spill,
                      const std::filesystem::path& dir) {
  ColorStreamBuilder b(5, false, kSmallBlock);  // leaf colors: the codes are not looked at
  if (spill) EXPECT_TRUE(b.spill(dir).has_value());
  EXPECT_TRUE(b.add({}, colors).has_value());
  auto s = b.finish_stream();
  EXPECT_TRUE(s.has_value());
  return std::move(*s);
}

// Block by block, in memory or in temporary files: the payload encode_colors gives, and the
// compare callback sees every color with its decoded value.
TEST(EncodeColorStream, SameBytesAsEncodeColors) {
  test::TempDir dir;
  for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{17}, kSmallBlock - 1,
                        kSmallBlock, 3 * kSmallBlock + 12345}) {
    const auto colors = smooth_colors(n, static_cast<std::uint32_t>(n));
    for (const char* spec : {"raw", "bc1", "vbr", "vbr:threshold=0.02", "vbr:threshold=0",
                             "vbr:threshold=0.02,version=2", "vbr:threshold=0,version=2",
                             "vbr:threshold=0.02,version=3", "vbr:threshold=0,version=3",
                             "vbr:refine=1,endpoints=inset"}) {
      auto expected = encode_colors(colors, spec);
      ASSERT_TRUE(expected.has_value()) << spec;
      auto codec = find_codec(parse_codec_spec(spec).name);
      auto dec = (*codec)->open(*expected, n);
      ASSERT_TRUE(dec.has_value());
      std::vector<Rgb8> decoded(n);
      (*dec)->decode(0, decoded);
      for (bool spill : {false, true}) {
        auto stream = std::make_shared<const ColorStream>(stream_of(colors, spill, dir.path));
        StreamEncodeSettings es;
        es.spec = spec;
        es.spill = spill;
        es.spill_dir = dir.path;
        std::vector<Rgb8> seen_exact, seen_decoded;
        es.compare = [&](std::span<const Rgb8> e, std::span<const Rgb8> d) -> Result<void> {
          EXPECT_LE(e.size(), kSmallBlock);
          seen_exact.insert(seen_exact.end(), e.begin(), e.end());
          seen_decoded.insert(seen_decoded.end(), d.begin(), d.end());
          return {};
        };
        auto p = encode_color_stream(stream, es);
        ASSERT_TRUE(p.has_value()) << spec << " " << p.error().to_string();
        EXPECT_EQ(p->size(), expected->size()) << spec << " n=" << n << " spill=" << spill;
        EXPECT_EQ(payload_bytes(*p), *expected) << spec << " n=" << n << " spill=" << spill;
        EXPECT_EQ(seen_exact, colors) << spec;
        EXPECT_EQ(seen_decoded, decoded) << spec << " n=" << n;
        if (n > 0) EXPECT_EQ(p->spilled_bytes() > 0, spill) << spec;
        EXPECT_EQ(p->take_buffer().has_value(), !spill && std::string(spec) != "raw") << spec;
      }
    }
  }
  EXPECT_TRUE(std::filesystem::is_empty(dir.path));
}

// The raw shortcut (the same span twice counts as identical) gives the figures of a real compare.
TEST(EncodeColorStream, IdenticalBlocksGiveTheComparedQuality) {
  const auto colors = smooth_colors(5000, 3);
  const std::vector<Rgb8> copy = colors;
  ColorQualityAccumulator same, compared;
  ASSERT_TRUE(same.add(colors, colors).has_value());
  ASSERT_TRUE(compared.add(colors, copy).has_value());
  auto text = [](const MetaColorQuality& q) {  // as META holds it
    VdagMetadata m;
    m.color_quality = q;
    return to_json(m);
  };
  EXPECT_EQ(text(same.result("exact", 15000)), text(compared.result("exact", 15000)));
  const auto payload = *encode_colors(colors, "raw");
  auto decoder = raw_codec().open(payload, colors.size());
  ASSERT_TRUE(decoder.has_value());
  EXPECT_EQ(text(same.result("exact", 15000)),
            text(*measure_color_quality(colors, **decoder, payload.size(), "exact")));
}

// Capabilities, not names: every codec that says it streams encodes a spilled stream, block by
// block, to encode()'s bytes; the others refuse a spilled stream and encode one in memory.
TEST(EncodeColorStream, CapabilitiesSayWhoStreams) {
  test::TempDir dir;
  const auto colors = smooth_colors(40000, 5);
  for (const ColorCodec* c : all_codecs()) {
    SCOPED_TRACE(std::string(c->name()));
    const std::string spec = c->name() == "image" ? "png" : "";
    const auto expected = *encode_colors(
        colors, spec.empty() ? std::string(c->name()) : std::string(c->name()) + ":" + spec);
    StreamEncodeSettings es;
    es.spill = true;
    es.spill_dir = dir.path;
    auto spilled = c->encode_stream(
        std::make_shared<const ColorStream>(stream_of(colors, true, dir.path)), spec, es);
    EXPECT_EQ(spilled.has_value(), c->capabilities().streams);
    if (spilled) EXPECT_EQ(payload_bytes(*spilled), expected);
    es.spill = false;
    auto in_memory = c->encode_stream(
        std::make_shared<const ColorStream>(stream_of(colors, false, dir.path)), spec, es);
    ASSERT_TRUE(in_memory.has_value()) << in_memory.error().to_string();
    EXPECT_EQ(payload_bytes(*in_memory), expected);
    // Lossless codecs decode to the colors; random-access codecs' decoders hold at most the
    // borrowed payload plus small tables.
    auto dec = c->open(expected, colors.size());
    ASSERT_TRUE(dec.has_value());
    if (c->capabilities().lossless) {
      std::vector<Rgb8> back(colors.size());
      (*dec)->decode(0, back);
      EXPECT_EQ(back, colors);
    }
    if (c->capabilities().random_access)
      EXPECT_LE((*dec)->memory_bytes(), expected.size() + colors.size() / 64);
  }
}

TEST(EncodeColorStream, ImageCodecRefusesASpilledStream) {
  test::TempDir dir;
  const auto colors = smooth_colors(1000, 1);
  StreamEncodeSettings es;
  es.spec = "image:png";
  auto in_memory = encode_color_stream(
      std::make_shared<const ColorStream>(stream_of(colors, false, dir.path)), es);
  ASSERT_TRUE(in_memory.has_value());
  EXPECT_EQ(payload_bytes(*in_memory), *encode_colors(colors, "image:png"));
  auto spilled = encode_color_stream(
      std::make_shared<const ColorStream>(stream_of(colors, true, dir.path)), es);
  ASSERT_FALSE(spilled.has_value());
  EXPECT_EQ(spilled.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(spilled.error().message.find("--memory"), std::string::npos);
  // Bad options are the codec's errors, as with encode_colors.
  es.spec = "raw:x=1";
  EXPECT_FALSE(encode_color_stream(std::make_shared<const ColorStream>(), es).has_value());
}

TEST(SpillFile, WritesReadsAndOverwrites) {
  test::TempDir dir;
  auto f = SpillFile::create(dir.path);
  ASSERT_TRUE(f.has_value());
  const std::vector<std::uint8_t> a{1, 2, 3, 4, 5};
  ASSERT_TRUE((*f)->append(a).has_value());
  const std::uint8_t patch[2] = {9, 9};
  ASSERT_TRUE((*f)->write_at(1, patch).has_value());
  EXPECT_EQ((*f)->size(), 5u);
  std::uint8_t back[5];
  ASSERT_TRUE((*f)->read_at(0, back).has_value());
  EXPECT_EQ(std::vector<std::uint8_t>(back, back + 5), (std::vector<std::uint8_t>{1, 9, 9, 4, 5}));
  std::uint8_t past[4];
  EXPECT_FALSE((*f)->read_at(3, past).has_value());  // past the end
  EXPECT_TRUE(std::filesystem::is_empty(dir.path));  // unnamed
}

TEST(SpillFile, UnusableFolderIsAClearError) {
  test::TempDir dir;
  for (const auto& bad : {dir / "missing", std::filesystem::path("/proc")}) {
    auto f = SpillFile::create(bad);
    ASSERT_FALSE(f.has_value()) << bad;
    EXPECT_EQ(f.error().code, ErrorCode::kIo);
    EXPECT_EQ(f.error().file, bad.string());
    EXPECT_NE(f.error().message.find("temporary spill file"), std::string::npos);
  }
  ColorStreamBuilder b(4, true);
  EXPECT_FALSE(b.spill(dir / "missing").has_value());
}

}  // namespace
}  // namespace voxdag
