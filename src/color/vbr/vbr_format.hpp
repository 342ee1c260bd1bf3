// Internal to the vbr codec: the payload's validated layout and the decoding arithmetic that the
// decoder (vbr_decode.cpp) and the encoder (vbr_encode.cpp, which measures its error with exactly
// these) share. The payload itself is described in vbr_codec.hpp and docs/codecs.md.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>

#include "vbr_codec.hpp"

namespace voxdag::detail::vbr {

static_assert(std::endian::native == std::endian::little, "payload loads assume little-endian");

using bytes::load_le;
using bytes::store_le;

// ---- shared decoding arithmetic (the encoder measures error with exactly these) ----------------

constexpr std::array<std::uint8_t, 32> make_expand5() {
  std::array<std::uint8_t, 32> t{};
  for (int v = 0; v < 32; ++v) t[v] = static_cast<std::uint8_t>((v * 255 + 15) / 31);
  return t;
}
constexpr std::array<std::uint8_t, 64> make_expand6() {
  std::array<std::uint8_t, 64> t{};
  for (int v = 0; v < 64; ++v) t[v] = static_cast<std::uint8_t>((v * 255 + 31) / 63);
  return t;
}
inline constexpr auto kExpand5 = make_expand5();
inline constexpr auto kExpand6 = make_expand6();

struct Ends {
  int a[3], b[3];
};

inline Ends unpack_ends(std::uint32_t word) {
  Ends e;
  e.a[0] = kExpand5[(word >> 11) & 31];
  e.a[1] = kExpand6[(word >> 5) & 63];
  e.a[2] = kExpand5[word & 31];
  e.b[0] = kExpand5[(word >> 27) & 31];
  e.b[1] = kExpand6[(word >> 21) & 63];
  e.b[2] = kExpand5[(word >> 16) & 31];
  return e;
}

// Bits per channel of a weighted block's endpoints: RGB565 in versions 1 and 2.
struct EndBits {
  int r = 5, g = 6, b = 5;
  constexpr int one() const { return r + g + b; }
};

// c·255/(2^k − 1) rounded to nearest, the 8-bit value of a k-bit field.
inline int expand_bits(std::uint32_t c, int k) {
  const std::uint32_t m = (1u << k) - 1;
  return static_cast<int>((c * 255 + m / 2) / m);
}

// The endpoints of `word` at precision p: endpoint a in its low p.one() bits, b above it; in each,
// r the top field and b the low one (for RGB565 the same as unpack_ends of the 32-bit word).
inline Ends unpack_ends(std::uint64_t word, EndBits p) {
  Ends e;
  const std::uint64_t ea = word, eb = word >> p.one();
  e.a[0] = expand_bits(static_cast<std::uint32_t>(ea >> (p.g + p.b)) & ((1u << p.r) - 1), p.r);
  e.a[1] = expand_bits(static_cast<std::uint32_t>(ea >> p.b) & ((1u << p.g) - 1), p.g);
  e.a[2] = expand_bits(static_cast<std::uint32_t>(ea) & ((1u << p.b) - 1), p.b);
  e.b[0] = expand_bits(static_cast<std::uint32_t>(eb >> (p.g + p.b)) & ((1u << p.r) - 1), p.r);
  e.b[1] = expand_bits(static_cast<std::uint32_t>(eb >> p.b) & ((1u << p.g) - 1), p.g);
  e.b[2] = expand_bits(static_cast<std::uint32_t>(eb) & ((1u << p.b) - 1), p.b);
  return e;
}

inline Rgb8 unpack_constant(std::uint32_t word) {
  const std::uint32_t r = word & 1023, g = (word >> 10) & 4095, b = (word >> 22) & 1023;
  return {static_cast<std::uint8_t>((r * 255 + 511) / 1023),
          static_cast<std::uint8_t>((g * 255 + 2047) / 4095),
          static_cast<std::uint8_t>((b * 255 + 511) / 1023)};
}

// round((a·(M−w) + b·w) / M) for M = 2^bpw − 1 via a multiply: exact for numerators < 2^12,
// checked below for every value that can occur.
inline constexpr std::uint32_t kRecip[5] = {0, 1u << 20, (1u << 20) / 3 + 1, (1u << 20) / 7 + 1,
                                            (1u << 20) / 15 + 1};
constexpr bool check_recip() {
  for (int bpw = 1; bpw <= 4; ++bpw) {
    const std::uint32_t m = (1u << bpw) - 1;
    for (std::uint32_t x = 0; x <= 255 * m + m / 2; ++x)
      if ((x * kRecip[bpw]) >> 20 != x / m) return false;
  }
  return true;
}
static_assert(check_recip());

inline int lerp_channel(int a, int b, std::uint32_t w, int bpw) {
  const std::uint32_t m = (1u << bpw) - 1;
  const std::uint32_t x =
      static_cast<std::uint32_t>(a) * (m - w) + static_cast<std::uint32_t>(b) * w + m / 2;
  return static_cast<int>((x * kRecip[bpw]) >> 20);
}

inline Rgb8 lerp(const Ends& e, std::uint32_t w, int bpw) {
  return {static_cast<std::uint8_t>(lerp_channel(e.a[0], e.b[0], w, bpw)),
          static_cast<std::uint8_t>(lerp_channel(e.a[1], e.b[1], w, bpw)),
          static_cast<std::uint8_t>(lerp_channel(e.a[2], e.b[2], w, bpw))};
}

inline std::uint32_t read_weight(const std::uint8_t* weights, std::uint64_t bit, int bpw) {
  const std::uint32_t two = load_le<std::uint16_t>(weights + (bit >> 3));
  return (two >> (bit & 7)) & ((1u << bpw) - 1);
}

// ---- version 2: chunk geometry and record reads -------------------------------------------------

// Byte offsets within a version-2 chunk of nb blocks: the record offsets after the 4-byte chunk
// header and nb 16-bit shapes padded to 4 bytes; the records after ceil(nb/8) u32 offsets.
inline constexpr std::size_t v2_groups_at(std::size_t nb) {
  return (4 + 2 * nb + 3) / 4 * 4;
}
inline constexpr std::size_t v2_records_at(std::size_t nb) {
  return v2_groups_at(nb) + 4 * ((nb + kVbr2GroupBlocks - 1) / kVbr2GroupBlocks);
}

// The weight width of shape code `code` under a chunk's width table (code 0: constant, 0 bits).
inline int v2_width(std::uint32_t table, std::uint32_t code) {
  return static_cast<int>(((table << 4) >> (4 * code)) & 15);
}

// Bits of a version-2 record: 24 for a constant, 32 endpoint bits and bpw per color otherwise.
inline std::uint64_t v2_record_bits(int bpw, std::uint32_t len) {
  return bpw == 0 ? 24 : 32 + std::uint64_t(bpw) * len;
}

// The `n` (<= 32) bits at bit `bit` of a record stream; the payload's padding keeps the 8-byte
// load inside it for every bit that a validated payload's records hold.
inline std::uint32_t read_bits(const std::uint8_t* records, std::uint64_t bit, int n) {
  const std::uint64_t v = load_le<std::uint64_t>(records + (bit >> 3)) >> (bit & 7);
  return static_cast<std::uint32_t>(v & ((std::uint64_t(1) << n) - 1));
}

// The `n` (<= 56) bits at bit `bit` of a record stream (an 8-byte load, as read_bits).
inline std::uint64_t read_bits64(const std::uint8_t* records, std::uint64_t bit, int n) {
  const std::uint64_t v = load_le<std::uint64_t>(records + (bit >> 3)) >> (bit & 7);
  return v & ((std::uint64_t(1) << n) - 1);
}

// The 8-bit color of a version-2 constant record's 24 bits.
inline Rgb8 unpack_rgb24(std::uint32_t v) {
  return {static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8),
          static_cast<std::uint8_t>(v >> 16)};
}

