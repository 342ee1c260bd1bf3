// Tests of the bc1 codec against a scalar reference decoder of the documented block layout.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "color/bc1/bc1_codec.hpp"
#include "color/owned_decoder.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/metrics.hpp"

namespace voxdag {
namespace {

// Reference: reads block fields byte by byte and builds the palette from the written rules.
Rgb8 ref_at(const std::vector<std::uint8_t>& p, std::uint64_t i) {
  const std::size_t b = 16 + (i / 16) * 8;
  const unsigned c0 = p.at(b) | p.at(b + 1) << 8, c1 = p.at(b + 2) | p.at(b + 3) << 8;
  const unsigned idx_bits =
      unsigned(p.at(b + 4)) | p.at(b + 5) << 8 | p.at(b + 6) << 16 | unsigned(p.at(b + 7)) << 24;
  const unsigned k = (idx_bits >> (2 * (i % 16))) & 3;
  auto e5 = [](unsigned v) { return int((v << 3) | (v >> 2)); };
  auto e6 = [](unsigned v) { return int((v << 2) | (v >> 4)); };
  const int a[3] = {e5(c0 >> 11), e6((c0 >> 5) & 63), e5(c0 & 31)};
  const int e[3] = {e5(c1 >> 11), e6((c1 >> 5) & 63), e5(c1 & 31)};
  int out[3];
  for (int ch = 0; ch < 3; ++ch) {
    if (k == 0)
      out[ch] = a[ch];
    else if (k == 1)
      out[ch] = e[ch];
    else if (c0 > c1)
      out[ch] = k == 2 ? (2 * a[ch] + e[ch] + 1) / 3 : (a[ch] + 2 * e[ch] + 1) / 3;
    else
      out[ch] = k == 2 ? (a[ch] + e[ch] + 1) / 2 : 0;
  }
  return {std::uint8_t(out[0]), std::uint8_t(out[1]), std::uint8_t(out[2])};
}

std::vector<std::uint8_t> encode(const std::vector<Rgb8>& colors) {
  std::vector<std::uint8_t> out(bc1_codec().encode_bound(colors.size()));
  auto n = bc1_codec().encode(colors, "", out);
  EXPECT_TRUE(n) << n.error().to_string();
  out.resize(n ? *n : 0);
  return out;
}

test::OwnedDecoder open_ok(std::vector<std::uint8_t> payload, std::uint64_t count) {
  return test::open_owned(bc1_codec(), std::move(payload), count);
}

RC_GTEST_PROP(Bc1, DecodersMatchReference, ()) {
  const auto seed = *rc::gen::arbitrary<std::uint32_t>();
  const auto n = *rc::gen::inRange<std::size_t>(0, 3000);
  std::mt19937 rng(seed);
  std::vector<Rgb8> colors(n);
  // Mixture of noise and runs so both modes and all indices occur.
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t v = rng();
    colors[i] = (v & 3) == 0 || i == 0
                    ? Rgb8{std::uint8_t(v >> 8), std::uint8_t(v >> 16), std::uint8_t(v >> 24)}
                    : colors[i - 1];
  }
  const auto payload = encode(colors);
  RC_ASSERT(payload.size() == 16 + 8 * ((n + 15) / 16));
  auto dec = open_ok(payload, n);
  RC_ASSERT(dec != nullptr);
  std::vector<Rgb8> seq(n);
  dec->decode(0, seq);
  for (std::size_t i = 0; i < n; ++i) {
    const Rgb8 r = ref_at(payload, i);
    RC_ASSERT(dec->at(i) == r);
    RC_ASSERT(seq[i] == r);
  }
  if (n > 0) {
    const std::size_t first = rng() % n, len = rng() % (n - first + 1);
    std::vector<Rgb8> part(len);
    dec->decode(first, part);
    for (std::size_t j = 0; j < len; ++j) RC_ASSERT(part[j] == seq[first + j]);
  }
}

TEST(Bc1, ConstantBlocksOfRgb565ColorsAreExact) {
  std::mt19937 rng(1);
  std::vector<Rgb8> colors;
  for (int b = 0; b < 200; ++b) {
    const unsigned r5 = rng() % 32, g6 = rng() % 64, b5 = rng() % 32;
    const Rgb8 c{std::uint8_t(r5 << 3 | r5 >> 2), std::uint8_t(g6 << 2 | g6 >> 4),
                 std::uint8_t(b5 << 3 | b5 >> 2)};
    colors.insert(colors.end(), 16, c);
  }
  auto dec = open_ok(encode(colors), colors.size());
  for (std::size_t i = 0; i < colors.size(); ++i) ASSERT_EQ(dec->at(i), colors[i]) << i;
}

TEST(Bc1, ConstantBlocksOfAnyColorAreUniformAndWithinOne) {
  // Every value of every channel: the 1/3 point of the 4-color mode reaches every 8-bit value
  // within 1 on 5-bit and 6-bit channels, so the best single-color fit is within 1 everywhere.
  std::vector<Rgb8> colors;
  for (int v = 0; v < 256; ++v) {
    colors.insert(colors.end(), 16, Rgb8{std::uint8_t(v), std::uint8_t(255 - v), std::uint8_t(v)});
    colors.insert(colors.end(), 16,
                  Rgb8{std::uint8_t(v / 2), std::uint8_t(v), std::uint8_t(255 - v)});
  }
  auto dec = open_ok(encode(colors), colors.size());
  for (std::size_t b = 0; b < colors.size() / 16; ++b) {
    const Rgb8 first = dec->at(b * 16);
    for (int k = 0; k < 16; ++k) {
      const Rgb8 got = dec->at(b * 16 + k), want = colors[b * 16 + k];
      ASSERT_EQ(got, first);
      EXPECT_LE(std::abs(got.r - want.r), 1);
      EXPECT_LE(std::abs(got.g - want.g), 1);
      EXPECT_LE(std::abs(got.b - want.b), 1);
    }
  }
}

TEST(Bc1, SmoothRampsStayWithinALooseBound) {
  std::vector<Rgb8> colors;
  for (int i = 0; i < 4096; ++i)
    colors.push_back({std::uint8_t(i / 16), std::uint8_t(255 - i / 32), std::uint8_t(64 + i / 64)});
  auto tri = [](int x) { return std::uint8_t(std::abs((x % 510) - 255)); };  // 0..255..0
  for (int i = 0; i < 4096; ++i) colors.push_back({tri(i * 3), tri(i * 2 + 100), 100});
  auto dec = open_ok(encode(colors), colors.size());
  std::vector<Rgb8> out(colors.size());
  dec->decode(0, out);
  auto m = compare_colors(colors, out);
  ASSERT_TRUE(m);
  EXPECT_LE(m->max_abs_error, 16);
  EXPECT_GT(m->rgb_psnr, 38.0);
}

TEST(Bc1, PartialLastBlockAndSizes) {
  for (std::size_t n : {0u, 1u, 15u, 16u, 17u, 33u}) {
    std::vector<Rgb8> colors(n);
    for (std::size_t i = 0; i < n; ++i)
      colors[i] = {std::uint8_t(i * 8), 40, std::uint8_t(255 - i)};
    const auto payload = encode(colors);
    EXPECT_EQ(payload.size(), 16 + 8 * ((n + 15) / 16));
    auto dec = open_ok(payload, n);
    ASSERT_TRUE(dec);
    EXPECT_EQ(dec->size(), n);
    for (std::size_t i = 0; i < n; ++i) {
      const Rgb8 g = dec->at(i);
      EXPECT_LE(
          std::abs(g.r - colors[i].r) + std::abs(g.g - colors[i].g) + std::abs(g.b - colors[i].b),
          24)
          << n << " " << i;
    }
  }
}

TEST(Bc1, RegistryOptionsAndCorruption) {
  auto c = find_codec("bc1");
  ASSERT_TRUE(c);
  const std::vector<Rgb8> colors(40, Rgb8{1, 2, 3});
  auto p = encode_colors(colors, "bc1");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->size(), 16u + 3 * 8);
  auto bad = encode_colors(colors, "bc1:fast=1");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidArgument);

  auto err = [&](std::vector<std::uint8_t> q, std::uint64_t n) {
    auto d = (*c)->open(q, n);
    return d ? ErrorCode::kOk : d.error().code;
  };
  EXPECT_EQ(err(*p, 40), ErrorCode::kOk);
  EXPECT_EQ(err(*p, 41), ErrorCode::kCorrupt);
  for (std::size_t cut : {0u, 8u, 15u, 16u, 39u})
    EXPECT_EQ(err(std::vector<std::uint8_t>(p->begin(), p->begin() + cut), 40),
              ErrorCode::kTruncated)
        << cut;
  auto longer = *p;
  longer.push_back(0);
  EXPECT_EQ(err(longer, 40), ErrorCode::kCorrupt);
  auto magic = *p;
  magic[1] ^= 4;
  EXPECT_EQ(err(magic, 40), ErrorCode::kBadMagic);
  // A header claiming a huge count against a short payload is truncation, not an allocation.
  auto huge = *p;
  const std::uint64_t big = ~0ull;
  std::memcpy(huge.data() + 8, &big, 8);
  EXPECT_EQ(err(huge, big), ErrorCode::kTruncated);
}

RC_GTEST_PROP(Bc1, RandomBytesFailCleanlyOrStayInBounds, ()) {
  auto bytes = *rc::gen::container<std::vector<std::uint8_t>>(*rc::gen::inRange(0, 200),
                                                              rc::gen::arbitrary<std::uint8_t>());
  const auto count = *rc::gen::inRange<std::uint64_t>(0, 300);
  if (bytes.size() >= 16 && *rc::gen::arbitrary<bool>()) {
    const std::uint32_t magic = kBc1Magic, version = 1;
    std::memcpy(bytes.data(), &magic, 4);
    std::memcpy(bytes.data() + 4, &version, 4);
    std::memcpy(bytes.data() + 8, &count, 8);
  }
  auto d = bc1_codec().open(bytes, count);
  if (!d) return;
  std::vector<Rgb8> all(count);
  (*d)->decode(0, all);
  for (std::uint64_t i = 0; i < count; ++i) RC_ASSERT((*d)->at(i) == all[i]);
}

}  // namespace
}  // namespace voxdag
