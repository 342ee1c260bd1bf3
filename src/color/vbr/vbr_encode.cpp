// The vbr encoder: per macro block, greedy block merging at each bit depth under the error bound
// (docs/codecs.md), then the sections of the payload (vbr_codec.hpp).
#include "vbr_format.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace voxdag::detail::vbr {
namespace {

// The encoder's error of decoded color b for exact color a, in 1/16 squared 8-bit units:
// 16·|Δrgb|² + 3·(luma − 1)·(Δr + 2Δg + Δb)², i.e. 16·(|Δrgb|² + 3·(luma − 1)·ΔY²) with Y the
// YCoCg luma (r + 2g + b)/4. luma = 1 is the paper's RGB distance; a larger luma adds a luma
// penalty, so the RGB distance never exceeds the measured one.
inline int dist2(Rgb8 a, Rgb8 b, int luma) {
  const int dr = int(a.r) - b.r, dg = int(a.g) - b.g, db = int(a.b) - b.b;
  const int dy = dr + 2 * dg + db;
  return 16 * (dr * dr + dg * dg + db * db) + 3 * (luma - 1) * dy * dy;
}

std::uint32_t pack_constant(double r, double g, double b) {
  auto q = [](double v, int levels) {
    return static_cast<std::uint32_t>(std::lround(std::clamp(v, 0.0, 255.0) * levels / 255.0));
  };
  return q(r, 1023) | q(g, 4095) << 10 | q(b, 1023) << 22;
}

// One endpoint quantized to `p`'s bits per channel, r in the top bits, b in the low bits (RGB565
// for v1 and v2).
std::uint64_t pack_end(const double c[3], EndBits p) {
  auto q = [](double v, int bits) {
    const int levels = (1 << bits) - 1;
    return static_cast<std::uint64_t>(std::lround(std::clamp(v, 0.0, 255.0) * levels / 255.0));
  };
  return q(c[0], p.r) << (p.g + p.b) | q(c[1], p.g) << p.b | q(c[2], p.b);
}

// A block's encoder: the colors of one macro block and the error bounds in the units of dist2.
// A block is valid when every color's error is at most cap2 and the block's summed error at
// most its length times mean2 (error=max: cap2 = mean2, the paper's test).
struct BlockFitter {
  const Rgb8* colors;
  std::int64_t cap2;        // largest allowed error of one color (dist2 units)
  std::int64_t mean2;       // largest allowed mean error over a block (dist2 units)
  int luma = 1;             // dist2's luma weight
  bool inset = false;       // also try endpoints inset by half a weight step
  bool lsq = false;         // also try least-squares endpoints for the extreme fit's weights
  bool mean_first = false;  // constant fits try the mean before the box center (error=rms)
  EndBits prec;             // endpoint precision (RGB565 but in version 3)

  Ends ends(std::uint64_t word) const { return unpack_ends(word, prec); }
  std::uint64_t pack_ends(const double a[3], const double b[3]) const {
    return pack_end(a, prec) | pack_end(b, prec) << prec.one();
  }

  int dist(Rgb8 a, Rgb8 b) const { return dist2(a, b, luma); }

  // A block mode: 0 constant, 1..4 one weight of that width per color, 5..7 (version 3) one
  // weight of width mode − 4 per pair of colors.
  static int mode_bpw(int mode) { return mode <= 4 ? mode : mode - 4; }
  static bool mode_pairs(int mode) { return mode > 4; }

  // A block of `len` colors with summed error `sum` whose colors are all within cap2.
  bool sum_ok(std::uint32_t len, std::int64_t sum) const {
    return sum <= std::int64_t(len) * mean2;
  }

  // Summed error of [s, e) under `word` in `mode` (0 = constant); *valid: all within cap2.
  std::int64_t sse(std::uint32_t s, std::uint32_t e, int mode, std::uint64_t word,
                   bool* valid) const {
    std::int64_t sum = 0;
    *valid = true;
    if (mode == 0) {
      const Rgb8 c = unpack_constant(static_cast<std::uint32_t>(word));
      for (std::uint32_t i = s; i < e; ++i) {
        const int d = dist(colors[i], c);
        *valid = *valid && d <= cap2;
        sum += d;
      }
      return sum;
    }
    weigh(s, e, mode, ends(word), [&](std::uint32_t, std::uint32_t, int d) {
      *valid = *valid && d <= cap2;
      sum += d;
      return true;
    });
    return sum;
  }

