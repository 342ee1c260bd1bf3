// .vdag v1: round trips, golden files, writer errors, every-prefix and every-bit-flip rejection.
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "format/format_fixtures.hpp"
#include "test_util.hpp"
#include "voxdag/io.hpp"

namespace voxdag {
namespace {

using test::contents_from_parts;
using test::contents_from_voxels;
using test::full_cube_parts;

std::vector<std::uint8_t> serialize_ok(const VdagContents& c) {
  auto b = serialize_vdag(c);
  EXPECT_TRUE(b.has_value()) << (b ? "" : b.error().to_string());
  return b ? *b : std::vector<std::uint8_t>{};
}

void expect_same_parts(const DagParts& a, const DagParts& b) {
  EXPECT_EQ(a.levels, b.levels);
  EXPECT_EQ(a.index, b.index);
  EXPECT_EQ(a.mips, b.mips);
  EXPECT_EQ(a.voxel_count, b.voxel_count);
  EXPECT_EQ(a.slot_count, b.slot_count);
  EXPECT_EQ(a.level_nodes, b.level_nodes);
  EXPECT_EQ(a.level_starts, b.level_starts);
  EXPECT_EQ(a.words, b.words);
  EXPECT_EQ(a.bricks, b.bricks);
  EXPECT_EQ(a.big_counts, b.big_counts);
}

// Serialize, parse, compare fields, serialize again: the bytes must be identical.
void round_trip(const VdagContents& c) {
  const auto bytes = serialize_ok(c);
  ASSERT_FALSE(bytes.empty());
  EXPECT_EQ(bytes.size() % 8, 0u);
  auto back = parse_vdag(bytes, "mem.vdag");
  ASSERT_TRUE(back.has_value()) << back.error().to_string();
  expect_same_parts(c.dag.parts(), back->dag.parts());
  EXPECT_EQ(back->codec, c.codec);
  EXPECT_EQ(back->color_count, c.color_count);
  EXPECT_EQ(back->color_payload, c.color_payload);
  EXPECT_EQ(back->metadata_json, c.metadata_json);
  EXPECT_EQ(serialize_ok(*back), bytes);
}

// ---- Layout facts the spec states -----------------------------------------------------------

TEST(VdagLayout, HeaderTableAndSectionOrderAsSpecified) {
  const auto c = contents_from_voxels(test::fixture_sphere16(), IndexVariant::kCounts, false);
  const auto f = serialize_ok(c);
  const std::uint8_t magic[8] = {'V', 'D', 'A', 'G', 0x0d, 0x0a, 0x1a, 0x0a};
  ASSERT_GE(f.size(), 40u + 6 * 32);
  EXPECT_EQ(std::memcmp(f.data(), magic, 8), 0);
  EXPECT_EQ(test::get_u32(f, 8), 1u);   // version
  EXPECT_EQ(test::get_u32(f, 12), 0u);  // flags
  EXPECT_EQ(test::get_u32(f, 16), 6u);  // sections
  EXPECT_EQ(test::get_u32(f, 20), 0u);  // reserved
  EXPECT_EQ(test::get_u64(f, 24), f.size());
  const char* tags[] = {"META", "DAGH", "NODE", "BRCK", "BIGC", "COLR"};
  std::uint64_t expect_off = 40 + 6 * 32;
  for (int i = 0; i < 6; ++i) {
    const std::size_t e = 40 + 32 * i;
    EXPECT_EQ(std::string(reinterpret_cast<const char*>(f.data() + e), 4), tags[i]);
    EXPECT_EQ(test::get_u32(f, e + 4), 0u);
    EXPECT_EQ(test::get_u64(f, e + 8), expect_off) << tags[i];
    const std::uint64_t size = test::get_u64(f, e + 16);
    EXPECT_EQ(test::get_u64(f, e + 24),
              vdag_checksum({f.data() + expect_off, static_cast<std::size_t>(size)}));
    expect_off = (expect_off + size + 7) / 8 * 8;
  }
  EXPECT_EQ(expect_off, f.size());
  // NODE and BRCK hold the raw arrays, little-endian.
  const DagParts& p = c.dag.parts();
  const std::size_t node = test::section_offset(f, "NODE");
  ASSERT_EQ(test::section_size(f, "NODE"), 4 * p.words.size());
  for (std::size_t i = 0; i < p.words.size(); ++i)
    EXPECT_EQ(test::get_u32(f, node + 4 * i), p.words[i]);
  const std::size_t brck = test::section_offset(f, "BRCK");
  for (std::size_t i = 0; i < p.bricks.size(); ++i)
    EXPECT_EQ(test::get_u64(f, brck + 8 * i), p.bricks[i]);
  // DAGH fixed part and arrays.
  const std::size_t dagh = test::section_offset(f, "DAGH");
  EXPECT_EQ(test::section_size(f, "DAGH"), 56u + 8 * (3 + 2));
  EXPECT_EQ(test::get_u32(f, dagh), 4u);
  EXPECT_EQ(test::get_u64(f, dagh + 16), p.voxel_count);
  EXPECT_EQ(test::get_u64(f, dagh + 32), p.words.size());
  EXPECT_EQ(test::get_u64(f, dagh + 56 + 8 * 2), p.bricks.size());  // level_nodes[L-2]
  // COLR: count, payload size, name size, reserved, "raw" padded to 8, payload.
  const std::size_t colr = test::section_offset(f, "COLR");
  EXPECT_EQ(test::get_u64(f, colr), p.slot_count);
  EXPECT_EQ(test::get_u64(f, colr + 8), 3 * p.slot_count);
  EXPECT_EQ(test::get_u32(f, colr + 16), 3u);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(f.data() + colr + 24), 3), "raw");
  EXPECT_EQ(test::section_size(f, "COLR"), 24 + 8 + 3 * p.slot_count);
}

