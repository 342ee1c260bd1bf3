// The color stream: pre-order mip means, the piecewise builder against one pass, and a stream
// borrowed from ranges of other buffers against the same colors in memory.
#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include <random>

#include <fmt/format.h>

#include "voxdag/color_stream.hpp"
#include "voxdag/format.hpp"  // vdag_checksum: XXH3-64

namespace voxdag {
namespace {

TEST(ColorStream, MipsArePreOrderMeans) {
  // 4^3 grid (one brick): voxels 0 and 1 share sub-cube 0; voxel 8 is in sub-cube 1.
  VoxelSet v;
  v.levels = 2;
  v.codes = {0, 1, 8};
  v.colors = {{255, 0, 0}, {0, 0, 255}, {0, 255, 0}};
  const auto s = build_color_stream(v, true);
  // root, sub-cube 0, voxel 0, voxel 1, sub-cube 1, voxel 8.
  ASSERT_EQ(s.size(), 6u);
  EXPECT_EQ(s[2], v.colors[0]);
  EXPECT_EQ(s[3], v.colors[1]);
  EXPECT_EQ(s[5], v.colors[2]);
  EXPECT_EQ(s[4], v.colors[2]);
  EXPECT_EQ(s[1], (Rgb8{188, 0, 188}));
  EXPECT_EQ(s[0], (Rgb8{156, 156, 156}));
  EXPECT_EQ(build_color_stream(v, false), v.colors);
}

}  // namespace
}  // namespace voxdag

namespace voxdag {
namespace {

// Fed in random pieces, the builder gives exactly build_color_stream's stream.
RC_GTEST_PROP(ColorStream, BuilderInPiecesEqualsOnePass, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 7);
  const auto count = *rc::gen::inRange<std::size_t>(0, 2000);
  const std::uint32_t n = 1u << levels;
  VoxelSet v;
  v.levels = levels;
  for (std::size_t i = 0; i < count; ++i) {
    const auto c =
        *rc::gen::container<std::vector<std::uint8_t>>(3, rc::gen::arbitrary<std::uint8_t>());
    v.add(*rc::gen::inRange<std::uint32_t>(0, n), *rc::gen::inRange<std::uint32_t>(0, n),
          *rc::gen::inRange<std::uint32_t>(0, n), Rgb8{c[0], c[1], c[2]});
  }
  RC_ASSERT(v.normalize(DuplicateRule::kLast).has_value());
  for (bool mips : {false, true}) {
    ColorStreamBuilder b(levels, mips);
    std::size_t i = 0;
    while (i < v.size()) {
      const std::size_t piece = *rc::gen::inRange<std::size_t>(1, v.size() - i + 1);
      b.add(std::span(v.codes).subspan(i, piece), std::span(v.colors).subspan(i, piece));
      i += piece;
    }
    RC_ASSERT(b.finish() == build_color_stream(v, mips));
  }
}

// A stream borrowed from ranges of other buffers (a merge's part files) reads as the same colors
// in pieces of its block size whatever the cuts (empty ranges, pieces across ranges), gives the
// same codec payloads, reads any slice, and names a range whose checksum does not match.
RC_GTEST_PROP(ColorStream, BorrowedRangesReadAsOneStream, ()) {
  const auto count = *rc::gen::inRange<std::size_t>(0, 50000);
  std::mt19937 rng(*rc::gen::arbitrary<std::uint32_t>());  // colors: a smooth ramp plus noise
  std::vector<Rgb8> all(count);
  for (std::size_t i = 0; i < count; ++i)
    all[i] = {static_cast<std::uint8_t>(i / 200 + rng() % 4), static_cast<std::uint8_t>(i / 300),
              static_cast<std::uint8_t>(rng() % 8)};
  auto bytes = std::make_shared<std::vector<std::uint8_t>>(
      reinterpret_cast<const std::uint8_t*>(all.data()),
      reinterpret_cast<const std::uint8_t*>(all.data()) + 3 * count);
  std::vector<ColorStream::Borrowed> ranges;
  for (std::size_t at = 0; at < count || ranges.empty();) {
    // Range sizes: often empty or small, sometimes the rest.
    const std::size_t n = std::min<std::size_t>(count - at, rng() % 3 == 0 ? 0 : rng() % 30000);
    ColorStream::Borrowed b;
    b.bytes = std::span<const std::uint8_t>(*bytes).subspan(3 * at, 3 * n);
    b.owner = bytes;
    b.checksum = vdag_checksum(b.bytes);
    b.name = fmt::format("range-{}", ranges.size());
    ranges.push_back(b);
    at += n;
  }
  const auto s = std::make_shared<const ColorStream>(ColorStream::borrow(ranges, 16384));
  RC_ASSERT(s->borrowed() && s->size() == count && !s->spilled() && s->spilled_bytes() == 0);
  std::vector<Rgb8> seen;
  auto r = s->for_each_block([&](std::uint64_t first, std::span<const Rgb8> c) -> Result<void> {
    RC_ASSERT(first == seen.size() && first % 16384 == 0);
    RC_ASSERT(c.size() == std::min<std::uint64_t>(16384, count - first));
    seen.insert(seen.end(), c.begin(), c.end());
    return {};
  });
  RC_ASSERT(r.has_value());
  RC_ASSERT(seen == all);
  if (count > 0) {
    const auto first = *rc::gen::inRange<std::size_t>(0, count);
    std::vector<Rgb8> slice(*rc::gen::inRange<std::size_t>(0, count - first + 1));
    RC_ASSERT(s->read(first, slice).has_value());
    RC_ASSERT(std::equal(slice.begin(), slice.end(), all.begin() + first));
  }
  for (const char* spec : {"raw", "block:lossless", "bc1"}) {
    StreamEncodeSettings es;
    es.spec = spec;
    auto p = encode_color_stream(s, es);
    RC_ASSERT(p.has_value());
    std::vector<std::uint8_t> got;
    RC_ASSERT(p->read([&](std::span<const std::uint8_t> b) -> Result<void> {
                 got.insert(got.end(), b.begin(), b.end());
                 return {};
               }).has_value());
    RC_ASSERT(got == *encode_colors(all, spec));
  }
  // A range whose bytes changed after its checksum was taken.
  const auto bad = *rc::gen::inRange<std::size_t>(0, ranges.size());
  ranges[bad].checksum ^= 1;
  const ColorStream damaged = ColorStream::borrow(ranges, 16384);
  auto d =
      damaged.for_each_block([](std::uint64_t, std::span<const Rgb8>) { return Result<void>{}; });
  RC_ASSERT(!d.has_value());
  RC_ASSERT(d.error().code == ErrorCode::kChecksum);
  RC_ASSERT(d.error().file == ranges[bad].name);
}

}  // namespace
}  // namespace voxdag