  // Calls on(i, w, err) for every color i of [s, e) with its weight w and error err, in order;
  // stops (false) when on returns false. Weighted modes 1..4 give each color its best weight at
  // that width; pair modes 5..7 (width mode − 4) give each pair of colors (i, i + 1) with
  // (i − s) even one weight, the best for both (a last unpaired color its own best).
  template <class On>
  bool weigh(std::uint32_t s, std::uint32_t e, int mode, const Ends& en, On&& on) const {
    const int bpw = mode_bpw(mode);
    int d = 0, d1 = 0;
    if (!mode_pairs(mode)) {
      for (std::uint32_t i = s; i < e; ++i) {
        const std::uint32_t w = best_weight(en, colors[i], bpw, &d);
        if (!on(i, w, d)) return false;
      }
      return true;
    }
    for (std::uint32_t i = s; i < e; i += 2) {
      if (i + 1 == e) {
        const std::uint32_t w = best_weight(en, colors[i], bpw, &d);
        return on(i, w, d);
      }
      const std::uint32_t w = pair_weight(en, colors[i], colors[i + 1], bpw, &d, &d1);
      if (!on(i, w, d) || !on(i + 1, w, d1)) return false;
    }
    return true;
  }

  // refine=1: the block's word moved towards the least-squares optimum while every color stays
  // within the bound. Constant: the mean on the 10-12-10 grid. Weighted: for the current weights,
  // the endpoints minimizing the squared error (2x2 normal equations per channel), quantized to
  // RGB565, weights recomputed; kept only when valid and strictly better; at most 3 rounds.
  std::uint64_t refine(std::uint32_t s, std::uint32_t e, int mode, std::uint64_t word) const {
    bool valid = true;
    std::int64_t best = sse(s, e, mode, word, &valid);
    if (mode == 0) {
      double sum[3] = {0, 0, 0};
      for (std::uint32_t i = s; i < e; ++i) {
        sum[0] += colors[i].r;
        sum[1] += colors[i].g;
        sum[2] += colors[i].b;
      }
      const double n = e - s;
      const std::uint64_t cand = pack_constant(sum[0] / n, sum[1] / n, sum[2] / n);
      if (cand != word && sse(s, e, 0, cand, &valid) < best && valid) return cand;
      return word;
    }
    const double m = double((1u << mode_bpw(mode)) - 1);
    for (int round = 0; round < 3; ++round) {
      const Ends en = ends(word);
      double s00 = 0, s01 = 0, s11 = 0, r0[3] = {0, 0, 0}, r1[3] = {0, 0, 0};
      weigh(s, e, mode, en, [&](std::uint32_t i, std::uint32_t w, int) {
        const double t = w / m, u = 1 - t;
        const double c[3] = {double(colors[i].r), double(colors[i].g), double(colors[i].b)};
        s00 += u * u;
        s01 += u * t;
        s11 += t * t;
        for (int k = 0; k < 3; ++k) {
          r0[k] += u * c[k];
          r1[k] += t * c[k];
        }
        return true;
      });
      const double det = s00 * s11 - s01 * s01;
      if (std::abs(det) < 1e-9) break;
      double a[3], b[3];
      for (int k = 0; k < 3; ++k) {
        a[k] = (s11 * r0[k] - s01 * r1[k]) / det;
        b[k] = (s00 * r1[k] - s01 * r0[k]) / det;
      }
      const std::uint64_t cand = pack_ends(a, b);
      if (cand == word) break;
      const std::int64_t err = sse(s, e, mode, cand, &valid);
      if (!valid || err >= best) break;
      best = err;
      word = cand;
    }
    return word;
  }

  // Best weight of color c for endpoints e: the projection rounded, then w−1, w, w+1.
  std::uint32_t best_weight(const Ends& e, Rgb8 c, int bpw, int* err2) const {
    const std::uint32_t m = (1u << bpw) - 1;
    const int d0 = e.b[0] - e.a[0], d1 = e.b[1] - e.a[1], d2 = e.b[2] - e.a[2];
    const int dd = d0 * d0 + d1 * d1 + d2 * d2;
    std::int64_t w0 = 0;
    if (dd > 0) {
      const int t = (int(c.r) - e.a[0]) * d0 + (int(c.g) - e.a[1]) * d1 + (int(c.b) - e.a[2]) * d2;
      w0 = std::llround(static_cast<double>(t) * m / dd);
      w0 = std::clamp<std::int64_t>(w0, 0, m);
    }
    std::uint32_t best = static_cast<std::uint32_t>(w0);
    int best_err = std::numeric_limits<int>::max();
    for (std::int64_t w = w0 - 1; w <= w0 + 1; ++w) {
      if (w < 0 || w > std::int64_t(m)) continue;
      const int err = dist(c, lerp(e, static_cast<std::uint32_t>(w), bpw));
      if (err < best_err) {
        best_err = err;
        best = static_cast<std::uint32_t>(w);
      }
    }
    *err2 = best_err;
    return best;
  }

