// The bc1 color codec: DXT1-style blocks of 16 consecutive colors, the fixed-rate baseline
// (4 bits per color plus a 16-byte header). Payload layout: docs/codecs.md.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "bc1_codec.hpp"
#include "color/block_stitch.hpp"

namespace voxdag {
namespace {

using bytes::load_le;
using bytes::store_le;

inline int expand5(int v) {
  return (v << 3) | (v >> 2);
}
inline int expand6(int v) {
  return (v << 2) | (v >> 4);
}

struct Palette {
  Rgb8 c[4];
};

// The four colors of a block with endpoints c0, c1 (the decoder's definition).
inline Palette palette(std::uint16_t c0, std::uint16_t c1) {
  const int a[3] = {expand5(c0 >> 11), expand6((c0 >> 5) & 63), expand5(c0 & 31)};
  const int b[3] = {expand5(c1 >> 11), expand6((c1 >> 5) & 63), expand5(c1 & 31)};
  Palette p;
  auto mk = [](int r, int g, int bl) {
    return Rgb8{static_cast<std::uint8_t>(r), static_cast<std::uint8_t>(g),
                static_cast<std::uint8_t>(bl)};
  };
  p.c[0] = mk(a[0], a[1], a[2]);
  p.c[1] = mk(b[0], b[1], b[2]);
  if (c0 > c1) {
    p.c[2] = mk((2 * a[0] + b[0] + 1) / 3, (2 * a[1] + b[1] + 1) / 3, (2 * a[2] + b[2] + 1) / 3);
    p.c[3] = mk((a[0] + 2 * b[0] + 1) / 3, (a[1] + 2 * b[1] + 1) / 3, (a[2] + 2 * b[2] + 1) / 3);
  } else {
    p.c[2] = mk((a[0] + b[0] + 1) / 2, (a[1] + b[1] + 1) / 2, (a[2] + b[2] + 1) / 2);
    p.c[3] = Rgb8{0, 0, 0};
  }
  return p;
}

inline int dist2(Rgb8 a, Rgb8 b) {
  const int dr = int(a.r) - b.r, dg = int(a.g) - b.g, db = int(a.b) - b.b;
  return dr * dr + dg * dg + db * db;
}

struct Encoded {
  std::uint16_t c0 = 0, c1 = 0;
  std::uint32_t indices = 0;
  std::int64_t sse = std::numeric_limits<std::int64_t>::max();
};

// Best indices for endpoints (c0, c1); the mode follows from their order.
Encoded evaluate(const Rgb8* px, int n, std::uint16_t c0, std::uint16_t c1) {
  const Palette p = palette(c0, c1);
  Encoded e{c0, c1, 0, 0};
  for (int i = 0; i < n; ++i) {
    int best = 0, best_d = dist2(px[i], p.c[0]);
    for (int k = 1; k < 4; ++k) {
      const int d = dist2(px[i], p.c[k]);
      if (d < best_d) best_d = d, best = k;
    }
    e.indices |= std::uint32_t(best) << (2 * i);
    e.sse += best_d;
  }
  return e;
}

std::uint16_t pack565(const double c[3]) {
  auto q = [](double v, int levels) {
    return static_cast<int>(std::lround(std::clamp(v, 0.0, 255.0) * levels / 255.0));
  };
  return static_cast<std::uint16_t>(q(c[0], 31) << 11 | q(c[1], 63) << 5 | q(c[2], 31));
}

// Keeps the better of `best` and both orderings (4-color and 3-color mode) of the pair.
void try_pair(const Rgb8* px, int n, std::uint16_t x, std::uint16_t y, Encoded& best) {
  const std::uint16_t hi = std::max(x, y), lo = std::min(x, y);
  for (const Encoded& e : {evaluate(px, n, hi, lo), evaluate(px, n, lo, hi)})
    if (e.sse < best.sse) best = e;
}

// Optimal endpoints for a single 8-bit value on a 5- or 6-bit channel, for the 1/3 point of the
// 4-color mode and for the midpoint of the 3-color mode: {a, b} with decoded value closest to v.
struct SingleTables {
  std::uint8_t third[2][256][2];  // [channel kind 0 = 5 bit, 1 = 6 bit][v] -> {a, b}
  std::uint8_t half[2][256][2];
  SingleTables() {
    for (int kind = 0; kind < 2; ++kind) {
      const int levels = kind == 0 ? 32 : 64;
      for (int v = 0; v < 256; ++v) {
        int bt = 1 << 30, bh = 1 << 30;
        for (int a = 0; a < levels; ++a)
          for (int b = 0; b < levels; ++b) {
            const int ea = kind == 0 ? expand5(a) : expand6(a);
            const int eb = kind == 0 ? expand5(b) : expand6(b);
            const int spread = std::abs(ea - eb);
            const int et = std::abs((2 * ea + eb + 1) / 3 - v) * 1024 + spread;
            const int eh = std::abs((ea + eb + 1) / 2 - v) * 1024 + spread;
            if (et < bt) bt = et, third[kind][v][0] = a, third[kind][v][1] = b;
            if (eh < bh) bh = eh, half[kind][v][0] = a, half[kind][v][1] = b;
          }
      }
    }
  }
};

const SingleTables& single_tables() {
  static const SingleTables t;
  return t;
}

Encoded encode_block(const Rgb8* px, int n) {
  Encoded best;
  double mean[3] = {0, 0, 0};
  for (int i = 0; i < n; ++i) {
    mean[0] += px[i].r;
    mean[1] += px[i].g;
    mean[2] += px[i].b;
  }
  for (double& m : mean) m /= n;
  // 1. Single-color fit of the rounded mean (exact for 565 colors, at most 1 off otherwise).
  {
    const SingleTables& t = single_tables();
    const int v[3] = {static_cast<int>(std::lround(mean[0])),
                      static_cast<int>(std::lround(mean[1])),
                      static_cast<int>(std::lround(mean[2]))};
    for (auto* tab : {&t.third, &t.half}) {
      const auto& tb = *tab;
      const std::uint16_t a =
          static_cast<std::uint16_t>(tb[0][v[0]][0] << 11 | tb[1][v[1]][0] << 5 | tb[0][v[2]][0]);
      const std::uint16_t b =
          static_cast<std::uint16_t>(tb[0][v[0]][1] << 11 | tb[1][v[1]][1] << 5 | tb[0][v[2]][1]);
      try_pair(px, n, a, b, best);
    }
    if (best.sse == 0) return best;
  }
  // 2. Principal axis (power iteration) and the extreme projections.
  double cov[3][3] = {};
  for (int i = 0; i < n; ++i) {
    const double d[3] = {px[i].r - mean[0], px[i].g - mean[1], px[i].b - mean[2]};
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) cov[a][b] += d[a] * d[b];
  }
  double v[3] = {1, 1, 1};
  for (int it = 0; it < 8; ++it) {
    double w[3];
    for (int a = 0; a < 3; ++a) w[a] = cov[a][0] * v[0] + cov[a][1] * v[1] + cov[a][2] * v[2];
    const double norm = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    if (norm < 1e-12) break;
    for (int a = 0; a < 3; ++a) v[a] = w[a] / norm;
  }
  double tmin = 0, tmax = 0;
  for (int i = 0; i < n; ++i) {
    const double t =
        (px[i].r - mean[0]) * v[0] + (px[i].g - mean[1]) * v[1] + (px[i].b - mean[2]) * v[2];
    tmin = std::min(tmin, t);
    tmax = std::max(tmax, t);
  }
  const double ea[3] = {mean[0] + tmin * v[0], mean[1] + tmin * v[1], mean[2] + tmin * v[2]};
  const double eb[3] = {mean[0] + tmax * v[0], mean[1] + tmax * v[1], mean[2] + tmax * v[2]};
  try_pair(px, n, pack565(ea), pack565(eb), best);
  // 3. Refinement: least-squares endpoints for the chosen indices (4-color mode weights),
  //    re-quantized; kept when the error drops. Two rounds.
  for (int round = 0; round < 2 && best.c0 > best.c1; ++round) {
    static constexpr double kT[4] = {0.0, 1.0, 1.0 / 3.0, 2.0 / 3.0};
    double aa = 0, ab = 0, bb = 0, ax[3] = {0, 0, 0}, bx[3] = {0, 0, 0};
    for (int i = 0; i < n; ++i) {
      const double t = kT[(best.indices >> (2 * i)) & 3], s = 1 - t;
      const double x[3] = {double(px[i].r), double(px[i].g), double(px[i].b)};
      aa += s * s;
      ab += s * t;
      bb += t * t;
      for (int k = 0; k < 3; ++k) ax[k] += s * x[k], bx[k] += t * x[k];
    }
    const double det = aa * bb - ab * ab;
    if (std::abs(det) < 1e-9) break;
    double a[3], b[3];
    for (int k = 0; k < 3; ++k) {
      a[k] = (ax[k] * bb - bx[k] * ab) / det;
      b[k] = (bx[k] * aa - ax[k] * ab) / det;
    }
    const std::int64_t before = best.sse;
    try_pair(px, n, pack565(a), pack565(b), best);
    if (best.sse >= before) break;
  }
  return best;
}

constexpr std::uint64_t blocks_of(std::uint64_t count) {
  return count / 16 + (count % 16 != 0);
}

class Bc1Decoder final : public ColorDecoder {
 public:
  Bc1Decoder(std::span<const std::uint8_t> payload, std::uint64_t count)
      : payload_(payload), count_(count) {}
  std::uint64_t size() const override { return count_; }
  std::size_t memory_bytes() const override { return payload_.size(); }