TEST(VdagLayout, ReadLayoutListsSections) {
  const auto f =
      serialize_ok(contents_from_voxels(test::fixture_one_brick(), IndexVariant::kCounts, false));
  auto layout = read_vdag_layout(f, "x.vdag");
  ASSERT_TRUE(layout.has_value()) << layout.error().to_string();
  EXPECT_EQ(layout->version, 1u);
  EXPECT_EQ(layout->file_size, f.size());
  ASSERT_EQ(layout->sections.size(), 6u);
  EXPECT_EQ(layout->sections[2].tag_view(), "NODE");
  EXPECT_EQ(layout->sections[2].size, 0u);  // levels 2: the root is a brick
  EXPECT_EQ(layout->sections[3].size, 8u);
}

TEST(VdagLayout, ChecksumIsXxh3SeedZero) {
  // XXH3_64bits of the empty input and of "abc" (reference values of xxHash 0.8).
  EXPECT_EQ(vdag_checksum({}), 0x2D06800538D394C2ull);
  const std::uint8_t abc[3] = {'a', 'b', 'c'};
  EXPECT_EQ(vdag_checksum(abc), 0x78AF5F94892F3950ull);
}

// ---- Round trips ------------------------------------------------------------------------------

TEST(VdagRoundTrip, FixedVoxelSetsBothVariantsWithAndWithoutMips) {
  for (auto index : {IndexVariant::kCounts, IndexVariant::kPrefix})
    for (bool mips : {false, true}) {
      SCOPED_TRACE(testing::Message() << index_variant_name(index) << " mips=" << mips);
      round_trip(contents_from_voxels(test::fixture_one_brick(), index, mips));
      round_trip(contents_from_voxels(test::fixture_sphere16(), index, mips));
      round_trip(contents_from_voxels(test::fixture_empty8(), index, mips));
    }
}

TEST(VdagRoundTrip, EmptyDagEveryLevel) {
  for (std::uint32_t L = 2; L <= 8; ++L) {
    VoxelSet v;
    v.levels = L;
    const auto c = contents_from_voxels(v, IndexVariant::kCounts, false);
    EXPECT_EQ(c.dag.voxel_count(), 0u);
    round_trip(c);
  }
}

TEST(VdagRoundTrip, HandMadeFullCubesWithEscapesAndWidePrefixes) {
  for (std::uint32_t L = 2; L <= 20; ++L)
    for (auto index : {IndexVariant::kCounts, IndexVariant::kPrefix})
      for (bool mips : {false, true}) {
        SCOPED_TRACE(testing::Message()
                     << "L=" << L << " " << index_variant_name(index) << " mips=" << mips);
        const DagParts p = full_cube_parts(L, index, mips);
        auto dag = Dag::from_parts(p);
        ASSERT_TRUE(dag.has_value()) << dag.error().to_string();
        round_trip(contents_from_parts(p));
      }
}