  // Best shared weight of colors c0 and c1 for endpoints e: the projection of their mean rounded,
  // then w−1, w, w+1 by the summed error; *err0, *err1 the colors' errors.
  std::uint32_t pair_weight(const Ends& e, Rgb8 c0, Rgb8 c1, int bpw, int* err0, int* err1) const {
    const std::uint32_t m = (1u << bpw) - 1;
    const int d0 = e.b[0] - e.a[0], d1 = e.b[1] - e.a[1], d2 = e.b[2] - e.a[2];
    const int dd = d0 * d0 + d1 * d1 + d2 * d2;
    std::int64_t w0 = 0;
    if (dd > 0) {
      const int t = (int(c0.r) + c1.r - 2 * e.a[0]) * d0 + (int(c0.g) + c1.g - 2 * e.a[1]) * d1 +
                    (int(c0.b) + c1.b - 2 * e.a[2]) * d2;
      w0 = std::llround(static_cast<double>(t) * m / (2.0 * dd));
      w0 = std::clamp<std::int64_t>(w0, 0, m);
    }
    std::uint32_t best = static_cast<std::uint32_t>(w0);
    int best_err = std::numeric_limits<int>::max();
    for (std::int64_t w = w0 - 1; w <= w0 + 1; ++w) {
      if (w < 0 || w > std::int64_t(m)) continue;
      const Rgb8 v = lerp(e, static_cast<std::uint32_t>(w), bpw);
      const int a = dist(c0, v), b = dist(c1, v);
      if (a + b < best_err) {
        best_err = a + b;
        best = static_cast<std::uint32_t>(w);
        *err0 = a;
        *err1 = b;
      }
    }
    return best;
  }

  // True when every color of [s, e), the colors of a block starting at b0, is within cap2 under
  // `word` in `mode` (0 = constant); adds the colors' summed error to *sum, which holds the
  // error of [b0, s) under `word`. Stops at the first color past cap2. In a pair mode, when
  // (s − b0) is odd, color s − 1 is paired with s: its single error leaves *sum and the pair's
  // enters it.
  bool check_part(std::uint32_t b0, std::uint32_t s, std::uint32_t e, int mode, std::uint64_t word,
                  std::int64_t* sum) const {
    if (mode == 0) {
      const Rgb8 c = unpack_constant(static_cast<std::uint32_t>(word));
      for (std::uint32_t i = s; i < e; ++i) {
        const int d = dist(colors[i], c);
        if (d > cap2) return false;
        *sum += d;
      }
      return true;
    }
    const Ends en = ends(word);
    if (mode_pairs(mode) && ((s - b0) & 1)) {
      int single = 0;
      best_weight(en, colors[s - 1], mode_bpw(mode), &single);
      *sum -= single;
      --s;
    }
    return weigh(s, e, mode, en, [&](std::uint32_t, std::uint32_t, int d) {
      if (d > cap2) return false;
      *sum += d;
      return true;
    });
  }

  // True (and *sum, the block's summed error) when the block [s, e) is valid under `word`.
  bool check(std::uint32_t s, std::uint32_t e, int mode, std::uint64_t word,
             std::int64_t* sum) const {
    *sum = 0;
    return check_part(s, s, e, mode, word, sum) && sum_ok(e - s, *sum);
  }