// ---- version 3: groups of 8 blocks, block modes with pair weights -------------------------------

// Version 3's endpoint precision: RGB666 (18 bits per endpoint).
inline constexpr EndBits kVbr3Ends{6, 6, 6};
static_assert(kVbr3Ends.one() == kVbr3EndBits);

// Weight width and pair shift of each version-3 block mode (0 constant; 1..4 a weight per color;
// 5..7 a weight per pair of colors, width 1..3).
inline constexpr std::uint8_t kVbr3Width[8] = {0, 1, 2, 3, 4, 1, 2, 3};
inline constexpr std::uint8_t kVbr3Shift[8] = {0, 0, 0, 0, 0, 1, 1, 1};

// Byte offsets within a version-3 chunk of nb blocks: the group headers after the 4-byte chunk
// header and ceil(nb/8) u16 group starts padded to 8 bytes; the records after the group headers.
inline constexpr std::size_t v3_groups(std::size_t nb) {
  return (nb + kVbr3GroupBlocks - 1) / kVbr3GroupBlocks;
}
inline constexpr std::size_t v3_headers_at(std::size_t nb) {
  return (4 + 2 * v3_groups(nb) + 7) / 8 * 8;
}
inline constexpr std::size_t v3_records_at(std::size_t nb) {
  return v3_headers_at(nb) + 16 * v3_groups(nb);
}

// The weights of a version-3 block of `len` colors in `mode`.
inline constexpr std::uint64_t v3_weights(int mode, std::uint32_t len) {
  return mode == 0 ? 0 : (std::uint64_t(len) + kVbr3Shift[mode]) >> kVbr3Shift[mode];
}

