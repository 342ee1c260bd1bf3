// range_coder.hpp (private) — the adaptive binary range coder of the block codec.
//
// The LZMA-style binary range coder: 32-bit range, 12-bit probabilities of a 0 bit that adapt
// by 1/16 of the distance after every coded bit, carry propagation through a cached byte.
// BinEncoder appends to a caller vector; BinDecoder reads a span and never reads past its end
// (missing bytes read as 0 and set overrun()). Header-only: the codec's inner loop inlines it.
// Not thread-safe per object; objects are cheap (no allocation in the decoder).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

namespace voxdag::block {

// Probability that the next bit is 0, in 1/4096.
using Prob = std::uint16_t;
inline constexpr Prob kProbInit = 2048;
inline constexpr int kProbBits = 12;
inline constexpr int kAdaptShift = 4;

// Bit counts per context over some blocks, to derive a file's initial probabilities.
template <std::size_t N>
struct BitCounts {
  std::array<std::array<std::uint64_t, 2>, N> n{};
  void add(const BitCounts& o) {
    for (std::size_t i = 0; i < N; ++i) {
      n[i][0] += o.n[i][0];
      n[i][1] += o.n[i][1];
    }
  }
};

// The probabilities a block's N contexts start from (each block adapts them on its own).
template <std::size_t N>
struct ProbTable {
  std::array<Prob, N> p{};
  // Every probability 1/2.
  static ProbTable uniform() {
    ProbTable t;
    t.p.fill(kProbInit);
    return t;
  }
  // The probability of a 0 measured by `counts` (add-1/2 estimate), clamped to [31, 4065]/4096.
  static ProbTable from_counts(const BitCounts<N>& counts) {
    ProbTable t;
    for (std::size_t i = 0; i < N; ++i) {
      const double n0 = static_cast<double>(counts.n[i][0]);
      const double n1 = static_cast<double>(counts.n[i][1]);
      const long v = std::lround((n0 + 0.5) / (n0 + n1 + 1.0) * (1 << kProbBits));
      t.p[i] = static_cast<Prob>(std::clamp(v, 31L, (1L << kProbBits) - 31L));
    }
    return t;
  }
};

// A BinEncoder stand-in that counts the bits coded per context of a model of N contexts whose
// first probability is at `base` (the models are flat arrays of Prob).
template <std::size_t N>
struct BitCounter {
  const Prob* base;
  BitCounts<N>& counts;
  void bit(Prob& p, unsigned b) { ++counts.n[static_cast<std::size_t>(&p - base)][b]; }
  void direct(std::uint32_t, int) {}
};

class BinEncoder {
 public:
  // Appends the coded bytes to `out` (which may hold earlier bytes).
  explicit BinEncoder(std::vector<std::uint8_t>& out) : out_(out) {}

  // Codes `bit` with the adaptive probability `p` and updates p.
  void bit(Prob& p, unsigned bit) {
    const std::uint32_t bound = (range_ >> kProbBits) * p;
    if (bit == 0) {
      range_ = bound;
      p = static_cast<Prob>(p + (((1u << kProbBits) - p) >> kAdaptShift));
    } else {
      low_ += bound;
      range_ -= bound;
      p = static_cast<Prob>(p - (p >> kAdaptShift));
    }
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      shift_low();
    }
  }
  // Codes the low `n` bits of `v` (n <= 24), most significant first, at probability 1/2.
  void direct(std::uint32_t v, int n) {
    for (int i = n - 1; i >= 0; --i) {
      range_ >>= 1;
      if ((v >> i) & 1u) low_ += range_;
      while (range_ < (1u << 24)) {
        range_ <<= 8;
        shift_low();
      }
    }
  }
  // Writes the final bytes; the encoder is spent afterwards.
  void finish() {
    for (int i = 0; i < 5; ++i) shift_low();
  }

 private:
  void shift_low() {
    if (static_cast<std::uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
      std::uint8_t carry = static_cast<std::uint8_t>(low_ >> 32);
      std::uint8_t temp = cache_;
      do {
        out_.push_back(static_cast<std::uint8_t>(temp + carry));
        temp = 0xFF;
      } while (--cache_size_ != 0);
      cache_ = static_cast<std::uint8_t>(low_ >> 24);
    }
    ++cache_size_;
    low_ = (low_ & 0x00FFFFFFu) << 8;
  }
  std::vector<std::uint8_t>& out_;
  std::uint64_t low_ = 0;
  std::uint32_t range_ = 0xFFFFFFFFu;
  std::uint8_t cache_ = 0;
  std::uint64_t cache_size_ = 1;
};

class BinDecoder {
 public:
  // Decodes the bytes of `in` (one block's coded bytes). Bytes past the end read as 0.
  explicit BinDecoder(std::span<const std::uint8_t> in)
      : p_(in.data()), end_(in.data() + in.size()) {
    for (int i = 0; i < 5; ++i) code_ = (code_ << 8) | next();
  }
  unsigned bit(Prob& p) {
    const std::uint32_t bound = (range_ >> kProbBits) * p;
    unsigned b;
    if (code_ < bound) {
      range_ = bound;
      p = static_cast<Prob>(p + (((1u << kProbBits) - p) >> kAdaptShift));
      b = 0;
    } else {
      code_ -= bound;
      range_ -= bound;
      p = static_cast<Prob>(p - (p >> kAdaptShift));
      b = 1;
    }
    while (range_ < (1u << 24)) {  // p in [15, 4081] / 4096: up to two shifts
      range_ <<= 8;
      code_ = (code_ << 8) | next();
    }
    return b;
  }
  std::uint32_t direct(int n) {
    std::uint32_t v = 0;
    for (int i = 0; i < n; ++i) {
      range_ >>= 1;
      const std::uint32_t b = code_ >= range_ ? 1u : 0u;
      code_ -= range_ & (0u - b);
      v = (v << 1) | b;
      if (range_ < (1u << 24)) {
        range_ <<= 8;
        code_ = (code_ << 8) | next();
      }
    }
    return v;
  }
  // True when the decoder needed bytes past the end of its input (a corrupt block).
  bool overrun() const { return overrun_; }
  // Bytes consumed so far (past-the-end reads not counted).
  std::size_t consumed(const std::uint8_t* begin) const {
    return static_cast<std::size_t>(p_ - begin);
  }

 private:
  std::uint32_t next() {
    if (p_ < end_) return *p_++;
    overrun_ = true;
    return 0;
  }
  const std::uint8_t* p_;
  const std::uint8_t* end_;
  std::uint32_t code_ = 0;
  std::uint32_t range_ = 0xFFFFFFFFu;
  bool overrun_ = false;
};

}  // namespace voxdag::block