  // A fresh fit of [s, e) in `mode`; true, *word and its summed error *err when it is valid.
  bool fit(std::uint32_t s, std::uint32_t e, int mode, std::uint64_t* word,
           std::int64_t* err) const {
    const int bpw = mode_bpw(mode);
    int lo[3] = {255, 255, 255}, hi[3] = {0, 0, 0};
    double sum[3] = {0, 0, 0};
    for (std::uint32_t i = s; i < e; ++i) {
      const int c[3] = {colors[i].r, colors[i].g, colors[i].b};
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], c[k]);
        hi[k] = std::max(hi[k], c[k]);
        sum[k] += c[k];
      }
    }
    const double n = e - s;
    const double mean[3] = {sum[0] / n, sum[1] / n, sum[2] / n};
    if (bpw == 0) {
      // Two colors whose distance exceeds twice the bound (a channel range alone suffices:
      // dist2 is at least 16 times the squared RGB distance) cannot both lie within the bound
      // of one color.
      for (int k = 0; k < 3; ++k)
        if (16 * std::int64_t(hi[k] - lo[k]) * (hi[k] - lo[k]) > 4 * cap2) return false;
      const std::uint32_t box =
          pack_constant((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, (lo[2] + hi[2]) / 2.0);
      const std::uint32_t avg = pack_constant(mean[0], mean[1], mean[2]);
      const std::uint32_t first = mean_first ? avg : box, second = mean_first ? box : avg;
      if (check(s, e, 0, first, err)) return *word = first, true;
      if (second != first && check(s, e, 0, second, err)) return *word = second, true;
      return false;
    }
    // Covariance and its principal axis by power iteration.
    double cov[3][3] = {};
    for (std::uint32_t i = s; i < e; ++i) {
      const double d[3] = {colors[i].r - mean[0], colors[i].g - mean[1], colors[i].b - mean[2]};
      for (int a = 0; a < 3; ++a)
        for (int b = a; b < 3; ++b) cov[a][b] += d[a] * d[b];
    }
    cov[1][0] = cov[0][1];
    cov[2][0] = cov[0][2];
    cov[2][1] = cov[1][2];
    int col = 0;
    for (int k = 1; k < 3; ++k)
      if (cov[k][k] > cov[col][col]) col = k;
    double v[3] = {cov[0][col], cov[1][col], cov[2][col]};
    double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (norm < 1e-12) {
      v[0] = v[1] = v[2] = 1.0 / std::sqrt(3.0);
    } else {
      for (double& x : v) x /= norm;
      for (int it = 0; it < 8; ++it) {
        double w[3];
        for (int a = 0; a < 3; ++a) w[a] = cov[a][0] * v[0] + cov[a][1] * v[1] + cov[a][2] * v[2];
        norm = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
        if (norm < 1e-12) break;
        for (int a = 0; a < 3; ++a) v[a] = w[a] / norm;
      }
    }
    double tmin = 0, tmax = 0;
    for (std::uint32_t i = s; i < e; ++i) {
      const double t = (colors[i].r - mean[0]) * v[0] + (colors[i].g - mean[1]) * v[1] +
                       (colors[i].b - mean[2]) * v[2];
      tmin = std::min(tmin, t);
      tmax = std::max(tmax, t);
    }
    auto try_ends = [&](double t0, double t1) {
      const double a[3] = {mean[0] + t0 * v[0], mean[1] + t0 * v[1], mean[2] + t0 * v[2]};
      const double b[3] = {mean[0] + t1 * v[0], mean[1] + t1 * v[1], mean[2] + t1 * v[2]};
      const std::uint64_t w = pack_ends(a, b);
      if (!check(s, e, mode, w, err)) return false;
      *word = w;
      return true;
    };
    if (try_ends(tmin, tmax)) return true;
    if (inset) {
      const double step = (tmax - tmin) / (2.0 * double(1u << bpw));
      if (try_ends(tmin + step, tmax - step)) return true;
    }
    if (lsq) {
      const double a[3] = {mean[0] + tmin * v[0], mean[1] + tmin * v[1], mean[2] + tmin * v[2]};
      const double b[3] = {mean[0] + tmax * v[0], mean[1] + tmax * v[1], mean[2] + tmax * v[2]};
      const std::uint64_t start = pack_ends(a, b);
      const std::uint64_t w = refine(s, e, mode, start);
      if (w != start && check(s, e, mode, w, err)) return *word = w, true;
    }
    return false;
  }
};

struct Candidate {
  std::uint32_t start = 0, len = 0;
  std::uint64_t word = 0;
  bool valid = false;
};

// Greedy merging in `mode` of the blocks starting at `starts` (which tile [0, n)) into blocks of
// at most max_len colors.
std::vector<Candidate> merge_pass(const BlockFitter& f, const std::vector<std::uint32_t>& starts,
                                  std::uint32_t n, int bpw, std::uint32_t max_len) {
  std::vector<Candidate> out;
  out.reserve(starts.size());
  const std::size_t nb = starts.size();
  auto end_of = [&](std::size_t j) { return j + 1 < nb ? starts[j + 1] : n; };
  std::size_t i = 0;
  while (i < nb) {
    Candidate c;
    c.start = starts[i];
    std::uint32_t e = end_of(i);
    std::int64_t sum = 0;  // the block's summed error under c.word (when valid)
    c.valid = f.fit(c.start, e, bpw, &c.word, &sum);
    std::size_t j = i + 1;
    while (j < nb) {
      const std::uint32_t e2 = end_of(j);
      if (e2 - c.start > max_len) break;
      std::int64_t grown = sum;
      if (c.valid && f.check_part(c.start, e, e2, bpw, c.word, &grown) &&
          f.sum_ok(e2 - c.start, grown)) {
        sum = grown;
        e = e2;
        ++j;
        continue;
      }
      std::uint64_t w = 0;
      if (f.fit(c.start, e2, bpw, &w, &grown)) {
        c.word = w;
        c.valid = true;
        sum = grown;
        e = e2;
        ++j;
        continue;
      }
      break;
    }
    c.len = e - c.start;
    out.push_back(c);
    i = j;
  }
  return out;
}

// One block of the chosen cut: colors [start, start + len) of its macro block, its weight width
// (0 = constant) and its color word (constant: 10-12-10; weighted: two RGB565 endpoints), after
// refine.
struct Chosen {
  std::uint32_t start = 0, len = 0;
  std::uint64_t word = 0;
  int bpw = 0;  // the block's mode (BlockFitter::mode_bpw): 0 constant, 1..4, pairs 5..7
};

constexpr int kModes = 8;  // 0 constant, 1..4 weights per color, 5..7 weights per pair (v3)

