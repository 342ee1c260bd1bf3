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

// How a coded block's bytes begin and end. kLzma (payload versions 1 and 2): LZMA's framing, a
// leading 0 byte and 5 flush bytes, the decoder reading exactly the block's bytes. kCompact
// (version 3): no leading byte (it is always 0), and the flush writes the value with the most
// trailing zero bits in the final interval, then drops up to 4 trailing zero bytes of what the
// flush wrote; the decoder reads 4 bytes to start, and missing bytes as 0. A compact block's
// decoder must read every byte of the block and at most 4 past its end.
enum class Framing : std::uint8_t { kLzma, kCompact };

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
  // Appends the coded bytes to `out` (which may hold earlier bytes), framed as `framing` says.
  explicit BinEncoder(std::vector<std::uint8_t>& out, Framing framing = Framing::kLzma)
      : out_(out), compact_(framing == Framing::kCompact), skip_first_(compact_) {}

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
    if (!compact_) {
      for (int i = 0; i < 5; ++i) shift_low();
      return;
    }
    // Any value in [low, low + range) decodes the same; take the one with the most trailing
    // zero bits (range >= 2^24: one with 24 always exists), whose low bytes need not be written.
    const std::uint64_t last = low_ + range_ - 1;
    for (int k = 32; k >= 24; --k) {
      const std::uint64_t unit = std::uint64_t{1} << k;
      const std::uint64_t v = (low_ + unit - 1) & ~(unit - 1);
      if (v <= last) {
        low_ = v;
        break;
      }
    }
    const std::size_t before = out_.size();
    for (int i = 0; i < 5; ++i) shift_low();
    for (int i = 0; i < 4 && out_.size() > before && out_.back() == 0; ++i) out_.pop_back();
  }

 private:
  void shift_low() {
    if (static_cast<std::uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
      std::uint8_t carry = static_cast<std::uint8_t>(low_ >> 32);
      std::uint8_t temp = cache_;
      do {
        if (skip_first_)
          skip_first_ = false;  // compact framing: the leading byte (always 0) is implied
        else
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
  bool compact_ = false, skip_first_ = false;
};

class BinDecoder {
 public:
  // Decodes the bytes of `in` (one block's coded bytes, framed as `framing` says). Bytes past
  // the end read as 0.
  explicit BinDecoder(std::span<const std::uint8_t> in, Framing framing = Framing::kLzma)
      : p_(in.data()), end_(in.data() + in.size()), compact_(framing == Framing::kCompact) {
    for (int i = compact_ ? 1 : 0; i < 5; ++i) code_ = (code_ << 8) | next();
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
  // True when the decoder needed bytes past the end of its input (kLzma: a corrupt block; a
  // compact block's decoder reads up to 4 past it).
  bool overrun() const { return past_ > 0; }
  // After a block's last symbol: whether the bytes were exactly one block of the framing
  // (kLzma: none read past the end; kCompact: every byte read and at most 4 past the end).
  bool whole() const { return compact_ ? past_ <= 4 && p_ == end_ : past_ == 0; }
  // Bytes consumed so far (past-the-end reads not counted).
  std::size_t consumed(const std::uint8_t* begin) const {
    return static_cast<std::size_t>(p_ - begin);
  }

 private:
  std::uint32_t next() {
    if (p_ < end_) return *p_++;
    ++past_;
    return 0;
  }
  const std::uint8_t* p_;
  const std::uint8_t* end_;
  std::uint32_t code_ = 0;
  std::uint32_t range_ = 0xFFFFFFFFu;
  std::uint32_t past_ = 0;  // bytes read past the end (as 0)
  bool compact_ = false;
};

}  // namespace voxdag::block