// Bits of a version-3 record: 24 for a constant, 36 endpoint bits and the weights otherwise
// (table driven, no branch: the lookup walks up to 8 of these).
inline constexpr std::uint8_t kVbr3Base[8] = {24, 36, 36, 36, 36, 36, 36, 36};
static_assert(kVbr3Base[1] == 2 * kVbr3EndBits);
inline constexpr std::uint64_t v3_record_bits(int mode, std::uint32_t len) {
  return kVbr3Base[mode] +
         std::uint64_t(kVbr3Width[mode]) * ((len + kVbr3Shift[mode]) >> kVbr3Shift[mode]);
}

// A version-3 group header: the 128-bit little-endian number at p.
__extension__ using u128 = unsigned __int128;
inline u128 load_v3_header(const std::uint8_t* p) {
  return u128(load_le<std::uint64_t>(p)) | u128(load_le<std::uint64_t>(p + 8)) << 64;
}
// Slot k's 13-bit field of a group header (mode in bits 0-2, length − 1 above).
inline std::uint32_t v3_slot(u128 header, int k) {
  return static_cast<std::uint32_t>(header >> (20 + 13 * k)) & 0x1FFF;
}

// ---- validated view of a payload -------------------------------------------------------------

struct Layout {
  std::uint32_t version = 1;
  std::uint64_t count = 0, macros = 0, blocks = 0, weight_bits = 0;
  // version 1: the sections; version 2: dir_off = the chunk directory (one u64 per macro block).
  std::size_t macro_off = 0, header_off = 0, color_off = 0, weight_off = 0, dir_off = 0, total = 0;
};

inline std::uint64_t macro_size(std::uint64_t count, std::uint64_t m) {
  return std::min<std::uint64_t>(kVbrMacroSize, count - m * kVbrMacroSize);
}

// Checks every field that the decoder's at() and decode() rely on: magic, version, the count,
// section sizes against the payload, every macro block's first block and weight bit (v2: every
// chunk's offset, block count, width table and record offsets), every block's header. O(blocks),
// no allocation. kTruncated / kBadMagic / kUnsupported / kCorrupt with the byte offset of the
// field.
Result<Layout> validate(std::span<const std::uint8_t> p, std::uint64_t count);

// A decoder over a validated payload (borrowed: it must outlive the decoder). Builds a coarse
// index of 128 bytes per macro block. Thread-safe reads.
std::unique_ptr<ColorDecoder> make_decoder(std::span<const std::uint8_t> payload, const Layout& l);
std::unique_ptr<ColorDecoder> make_decoder_v3(std::span<const std::uint8_t> payload,
                                              const Layout& l);
// Versions 2 and 3 (vbr_format.cpp): the 32-byte header, the chunk directory, each chunk's
// directory entry, 4-byte header fit and block count (1..macro size), its records' size and zero
// padding, the final padding and the header's block count; `check` validates a chunk's
// version-specific fields (m, its offset, its block count, the macro block's size, the offset at
// which the final padding starts) and returns where its records start and how many bits they
// hold. kTruncated / kCorrupt with the byte offset of the field.
struct ChunkRecords {
  std::size_t at = 0;
  std::uint64_t bits = 0;
};
using ChunkCheck = std::function<Result<ChunkRecords>(
    std::uint64_t m, std::size_t off, std::uint32_t nb, std::uint64_t msize, std::size_t limit)>;
Result<Layout> validate_chunked(std::span<const std::uint8_t> p, std::uint64_t count,
                                std::uint32_t version, const ChunkCheck& check);
// fail() at a byte offset.
inline tl::unexpected<Error> at_offset(ErrorCode code, std::string what, std::size_t offset) {
  return fail(code, std::move(what), {}, static_cast<std::int64_t>(offset));
}
// Version 3 (vbr_format_v3.cpp): validate() for a payload whose version field is 3, and the
// statistics of a validated version-3 payload (vbr_payload_stats).
Result<Layout> validate_v3(std::span<const std::uint8_t> p, std::uint64_t count);
void stats_v3(std::span<const std::uint8_t> payload, const Layout& l, VbrStats& s);
std::unique_ptr<ColorDecoder> make_decoder_v2(std::span<const std::uint8_t> payload,
                                              const Layout& l);

// Encodes `colors` with `opt` into `out`; returns the bytes written. The payload is built in
// memory first and its exact size computed: kInvalidArgument (nothing written) when `out` is
// smaller than that (encode_bound always suffices). Parallel over macro blocks (TBB); the output
// does not depend on the thread count.
Result<std::size_t> encode(std::span<const Rgb8> colors, const VbrOptions& opt,
                           std::span<std::uint8_t> out);

}  // namespace voxdag::detail::vbr