// The bits a block of `mode` costs in each payload version (docs/codecs.md): v1 a 32-bit header
// and a 32-bit color word; v2 a 16-bit shape, an eighth of a 32-bit record offset, a 24-bit
// constant or 32 bits of endpoints; v3 an eighth of a 128-bit group header and of a 16-bit group
// start, a 24-bit constant or 36 bits of endpoints. All plus the weights.
std::uint64_t block_bits(int version, int mode, std::uint32_t len) {
  const int bpw = BlockFitter::mode_bpw(mode);
  if (version == 3)
    return mode == 0 ? 18 + 24 : 18 + 2 * kVbr3EndBits + std::uint64_t(bpw) * v3_weights(mode, len);
  const std::uint64_t fixed = version == 1 ? 64 : mode == 0 ? 16 + 4 + 24 : 16 + 4 + 32;
  return fixed + std::uint64_t(bpw) * len;
}

// The weight widths a version-2 macro block may use besides constant blocks: three of 1..4.
constexpr std::array<std::array<int, 3>, 4> kV2Tables = {
    {{1, 2, 3}, {1, 2, 4}, {1, 3, 4}, {2, 3, 4}}};

// Cheapest cut of [0, n) into valid candidates of `passes` whose modes `allowed` admits
// (constant blocks always: a one-color constant block is valid at every threshold); *bits its
// cost. The cut in block order.
std::vector<std::pair<int, const Candidate*>> cheapest_cut(
    const std::vector<Candidate> (&passes)[kModes], const std::vector<std::int32_t> (&at)[kModes],
    std::uint32_t n, int version, const bool (&allowed)[kModes], std::uint64_t* bits) {
  constexpr std::uint64_t kInf = std::numeric_limits<std::uint64_t>::max();
  std::vector<std::uint64_t> best(n + 1, kInf);
  std::vector<std::pair<std::int8_t, std::int32_t>> choice(n + 1, {-1, -1});
  best[0] = 0;
  for (std::uint32_t p = 0; p < n; ++p) {
    if (best[p] == kInf) continue;
    for (int k = 0; k < kModes; ++k) {
      if (!allowed[k]) continue;
      const std::int32_t c = at[k][p];
      if (c < 0) continue;
      const Candidate& cd = passes[k][c];
      const std::uint64_t cost = best[p] + block_bits(version, k, cd.len);
      if (cost < best[p + cd.len]) {
        best[p + cd.len] = cost;
        choice[p + cd.len] = {static_cast<std::int8_t>(k), c};
      }
    }
  }
  std::vector<std::pair<int, const Candidate*>> chosen;
  for (std::uint32_t p = n; p > 0;) {
    const auto [k, c] = choice[p];
    const Candidate* cd = &passes[k][c];
    chosen.emplace_back(k, cd);
    p = cd->start;
  }
  std::reverse(chosen.begin(), chosen.end());
  *bits = best[n];
  return chosen;
}

// The blocks of one macro block of n colors: merge passes at every width (each from the previous
// width's blocks; v3 also the pair modes, each from the blocks that its width's pass starts
// from, and blocks of at most 1024 colors), then the cheapest cut for `version` (v2: under the
// best of the four width tables, *table its index), then refine.
std::vector<Chosen> encode_macro(std::uint32_t n, const BlockFitter& f, bool refine, int version,
                                 int* table) {
  std::vector<Candidate> passes[kModes];
  const int modes = version == 3 ? kModes : 5;
  const std::uint32_t max_len = version == 3 ? kVbr3MaxBlock : kVbrMacroSize;
  std::vector<std::uint32_t> starts(n), seeds[5];
  for (std::uint32_t i = 0; i < n; ++i) starts[i] = i;
  for (int bpw = 0; bpw <= 4; ++bpw) {
    if (version == 3) seeds[bpw] = starts;
    passes[bpw] = merge_pass(f, starts, n, bpw, max_len);
    starts.clear();
    for (const Candidate& c : passes[bpw]) starts.push_back(c.start);
  }
  for (int k = 5; k < modes; ++k) passes[k] = merge_pass(f, seeds[k - 4], n, k, max_len);
  std::vector<std::int32_t> at[kModes];
  for (int k = 0; k < modes; ++k) {
    at[k].assign(n, -1);
    for (std::size_t c = 0; c < passes[k].size(); ++c)
      if (passes[k][c].valid) at[k][passes[k][c].start] = static_cast<std::int32_t>(c);
  }
  std::vector<std::pair<int, const Candidate*>> cut;
  std::uint64_t bits = 0;
  *table = 0;
  if (version != 2) {
    bool all[kModes] = {};
    for (int k = 0; k < modes; ++k) all[k] = true;
    cut = cheapest_cut(passes, at, n, version, all, &bits);
  } else {
    std::uint64_t best = std::numeric_limits<std::uint64_t>::max();
    for (int t = 0; t < 4; ++t) {
      bool allowed[kModes] = {true};
      for (int w : kV2Tables[t]) allowed[w] = true;
      auto c = cheapest_cut(passes, at, n, 2, allowed, &bits);
      if (bits < best) {
        best = bits;
        cut = std::move(c);
        *table = t;
      }
    }
  }
  std::vector<Chosen> out;
  out.reserve(cut.size());
  for (const auto& [mode, cd] : cut)
    out.push_back({cd->start, cd->len,
                   refine ? f.refine(cd->start, cd->start + cd->len, mode, cd->word) : cd->word,
                   mode});
  return out;
}