// Random small voxel sets, levels 2..8: clustered so that subtrees repeat and merge.
RC_GTEST_PROP(VdagRoundTrip, RandomVoxelSetsAreByteIdentical, ()) {
  const auto L = *rc::gen::inRange<std::uint32_t>(2, 9);
  const auto n = *rc::gen::inRange<std::size_t>(0, 400);
  const auto seed = *rc::gen::arbitrary<std::uint32_t>();
  const bool mips = *rc::gen::arbitrary<bool>();
  const auto index = *rc::gen::element(IndexVariant::kCounts, IndexVariant::kPrefix);
  std::mt19937 rng(seed);
  const std::uint32_t res = 1u << L;
  const std::uint32_t tile = std::min<std::uint32_t>(res, 8);
  std::vector<std::array<std::uint32_t, 3>> motif(1 + rng() % 12);
  for (auto& m : motif)
    m = {static_cast<std::uint32_t>(rng() % tile), static_cast<std::uint32_t>(rng() % tile),
         static_cast<std::uint32_t>(rng() % tile)};
  VoxelSet v;
  v.levels = L;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& m = motif[rng() % motif.size()];
    const std::uint32_t tx = rng() % (res / tile), ty = rng() % (res / tile),
                        tz = rng() % (res / tile);
    v.add(tx * tile + m[0], ty * tile + m[1], tz * tile + m[2],
          {static_cast<std::uint8_t>(rng()), static_cast<std::uint8_t>(rng()), 7});
  }
  RC_ASSERT(v.normalize(DuplicateRule::kLast).has_value());
  const char* metas[] = {"{}", R"({"source":"rc","n":1})", " {\"s\":\"caf\xc3\xa9\"} "};
  auto c = contents_from_voxels(v, index, mips, metas[seed % 3]);
  c.codec = seed % 2 ? "raw" : "image:png";
  const auto bytes = serialize_vdag(c);
  RC_ASSERT(bytes.has_value());
  auto back = parse_vdag(*bytes, "rc.vdag");
  RC_ASSERT(back.has_value());
  RC_ASSERT(back->dag.parts().words == c.dag.parts().words);
  RC_ASSERT(back->dag.parts().bricks == c.dag.parts().bricks);
  RC_ASSERT(back->dag.voxel_count() == v.size());
  RC_ASSERT(back->color_payload == c.color_payload);
  RC_ASSERT(back->codec == c.codec);
  const auto again = serialize_vdag(*back);
  RC_ASSERT(again.has_value());
  RC_ASSERT(*again == *bytes);
}

TEST(VdagRoundTrip, WriteAndReadFiles) {
  test::TempDir dir;
  const auto c = contents_from_voxels(test::fixture_sphere16(), IndexVariant::kPrefix, true,
                                      R"({"source":"sphere"})");
  const auto path = dir / "a.vdag";
  ASSERT_TRUE(write_vdag(path, c).has_value());
  auto back = read_vdag(path);
  ASSERT_TRUE(back.has_value()) << back.error().to_string();
  const auto path2 = dir / "b.vdag";
  ASSERT_TRUE(write_vdag(path2, *back).has_value());
  auto a = read_file_bytes(path), b = read_file_bytes(path2);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(*a, *b);
  EXPECT_EQ(*a, serialize_ok(c));
  // Only the two files: no temporaries left behind.
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path)) files += e.is_regular_file();
  EXPECT_EQ(files, 2u);
}