  Rgb8 at(std::uint64_t i) const override {
    const std::uint8_t* b = payload_.data() + kBc1HeaderBytes + (i / 16) * 8;
    const std::uint16_t c0 = load_le<std::uint16_t>(b), c1 = load_le<std::uint16_t>(b + 2);
    const std::uint32_t k = (load_le<std::uint32_t>(b + 4) >> (2 * (i % 16))) & 3;
    return palette(c0, c1).c[k];
  }

  void decode(std::uint64_t first, std::span<Rgb8> out) const override {
    std::uint64_t i = first;
    std::size_t k = 0;
    while (k < out.size()) {
      const std::uint8_t* b = payload_.data() + kBc1HeaderBytes + (i / 16) * 8;
      const Palette p = palette(load_le<std::uint16_t>(b), load_le<std::uint16_t>(b + 2));
      const std::uint32_t idx = load_le<std::uint32_t>(b + 4);
      for (std::uint64_t j = i % 16; j < 16 && k < out.size(); ++j, ++k, ++i)
        out[k] = p.c[(idx >> (2 * j)) & 3];
    }
  }

 private:
  std::span<const std::uint8_t> payload_;  // borrowed
  std::uint64_t count_;
};

// The header of the first standalone payload (its count patched at the end) and the blocks of
// all of them, in order.
class Bc1Stitcher final : public detail::Stitcher {
 public:
  Result<void> open(bool spill, const std::filesystem::path& dir) override {
    return blocks_.open(spill, dir);
  }
  Result<void> add(std::span<const std::uint8_t> part, std::uint64_t) override {
    if (header_.empty()) header_.assign(part.begin(), part.begin() + kBc1HeaderBytes);
    return blocks_.append(part.data() + kBc1HeaderBytes, part.size() - kBc1HeaderBytes);
  }
  Result<void> finish(std::uint64_t count, std::vector<std::uint8_t>& header,
                      std::vector<detail::PayloadSection*>& sections) override {
    header = header_;
    store_le<std::uint64_t>(header.data() + 8, count);
    if (auto r = blocks_.flush(); !r) return r;
    sections = {&blocks_};
    return {};
  }