// ---- version 1 sections ------------------------------------------------------------------------

struct MacroOut {
  std::vector<std::uint32_t> headers, colors;
  std::vector<std::uint8_t> weights;  // one weight per entry, packed later
  std::vector<std::uint8_t> widths;   // bits of each weight
  std::uint64_t weight_bits = 0;
};

// The version-1 block headers, colors and weights of a macro block's chosen blocks.
void pack_v1(const BlockFitter& f, const std::vector<Chosen>& blocks, MacroOut& out) {
  for (const Chosen& cd : blocks) {
    // A weight offset that would not fit in 16 bits (0xFFFF is the constant marker) cannot occur
    // with at most 4·16384 weight bits unless a 1-color 1-bit block ends the macro block; should
    // any block start past it, its colors are split into exact 1-color constant blocks.
    if (cd.bpw == 0 || out.weight_bits >= kVbrConstantOffset) {
      if (cd.bpw == 0) {
        out.headers.push_back(cd.start | kVbrConstantOffset << 16);
        out.colors.push_back(cd.word);
      } else {
        for (std::uint32_t i = cd.start; i < cd.start + cd.len; ++i) {
          out.headers.push_back(i | kVbrConstantOffset << 16);
          out.colors.push_back(pack_constant(f.colors[i].r, f.colors[i].g, f.colors[i].b));
        }
      }
      continue;
    }
    out.headers.push_back(cd.start | std::uint32_t(cd.bpw - 1) << 14 |
                          static_cast<std::uint32_t>(out.weight_bits) << 16);
    out.colors.push_back(static_cast<std::uint32_t>(cd.word));
    const Ends e = f.ends(cd.word);
    int err = 0;
    for (std::uint32_t i = cd.start; i < cd.start + cd.len; ++i) {
      out.weights.push_back(static_cast<std::uint8_t>(f.best_weight(e, f.colors[i], cd.bpw, &err)));
      out.widths.push_back(static_cast<std::uint8_t>(cd.bpw));
    }
    out.weight_bits += std::uint64_t(cd.bpw) * cd.len;
  }
}

// The bytes of the version-1 payload of `parts`: header, macro headers, block headers and colors,
// weights and their padding.
std::size_t v1_size(const std::vector<MacroOut>& parts) {
  std::uint64_t blocks = 0, bits = 0;
  for (const MacroOut& p : parts) {
    blocks += p.headers.size();
    bits += p.weight_bits;
  }
  return kVbrHeaderBytes + parts.size() * 16 + blocks * 8 + (bits + 7) / 8 + kVbrWeightPadding;
}

// Writes the version-1 payload of `parts` into o, which holds v1_size(parts) bytes.
void write_v1(std::uint64_t count, const VbrOptions& opt, const std::vector<MacroOut>& parts,
              std::span<std::uint8_t> out) {
  std::uint8_t* o = out.data();
  const std::uint64_t macros = parts.size();
  std::uint64_t blocks = 0, bits = 0;
  for (const MacroOut& p : parts) {
    blocks += p.headers.size();
    bits += p.weight_bits;
  }
  store_le<std::uint32_t>(o, kVbrMagic);
  store_le<std::uint32_t>(o + 4, kVbrVersion);
  store_le<std::uint64_t>(o + 8, count);
  store_le<std::uint64_t>(o + 16, blocks);
  store_le<std::uint64_t>(o + 24, bits);
  store_le<std::uint32_t>(o + 32, static_cast<std::uint32_t>(std::lround(opt.threshold * 1e6)));
  store_le<std::uint32_t>(o + 36, 0);
  std::uint8_t* mh = o + kVbrHeaderBytes;
  std::uint8_t* hd = mh + macros * 16;
  std::uint8_t* cl = hd + blocks * 4;
  std::uint8_t* wt = cl + blocks * 4;
  const std::size_t weight_bytes = (bits + 7) / 8 + kVbrWeightPadding;
  std::memset(wt, 0, weight_bytes);
  std::uint64_t b = 0, bit = 0;
  for (std::uint64_t m = 0; m < macros; ++m) {
    const MacroOut& p = parts[m];
    store_le<std::uint64_t>(mh + m * 16, b);
    store_le<std::uint64_t>(mh + m * 16 + 8, bit);
    for (std::size_t k = 0; k < p.headers.size(); ++k, ++b) {
      store_le<std::uint32_t>(hd + b * 4, p.headers[k]);
      store_le<std::uint32_t>(cl + b * 4, p.colors[k]);
    }
    for (std::size_t k = 0; k < p.weights.size(); ++k) {
      wt[bit >> 3] |= static_cast<std::uint8_t>(p.weights[k] << (bit & 7));
      if ((bit & 7) + p.widths[k] > 8)
        wt[(bit >> 3) + 1] |= static_cast<std::uint8_t>(p.weights[k] >> (8 - (bit & 7)));
      bit += p.widths[k];
    }
  }
}

