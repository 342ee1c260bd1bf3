// vbr_codec.hpp (private) — the vbr color codec (variable-bit-rate blocks, Dolonius et al.,
// i3D 2017, the authors' layout).
//
// Reached at run time through find_codec("vbr"); this header gives the registry the singleton
// and gives tests and benchmarks the layout constants, the options parser and payload
// statistics. The payload layout is specified in docs/codecs.md ("vbr — payload, version 1").
#pragma once

#include <cstdint>
#include <span>

#include "core/bytes.hpp"
#include "voxdag/color_stream.hpp"

namespace voxdag {

// Layout constants (docs/codecs.md).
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

// vbr's streaming encoder (vbr_stream.cpp): each block of the stream encoded as a standalone
// payload of whole macro blocks, whose macro headers are rebased and whose block headers,
// block colors and weight bits are appended to the whole payload's sections.
Result<EncodedPayload> vbr_encode_stream(const ColorCodec& vbr,
                                         std::shared_ptr<const ColorStream> colors,
                                         std::string_view options,
                                         const StreamEncodeSettings& settings);

}  // namespace voxdag
