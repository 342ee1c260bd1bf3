// vbr_codec.hpp (private) — the vbr and bc1 color codecs and their payload layouts.
//
// Both codecs are reached at run time through find_codec("vbr") / find_codec("bc1"); this header
// gives the registry the singletons and gives tests and benchmarks the layout constants and
// payload statistics. docs/codecs.md is the byte-level description.
#pragma once

#include <cstdint>
#include <cstring>
#include <span>

#include "voxdag/codec.hpp"

namespace voxdag {

// ---- vbr: variable-bit-rate blocks (Dolonius et al., i3D 2017), the authors' layout ----
//
// Payload (all little-endian):
//   header, 40 bytes: u32 magic "VBR1", u32 version (1), u64 color count, u64 block count,
//                     u64 weight bit count, u32 encoder threshold in millionths
//                     (information only), u32 reserved (0)
//   macro headers:    ceil(count / 16384) x {u64 index of its first block, u64 bit offset of its
//                     first weight in the weight stream}
//   block headers:    block count x u32: bits 0-13 start within the macro block, bits 14-15
//                     bits-per-weight - 1, bits 16-31 weight bit offset within the macro block's
//                     weights, 0xFFFF = constant block (then bits 14-15 are 0)
//   block colors:     block count x u32: two RGB565 endpoints a (bits 0-15) and b (bits 16-31),
//                     or for a constant block one color r10 | g12 << 10 | b10 << 22
//   weights:          ceil(weight bits / 8) bytes, LSB-first, then 8 zero bytes of padding
inline constexpr std::uint32_t kVbrMagic = 0x31524256u;  // "VBR1"
inline constexpr std::uint32_t kVbrVersion = 1;
inline constexpr std::uint32_t kVbrMacroSize = 16384;
inline constexpr std::size_t kVbrHeaderBytes = 40;
inline constexpr std::size_t kVbrWeightPadding = 8;
inline constexpr std::uint32_t kVbrConstantOffset = 0xFFFF;
inline constexpr double kVbrDefaultThreshold = 0.05;

// Settings of the vbr encoder, parsed from an options string such as "threshold=0.03".
struct VbrOptions {
  // Largest Euclidean RGB distance (channels on a 0-1 scale) between a color and its decoded
  // value; 0 makes the codec lossless. Valid range [0, sqrt(3)].
  double threshold = kVbrDefaultThreshold;
  // Endpoint placement ("endpoints=extreme|inset"). extreme (default, as published): the extreme
  // projections on the principal axis. inset: when the extreme endpoints fail, also try endpoints
  // moved inwards by half a weight step (levels at the centers of 2^bpw equal bins of the
  // projected range), which lets low-bpw blocks cover ranges up to (2^bpw)/(2^bpw-1) times longer.
  bool inset_endpoints = false;
  // endpoints=lsq (experiment): when the extreme endpoints fail, also try the least-squares
  // endpoints for their weights (refine's solve, up to 3 rounds).
  bool lsq_endpoints = false;
  // refine=1 (not in the paper): after the block cut is chosen, each block's colors are moved
  // towards the least-squares fit of its colors (constant: the mean; weighted: endpoints solved
  // for the chosen weights, weights recomputed) whenever the result is still within the
  // threshold and has a lower squared error. Same blocks and bits, lower MSE.
  bool refine = false;
};

// Parses "key=value[,key=value]" with keys threshold, endpoints and refine; "" gives the
// defaults. kInvalidArgument for an unknown key, a threshold that is not a number in
// [0, sqrt(3)], an endpoints value other than extreme / inset, or a refine other than 0 / 1. No
// allocation on success.
Result<VbrOptions> parse_vbr_options(std::string_view options);

// What a vbr payload holds, for benchmarks and `info`.
struct VbrStats {
  std::uint64_t colors = 0;
  std::uint64_t blocks = 0;
  std::uint64_t constant_blocks = 0;
  std::uint64_t constant_colors = 0;    // colors that lie in constant blocks
  std::uint64_t blocks_by_bpw[5] = {};  // [0] = constant, [1..4] = bits per weight
  std::uint64_t weight_bits = 0;
};

// Validates a vbr payload of `count` colors (the same checks as open()) and counts its blocks.
// Cost O(blocks), no allocation. kCorrupt / kTruncated as open().
Result<VbrStats> vbr_payload_stats(std::span<const std::uint8_t> payload, std::uint64_t count);

// The vbr codec singleton ("vbr").
const ColorCodec& vbr_codec();

// ---- bc1: DXT1-style blocks of 16 consecutive colors --------------------------------------------
//
// Payload: u32 magic "BC1S", u32 version (1), u64 color count, then ceil(count / 16) blocks of
// 8 bytes: u16 endpoint c0 (RGB565), u16 c1, u32 indices (2 bits per color, color k at bits
// 2k..2k+1). c0 > c1: 4-color mode {c0, c1, (2c0+c1)/3, (c0+2c1)/3}; c0 <= c1: 3-color mode
// {c0, c1, (c0+c1)/2, black}. The last partial block's unused indices are 0.
inline constexpr std::uint32_t kBc1Magic = 0x53314342u;  // "BC1S"
inline constexpr std::uint32_t kBc1Version = 1;
inline constexpr std::size_t kBc1HeaderBytes = 16;

// The bc1 codec singleton ("bc1"). It takes no options ("" only).
const ColorCodec& bc1_codec();

// Unaligned native-endian (little-endian on every supported target) loads and stores of
// payload fields, shared by the vbr and bc1 codecs.
namespace codec_bytes {
template <class T>
inline T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}
template <class T>
inline void store(std::uint8_t* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}
}  // namespace codec_bytes

}  // namespace voxdag