// ---- version 2 chunks --------------------------------------------------------------------------

// Appends `n` (<= 32) bits of v to a little-endian bit stream.
struct BitWriter {
  std::vector<std::uint8_t> bytes;
  std::uint64_t bits = 0;
  void put(std::uint64_t v, int n) {
    for (int k = 0; k < n; ++k, ++bits) {
      if ((bits & 7) == 0) bytes.push_back(0);
      bytes.back() |= static_cast<std::uint8_t>(((v >> k) & 1) << (bits & 7));
    }
  }
};

// The version-2 chunk of a macro block (docs/codecs.md): count, width table, shapes, record
// offsets, records, zero padding to 8 bytes.
std::vector<std::uint8_t> pack_v2(const BlockFitter& f, const std::vector<Chosen>& blocks,
                                  int table) {
  const auto& widths = kV2Tables[table];
  auto code_of = [&](int bpw) {
    for (int c = 0; c < 3; ++c)
      if (widths[c] == bpw) return c + 1;
    return 0;
  };
  const std::size_t nb = blocks.size();
  std::vector<std::uint8_t> chunk(v2_records_at(nb), 0);
  store_le<std::uint16_t>(chunk.data(), static_cast<std::uint16_t>(nb));
  store_le<std::uint16_t>(chunk.data() + 2,
                          static_cast<std::uint16_t>(widths[0] | widths[1] << 4 | widths[2] << 8));
  BitWriter rec;
  const std::size_t groups_at = v2_groups_at(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    const Chosen& cd = blocks[b];
    store_le<std::uint16_t>(chunk.data() + 4 + 2 * b,
                            static_cast<std::uint16_t>(cd.start | code_of(cd.bpw) << 14));
    if (b % kVbr2GroupBlocks == 0)
      store_le<std::uint32_t>(chunk.data() + groups_at + 4 * (b / kVbr2GroupBlocks),
                              static_cast<std::uint32_t>(rec.bits));
    if (cd.bpw == 0) {
      const Rgb8 c = unpack_constant(static_cast<std::uint32_t>(cd.word));
      rec.put(c.r | c.g << 8 | c.b << 16, 24);
      continue;
    }
    rec.put(static_cast<std::uint32_t>(cd.word), 32);
    const Ends e = f.ends(cd.word);
    int err = 0;
    for (std::uint32_t i = cd.start; i < cd.start + cd.len; ++i)
      rec.put(f.best_weight(e, f.colors[i], cd.bpw, &err), cd.bpw);
  }
  chunk.insert(chunk.end(), rec.bytes.begin(), rec.bytes.end());
  chunk.resize((chunk.size() + 7) / 8 * 8, 0);
  return chunk;
}

// The version-3 chunk of a macro block (docs/codecs.md): count, group starts, group headers,
// records, zero padding to 8 bytes.
std::vector<std::uint8_t> pack_v3(const BlockFitter& f, const std::vector<Chosen>& blocks) {
  const std::size_t nb = blocks.size();
  std::vector<std::uint8_t> chunk(v3_records_at(nb), 0);
  store_le<std::uint16_t>(chunk.data(), static_cast<std::uint16_t>(nb));
  BitWriter rec;
  const std::size_t headers_at = v3_headers_at(nb);
  u128 header = 0;
  for (std::size_t b = 0; b < nb; ++b) {
    const Chosen& cd = blocks[b];
    const std::size_t g = b / kVbr3GroupBlocks, k = b % kVbr3GroupBlocks;
    if (k == 0) {
      store_le<std::uint16_t>(chunk.data() + 4 + 2 * g, static_cast<std::uint16_t>(cd.start));
      header = rec.bits;
    }
    header |= u128(static_cast<std::uint32_t>(cd.bpw) | (cd.len - 1) << 3) << (20 + 13 * k);
    if (k + 1 == kVbr3GroupBlocks || b + 1 == nb) {
      store_le<std::uint64_t>(chunk.data() + headers_at + 16 * g,
                              static_cast<std::uint64_t>(header));
      store_le<std::uint64_t>(chunk.data() + headers_at + 16 * g + 8,
                              static_cast<std::uint64_t>(header >> 64));
    }
    if (cd.bpw == 0) {
      const Rgb8 c = unpack_constant(static_cast<std::uint32_t>(cd.word));
      rec.put(c.r | c.g << 8 | c.b << 16, 24);
      continue;
    }
    rec.put(cd.word, 2 * kVbr3EndBits);
    const int bpw = kVbr3Width[cd.bpw];
    f.weigh(cd.start, cd.start + cd.len, cd.bpw, f.ends(cd.word),
            [&](std::uint32_t i, std::uint32_t w, int) {
              if (((i - cd.start) & kVbr3Shift[cd.bpw]) == 0) rec.put(w, bpw);
              return true;
            });
  }
  chunk.insert(chunk.end(), rec.bytes.begin(), rec.bytes.end());
  chunk.resize((chunk.size() + 7) / 8 * 8, 0);
  return chunk;
}

