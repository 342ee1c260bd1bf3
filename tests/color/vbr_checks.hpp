// Checks shared by the vbr payload-version tests (vbr_v2_test.cpp, vbr_v3_test.cpp): encoding a
// stream, random access == sequential == a reference decode, and refused payloads.
#pragma once

#include <algorithm>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include <fmt/format.h>

#include "color/owned_decoder.hpp"
#include "color/vbr/vbr_codec.hpp"
#include "color/vbr_streams.hpp"
#include "voxdag/color_stream.hpp"

namespace voxdag::test {

// `colors` through vbr with `options` (a test failure and an empty payload when refused).
inline std::vector<std::uint8_t> vbr_encode(const std::vector<Rgb8>& colors,
                                            const std::string& options) {
  std::vector<std::uint8_t> out(vbr_codec().encode_bound(colors.size()));
  auto n = vbr_codec().encode(colors, options, out);
  EXPECT_TRUE(n) << n.error().to_string();
  out.resize(n ? *n : 0);
  return out;
}

// Inside a property: at_many() over slots in random order (repeats included, in lists of every
// length up to 40 and one of all the slots) gives ref[slot] for each.
inline void check_at_many(const ColorDecoder& dec, const std::vector<Rgb8>& ref,
                          std::uint32_t seed) {
  const std::size_t n = ref.size();
  std::mt19937 rng(seed ^ 0x9E3779B9u);
  std::vector<std::uint64_t> slots;
  std::vector<Rgb8> out;
  for (std::size_t len = 0; len <= 40 && n > 0; ++len) {
    slots.resize(len);
    for (auto& s : slots) s = rng() % n;
    out.assign(len, Rgb8{1, 2, 3});
    dec.at_many(slots, out);
    for (std::size_t k = 0; k < len; ++k) RC_ASSERT(out[k] == ref[slots[k]]);
  }
  slots.resize(n);
  for (std::size_t i = 0; i < n; ++i) slots[i] = i;
  std::shuffle(slots.begin(), slots.end(), rng);
  out.assign(n, Rgb8{});
  dec.at_many(slots, out);
  for (std::size_t k = 0; k < n; ++k) RC_ASSERT(out[k] == ref[slots[k]]);
}

// Inside a property: the payload opens, and at(), at_many() and decode() (whole, and from 20
// random starts with random lengths) give the reference decode `ref` at every index.
inline void check_vbr_decoders(const std::vector<std::uint8_t>& payload,
                               const std::vector<Rgb8>& ref, std::uint32_t seed) {
  const std::size_t n = ref.size();
  auto dec = open_owned(vbr_codec(), payload, n);
  RC_ASSERT(dec != nullptr);
  std::vector<Rgb8> seq(n);
  dec->decode(0, seq);
  for (std::size_t i = 0; i < n; ++i) {
    RC_ASSERT(dec->at(i) == ref[i]);
    RC_ASSERT(seq[i] == ref[i]);
  }
  check_at_many(*dec.operator->(), ref, seed);
  std::mt19937 rng(seed);
  for (int k = 0; k < 20 && n > 0; ++k) {
    const std::size_t first = rng() % n, len = rng() % (n - first + 1);
    std::vector<Rgb8> part(len);
    dec->decode(first, part);
    for (std::size_t j = 0; j < len; ++j) RC_ASSERT(part[j] == ref[first + j]);
  }
}

// The payload is refused with `code` and an error naming byte `offset`.
inline void expect_refused(const std::vector<std::uint8_t>& p, std::uint64_t count, ErrorCode code,
                           std::int64_t offset) {
  auto d = vbr_codec().open(p, count);
  ASSERT_FALSE(d);
  EXPECT_EQ(d.error().code, code) << d.error().to_string();
  EXPECT_EQ(d.error().offset, offset) << d.error().to_string();
  EXPECT_FALSE(d.error().message.empty());
}

// A generated round-trip case: a structured, smooth or random stream (up to 3000 colors, or
// 16 385 to 40 000, more than two macro blocks), and options for payload `version` with a
// threshold, error=max or rms with a cap, refine, endpoints and (with_luma) luma.
struct BoundCase {
  std::uint32_t seed = 0;
  std::vector<Rgb8> colors;
  std::string options;
  double threshold = 0, cap = 1;
  bool rms = false;
};

inline BoundCase gen_bound_case(int version, bool with_luma) {
  BoundCase c;
  c.seed = *rc::gen::arbitrary<std::uint32_t>();
  const auto n = *rc::gen::inRange(0, 5) == 0 ? *rc::gen::inRange<std::size_t>(16385, 40000)
                                              : *rc::gen::inRange<std::size_t>(0, 3000);
  const int kind = *rc::gen::inRange(0, 3);
  c.colors = kind == 0   ? structured_stream(c.seed, n)
             : kind == 1 ? smooth_stream(c.seed, n)
                         : random_stream(c.seed, n);
  c.threshold = *rc::gen::element(0.0, 0.01, 0.03, 0.05, 0.12, 0.3);
  c.rms = *rc::gen::arbitrary<bool>();
  c.cap = *rc::gen::element(1.0, 2.0, 3.5);
  c.options = fmt::format("version={},threshold={}", version, c.threshold);
  if (c.rms) c.options += fmt::format(",error=rms,cap={}", c.cap);
  if (*rc::gen::arbitrary<bool>()) c.options += ",refine=1";
  if (*rc::gen::arbitrary<bool>())
    c.options += *rc::gen::element<std::string>(",endpoints=inset", ",endpoints=lsq");
  if (with_luma && *rc::gen::arbitrary<bool>()) c.options += ",luma=3";
  return c;
}

// Inside a property: the decoded colors keep the encoder's bound: error=max every color within
// the threshold; error=rms every color within cap·threshold and the whole stream's mean squared
// error within threshold² (each block's is); threshold=0 lossless.
inline void check_within_bound(const BoundCase& c, const std::vector<Rgb8>& decoded) {
  RC_ASSERT(decoded.size() == c.colors.size());
  const double thr = c.threshold;
  double total = 0;
  for (std::size_t i = 0; i < decoded.size(); ++i) {
    const double e = euclid01(decoded[i], c.colors[i]);
    RC_ASSERT(e <= (c.rms ? c.cap * thr : thr) + 1e-9);
    total += e * e;
    if (thr == 0) RC_ASSERT(decoded[i] == c.colors[i]);
  }
  RC_ASSERT(total <= double(decoded.size()) * thr * thr + 1e-9);
}

// Every truncation of `payload` (a prefix, in steps growing with the length) is refused with an
// offset.
inline void expect_truncations_refused(const std::vector<std::uint8_t>& payload,
                                       std::uint64_t count) {
  for (std::size_t len = 0; len < payload.size(); len += 1 + len / 64) {
    const std::vector<std::uint8_t> cut(payload.begin(), payload.begin() + len);
    auto d = vbr_codec().open(cut, count);
    ASSERT_FALSE(d) << "truncated to " << len << " accepted";
    EXPECT_GE(d.error().offset, 0) << d.error().to_string();
  }
}

// Inside a property: `good` with 1 to 7 random bytes changed either is refused (a message and an
// offset) or decodes every index alike through at() and decode() (and, under the sanitizers,
// within bounds).
inline void check_mutated_payload(const std::vector<std::uint8_t>& good, std::uint64_t count) {
  std::vector<std::uint8_t> p = good;
  const auto flips = *rc::gen::inRange(1, 8);
  for (int k = 0; k < flips; ++k) {
    const auto pos = *rc::gen::inRange<std::size_t>(0, p.size());
    p[pos] ^= *rc::gen::inRange<int>(1, 256);
  }
  auto d = vbr_codec().open(p, count);
  if (!d) {
    RC_ASSERT(!d.error().message.empty());
    RC_ASSERT(d.error().offset >= 0);
    return;
  }
  std::vector<Rgb8> all(count);
  (*d)->decode(0, all);
  for (std::uint64_t i = 0; i < count; ++i) RC_ASSERT((*d)->at(i) == all[i]);
  check_at_many(**d, all, static_cast<std::uint32_t>(count));
}

}  // namespace voxdag::test