TEST(VdagRoundTrip, UnknownOptionalSectionsAreSkipped) {
  const auto f =
      serialize_ok(contents_from_voxels(test::fixture_sphere16(), IndexVariant::kCounts, false));
  auto sections = test::split_container(f);
  sections.insert(sections.begin() + 2, {"XTRA", 1, {1, 2, 3}});
  sections.push_back({"ZZZZ", 1, std::vector<std::uint8_t>(13, 9)});
  const auto g = test::assemble_container(sections);
  auto back = parse_vdag(g, "extra.vdag");
  ASSERT_TRUE(back.has_value()) << back.error().to_string();
  EXPECT_EQ(serialize_ok(*back), f);  // the writer drops what it does not know
  // The same tag marked required is refused.
  sections[2].flags = 0;
  auto bad = parse_vdag(test::assemble_container(sections), "extra.vdag");
  ASSERT_FALSE(bad.has_value());
  EXPECT_EQ(bad.error().code, ErrorCode::kUnsupported);
  EXPECT_NE(bad.error().message.find("unknown required section 'XTRA'"), std::string::npos);
  EXPECT_EQ(bad.error().offset, 40 + 2 * 32);
}

TEST(VdagRoundTrip, AssemblerMatchesWriter) {
  // The test assembler is an independent implementation of the container rules.
  const auto f =
      serialize_ok(contents_from_voxels(test::fixture_checker64(), IndexVariant::kCounts, true));
  EXPECT_EQ(test::assemble_container(test::split_container(f)), f);
}

// ---- Writer errors ---------------------------------------------------------------------------

TEST(VdagWriter, RejectsBadArguments) {
  const auto good = contents_from_voxels(test::fixture_one_brick(), IndexVariant::kCounts, false);
  auto expect_invalid = [](const VdagContents& c, const char* what) {
    auto r = serialize_vdag(c);
    ASSERT_FALSE(r.has_value()) << what;
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument) << what;
    EXPECT_NE(r.error().message.find(what), std::string::npos) << r.error().message;
  };
  for (const char* meta : {"", "[]", "{", "{\"a\":1} x", "\"s\"", "{\"a\":\"\xff\"}"}) {
    auto c = good;
    c.metadata_json = meta;
    expect_invalid(c, "metadata is not a JSON object");
  }
  for (std::string codec :
       {std::string(), std::string("ra w"), std::string(256, 'a'), std::string("r\x01")}) {
    auto c = good;
    c.codec = codec;
    expect_invalid(c, "codec name");
  }
  auto c = good;
  c.color_count += 1;
  expect_invalid(c, "color count 7 does not match the DAG's 6 color slots");
  auto d = good;
  d.codec = std::string(255, 'x');
  EXPECT_TRUE(serialize_vdag(d).has_value());
}

TEST(VdagWriter, DefaultContentsAreRefused) {
  auto r = serialize_vdag(VdagContents{});  // a default Dag has no level arrays
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(r.error().message.find("per-level node counts"), std::string::npos);
}

TEST(VdagWriter, DeeplyNestedMetadataIsCheckedWithoutRecursion) {
  auto c = contents_from_voxels(test::fixture_one_brick(), IndexVariant::kCounts, false);
  c.metadata_json = "{\"a\":" + std::string(200000, '[') + std::string(200000, ']') + "}";
  const auto bytes = serialize_ok(c);
  auto back = parse_vdag(bytes, "deep.vdag");
  ASSERT_TRUE(back.has_value()) << back.error().to_string();
  EXPECT_EQ(back->metadata_json, c.metadata_json);
  c.metadata_json.pop_back();  // unbalanced: refused
  EXPECT_FALSE(serialize_vdag(c).has_value());
}

TEST(VdagWriter, IoErrorsNameTheFile) {
  const auto good = contents_from_voxels(test::fixture_one_brick(), IndexVariant::kCounts, false);
  test::TempDir dir;
  const auto path = dir / "missing-folder" / "x.vdag";
  auto w = write_vdag(path, good);
  ASSERT_FALSE(w.has_value());
  EXPECT_EQ(w.error().code, ErrorCode::kIo);
  EXPECT_NE(w.error().to_string().find("x.vdag"), std::string::npos);
  auto r = read_vdag(dir / "nope.vdag");
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, ErrorCode::kIo);
  EXPECT_EQ(r.error().file, (dir / "nope.vdag").string());
}

TEST(VdagWriter, DeterministicBytes) {
  const auto a =
      serialize_ok(contents_from_voxels(test::fixture_checker64(), IndexVariant::kPrefix, true));
  const auto b =
      serialize_ok(contents_from_voxels(test::fixture_checker64(), IndexVariant::kPrefix, true));
  EXPECT_EQ(a, b);
}

// ---- Hostile input ----------------------------------------------------------------------------