 private:
  std::vector<std::uint8_t> header_;
  detail::PayloadSection blocks_;
};

class Bc1Codec final : public ColorCodec {
 public:
  std::string_view name() const override { return "bc1"; }
  CodecCapabilities capabilities() const override {
    return {.random_access = true, .streams = true, .lossless = false, .gpu_decodable = true};
  }
  std::size_t encode_bound(std::uint64_t count) const override {
    return kBc1HeaderBytes + blocks_of(count) * 8;
  }
  // Fixed-rate: no knob to search (encode() refuses psnr=).
  std::optional<std::string> psnr_options(double) const override { return std::nullopt; }

  Result<std::size_t> encode(std::span<const Rgb8> colors, std::string_view options,
                             std::span<std::uint8_t> out) const override {
    if (options.starts_with("psnr"))
      return fail(ErrorCode::kInvalidArgument,
                  "bc1 takes no psnr=: it is fixed-rate (4 bits per color, one 565 endpoint pair "
                  "and 2-bit indices per 16 colors), so it has no knob that trades bits for "
                  "quality; use vbr:psnr=, block:psnr=, or auto:psnr= to compare codecs");
    if (!options.empty())
      return fail(ErrorCode::kInvalidArgument,
                  "bc1 takes no options, got '" + std::string(options) + "'");
    const std::size_t need = encode_bound(colors.size());
    if (out.size() < need)
      return fail(ErrorCode::kInvalidArgument, "bc1 output buffer smaller than encode_bound");
    std::uint8_t* o = out.data();
    store_le<std::uint32_t>(o, kBc1Magic);
    store_le<std::uint32_t>(o + 4, kBc1Version);
    store_le<std::uint64_t>(o + 8, colors.size());
    const std::uint64_t blocks = blocks_of(colors.size());
    single_tables();  // built once, before the threads need it
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, blocks, 1024),
                      [&](const tbb::blocked_range<std::uint64_t>& r) {
                        for (std::uint64_t b = r.begin(); b != r.end(); ++b) {
                          const std::uint64_t first = b * 16;
                          const int n =
                              static_cast<int>(std::min<std::uint64_t>(16, colors.size() - first));
                          const Encoded e = encode_block(colors.data() + first, n);
                          std::uint8_t* d = o + kBc1HeaderBytes + b * 8;
                          store_le<std::uint16_t>(d, e.c0);
                          store_le<std::uint16_t>(d + 2, e.c1);
                          store_le<std::uint32_t>(d + 4, e.indices);
                        }
                      });
    return need;
  }

  Result<EncodedPayload> encode_stream(std::shared_ptr<const ColorStream> colors,
                                       std::string_view options,
                                       const StreamEncodeSettings& settings) const override {
    Bc1Stitcher stitcher;
    return detail::encode_blocks_stitched(*this, std::move(colors), options, settings, stitcher);
  }
  // Ranges of whole 16-color blocks encode apart; the root stitches their payloads.
  std::uint64_t range_unit(std::string_view) const override { return 16; }
  Result<EncodedPayload> encode_range(std::shared_ptr<const ColorStream> range, std::uint64_t,
                                      std::uint64_t total, std::string_view options,
                                      const StreamEncodeSettings& settings,
                                      const RangeCollective& collective) const override {
    Bc1Stitcher stitcher;
    return detail::encode_range_stitched(*this, std::move(range), total, options, settings,
                                         collective, stitcher);
  }

  Result<std::unique_ptr<ColorDecoder>> open(std::span<const std::uint8_t> payload,
                                             std::uint64_t count) const override {
    if (payload.size() < kBc1HeaderBytes)
      return fail(ErrorCode::kTruncated, "bc1 payload shorter than its 16-byte header", {},
                  static_cast<std::int64_t>(payload.size()));
    if (load_le<std::uint32_t>(payload.data()) != kBc1Magic)
      return fail(ErrorCode::kBadMagic, "not a bc1 payload (magic)", {}, 0);
    if (load_le<std::uint32_t>(payload.data() + 4) != kBc1Version)
      return fail(ErrorCode::kUnsupported, "unsupported bc1 payload version", {}, 4);
    const std::uint64_t stored = load_le<std::uint64_t>(payload.data() + 8);
    if (stored != count)
      return fail(ErrorCode::kCorrupt,
                  "bc1 payload holds " + std::to_string(stored) + " colors, expected " +
                      std::to_string(count),
                  {}, 8);
    const std::uint64_t blocks = blocks_of(count);
    const std::uint64_t body = payload.size() - kBc1HeaderBytes;
    if (blocks > body / 8)
      return fail(ErrorCode::kTruncated, "bc1 payload ends inside its blocks", {},
                  static_cast<std::int64_t>(payload.size()));
    if (body != blocks * 8)
      return fail(ErrorCode::kCorrupt, "bc1 payload has trailing bytes", {},
                  static_cast<std::int64_t>(kBc1HeaderBytes + blocks * 8));
    return std::unique_ptr<ColorDecoder>(new Bc1Decoder(payload, count));
  }
};

}  // namespace

const ColorCodec& bc1_codec() {
  static const Bc1Codec codec;
  return codec;
}

}  // namespace voxdag