// The bytes of the version-2 or -3 payload of `chunks`: header, directory, chunks, padding.
std::size_t chunked_size(const std::vector<std::vector<std::uint8_t>>& chunks) {
  std::size_t at = kVbr2HeaderBytes + 8 * chunks.size();
  for (const auto& c : chunks) at += c.size();
  return at + kVbrWeightPadding;
}

// Writes the header, chunk directory, chunks and final padding of a version-2 or -3 payload into
// out, which holds chunked_size(chunks) bytes.
void write_chunks(std::uint64_t count, const VbrOptions& opt,
                  const std::vector<std::vector<std::uint8_t>>& chunks,
                  std::span<std::uint8_t> out) {
  std::uint8_t* o = out.data();
  const std::uint64_t macros = chunks.size();
  store_le<std::uint32_t>(o, kVbrMagic);
  store_le<std::uint32_t>(o + 4, static_cast<std::uint32_t>(opt.version));
  store_le<std::uint64_t>(o + 8, count);
  store_le<std::uint32_t>(o + 16, static_cast<std::uint32_t>(std::lround(opt.threshold * 1e6)));
  store_le<std::uint32_t>(o + 20, 0);
  std::uint64_t blocks = 0;
  for (const auto& c : chunks) blocks += load_le<std::uint16_t>(c.data());
  store_le<std::uint64_t>(o + 24, blocks);
  std::uint64_t at = kVbr2HeaderBytes + 8 * macros;
  for (std::uint64_t m = 0; m < macros; ++m) {
    store_le<std::uint64_t>(o + kVbr2HeaderBytes + 8 * m, at);
    std::memcpy(o + at, chunks[m].data(), chunks[m].size());  // a chunk is never empty
    at += chunks[m].size();
  }
  std::memset(o + at, 0, kVbrWeightPadding);
}

}  // namespace

Result<std::size_t> encode(std::span<const Rgb8> colors, const VbrOptions& opt,
                           std::span<std::uint8_t> out) {
  const std::uint64_t count = colors.size();
  const std::uint64_t macros = count / kVbrMacroSize + (count % kVbrMacroSize != 0);
  // Squared bounds in 8-bit units (the tiny slack absorbs rounding of thr·255 only), in dist2's
  // units (×16). error=rms: each color within cap·threshold, each block's mean within threshold².
  auto bound2 = [](double t) {
    const double lim = t * 255.0;
    return 16 * static_cast<std::int64_t>(std::floor(lim * lim + 1e-9));
  };
  const std::int64_t mean2 = bound2(opt.threshold);
  const std::int64_t cap2 = opt.rms_error ? bound2(opt.threshold * opt.cap) : mean2;
  std::vector<MacroOut> parts(opt.version == 1 ? macros : 0);
  std::vector<std::vector<std::uint8_t>> chunks(opt.version == 1 ? 0 : macros);
  tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, macros, 1),
                    [&](const tbb::blocked_range<std::uint64_t>& r) {
                      for (std::uint64_t m = r.begin(); m != r.end(); ++m) {
                        const BlockFitter f{.colors = colors.data() + m * kVbrMacroSize,
                                            .cap2 = cap2,
                                            .mean2 = mean2,
                                            .luma = opt.luma,
                                            .inset = opt.inset_endpoints,
                                            .lsq = opt.lsq_endpoints,
                                            .mean_first = opt.rms_error,
                                            .prec = opt.version == 3 ? kVbr3Ends : EndBits{}};
                        int table = 0;
                        const auto blocks =
                            encode_macro(static_cast<std::uint32_t>(macro_size(count, m)), f,
                                         opt.refine, opt.version, &table);
                        if (opt.version == 1)
                          pack_v1(f, blocks, parts[m]);
                        else if (opt.version == 2)
                          chunks[m] = pack_v2(f, blocks, table);
                        else
                          chunks[m] = pack_v3(f, blocks);
                      }
                    });
  // The exact size first: nothing is written into a buffer that cannot hold it.
  const std::size_t size = opt.version == 1 ? v1_size(parts) : chunked_size(chunks);
  if (out.size() < size)
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("vbr output buffer of {} bytes is smaller than the payload's {} bytes",
                            out.size(), size));
  if (opt.version == 1)
    write_v1(count, opt, parts, out.first(size));
  else
    write_chunks(count, opt, chunks, out.first(size));
  return size;
}

}  // namespace voxdag::detail::vbr