TEST(VdagReader, EveryProperPrefixIsRejected) {
  const auto f =
      serialize_ok(contents_from_voxels(test::fixture_sphere16(), IndexVariant::kCounts, true));
  for (std::size_t n = 0; n < f.size(); ++n) {
    auto r = parse_vdag(std::span(f.data(), n), "cut.vdag");
    ASSERT_FALSE(r.has_value()) << n;
    EXPECT_EQ(r.error().code, ErrorCode::kTruncated) << n << ": " << r.error().to_string();
    EXPECT_EQ(r.error().file, "cut.vdag");
    EXPECT_GE(r.error().offset, 0);
  }
}

TEST(VdagReader, EverySingleBitFlipIsRejected) {
  // Checksums cover the header, the table and every section; padding must be zero. So no single
  // bit of a valid file can change without the reader noticing.
  auto f =
      serialize_ok(contents_from_voxels(test::fixture_sphere16(), IndexVariant::kPrefix, false));
  for (std::size_t i = 0; i < f.size(); ++i)
    for (int bit = 0; bit < 8; ++bit) {
      f[i] ^= static_cast<std::uint8_t>(1u << bit);
      auto r = parse_vdag(f, "flip.vdag");
      EXPECT_FALSE(r.has_value()) << "byte " << i << " bit " << bit;
      if (!r) EXPECT_GE(r.error().offset, 0);
      f[i] ^= static_cast<std::uint8_t>(1u << bit);
    }
  EXPECT_TRUE(parse_vdag(f, "flip.vdag").has_value());
}

// Random edits with checksums recomputed reach the deep checks; nothing may crash or hang, and
// whatever is accepted must serialize back to the same bytes.
RC_GTEST_PROP(VdagReader, ResealedRandomEditsNeverCrash, ()) {
  static const auto base =
      serialize_ok(contents_from_voxels(test::fixture_sphere16(), IndexVariant::kCounts, true));
  auto f = base;
  const auto edits = *rc::gen::inRange(1, 6);
  for (int k = 0; k < edits; ++k) {
    const auto at = *rc::gen::inRange<std::size_t>(0, f.size());
    const auto region = *rc::gen::inRange(0, 3);  // bias towards the header, table and DAGH
    const std::size_t pos = region == 0 ? at % 232 : region == 1 ? 232 + at % 160 : at;
    f[std::min(pos, f.size() - 1)] = *rc::gen::arbitrary<std::uint8_t>();
  }
  if (*rc::gen::arbitrary<bool>()) (void)reseal_vdag_checksums(f);
  auto r = parse_vdag(f, "edit.vdag");
  if (r) {
    auto again = serialize_vdag(*r);
    RC_ASSERT(again.has_value());
    RC_ASSERT(*again == f);
  } else {
    RC_ASSERT(r.error().offset >= 0);
    RC_ASSERT(r.error().message.find('\n') == std::string::npos);
  }
}

TEST(VdagReader, HugeDeclaredSizesFailBeforeAllocating) {
  auto f =
      serialize_ok(contents_from_voxels(test::fixture_one_brick(), IndexVariant::kCounts, false));
  // Section count near 2^32: the table would be 128 GiB.
  auto g = f;
  test::put_u32(g, 16, 0xFFFFFFF0u);
  auto r = parse_vdag(g, "big.vdag");
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, ErrorCode::kTooLarge);
  EXPECT_EQ(r.error().offset, 16);
  // A section size of 2^63 with checksums resealed.
  g = f;
  test::put_u64(g, test::entry_offset(g, "BRCK") + 16, 1ull << 63);
  ASSERT_TRUE(reseal_vdag_checksums(g).has_value());
  r = parse_vdag(g, "big.vdag");
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, ErrorCode::kTooLarge);
  EXPECT_EQ(r.error().offset, static_cast<std::int64_t>(test::entry_offset(g, "BRCK") + 16));
  // DAGH word count of 2^60 matching nothing in NODE.
  g = f;
  test::put_u64(g, test::section_offset(g, "DAGH") + 32, 1ull << 60);
  ASSERT_TRUE(reseal_vdag_checksums(g).has_value());
  r = parse_vdag(g, "big.vdag");
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, ErrorCode::kCorrupt);
}

}  // namespace
}  // namespace voxdag
