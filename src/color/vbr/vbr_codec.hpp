// vbr_codec.hpp (private) — the vbr color codec (variable-bit-rate blocks, Dolonius et al.,
// i3D 2017: payload version 1 is the authors' layout, version 2 the same blocks with cheaper
// block headers, version 3 groups of 8 blocks, RGB666 endpoints and weights shared by pairs of
// colors;
// block headers).
//
// Reached at run time through find_codec("vbr"); this header gives the registry the singleton
// and gives tests and benchmarks the layout constants, the options parser and payload
// statistics. The payload layouts are specified in docs/codecs.md ("vbr — payload, version 1", "2"
// and "3").
#pragma once

#include <cstdint>
#include <span>

#include "core/bytes.hpp"
#include "voxdag/color_stream.hpp"

namespace voxdag {

// Layout constants (docs/codecs.md).
inline constexpr std::uint32_t kVbrMagic = 0x31524256u;  // "VBR1"
inline constexpr std::uint32_t kVbrVersion = 1;
inline constexpr std::uint32_t kVbrVersion2 = 2;
inline constexpr std::size_t kVbr2HeaderBytes = 32;
inline constexpr std::uint32_t kVbr2GroupBlocks = 8;  // blocks per record-offset entry
inline constexpr std::uint32_t kVbrVersion3 = 3;
inline constexpr std::uint32_t kVbr3GroupBlocks = 8;  // blocks per group header
inline constexpr std::uint32_t kVbr3MaxBlock = 1024;  // colors per block at most
inline constexpr int kVbr3EndBits = 18;               // bits per endpoint (RGB666)
inline constexpr std::uint32_t kVbrMacroSize = 16384;
inline constexpr std::size_t kVbrHeaderBytes = 40;
inline constexpr std::size_t kVbrWeightPadding = 8;
inline constexpr std::uint32_t kVbrConstantOffset = 0xFFFF;
inline constexpr double kVbrDefaultThreshold = 0.05;
inline constexpr double kVbrDefaultCap = 2.0;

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
  // error=max|rms. max (default, as published): every color within `threshold`. rms: each block's
  // root-mean-square error within `threshold` and every color within cap·threshold, so the whole
  // stream's RMS error is within `threshold` (the same PSNR guarantee at a given threshold) while
  // blocks may hold a few colors past it.
  bool rms_error = false;
  // cap=C (error=rms only), in [1, 16]: the per-color bound as a multiple of the threshold.
  double cap = kVbrDefaultCap;
  // luma=W, an integer in [1, 16]: the error is measured as sqrt(|Δrgb|² + 3·(W−1)·ΔY²), ΔY the
  // YCoCg luma (Δr + 2Δg + Δb)/4: luma errors weigh W times their RGB share, chroma errors as in
  // RGB. 1 (default) is the paper's RGB distance; the RGB distance never exceeds the measured one.
  int luma = 1;
  // psnr=DB: the largest threshold whose RGB-PSNR against the exact colors reaches DB dB (fewest
  // bits), found by vbr_resolve_psnr; 0 = use `threshold`. Excludes threshold=. Implies error=rms,
  // refine=1 and version=3 unless the options give error=, refine= or version= (the paper's
  // encoder at a PSNR target: psnr=DB,error=max,refine=0,version=1).
  double psnr = 0;
  // version=1|2|3: the payload layout (docs/codecs.md). 1 (default for threshold=): the paper's
  // layout, 64 bits per block besides its weights. 2: 16-bit block shapes, 24-bit constant
  // colors, a record offset per 8 blocks and a per-macro-block table of three weight widths.
  // 3 (default for psnr=): a 128-bit header per group of 8 blocks (record offset, each block's
  // mode and length, at most 1024 colors), RGB666 endpoints, and besides weights of 1..4 bits per
  // color, modes with one weight of 1..3 bits per pair of colors. The encoder's cut minimizes the
  // chosen version's bits.
  int version = 1;
};

// Parses "key=value[,key=value]" with keys threshold, psnr, endpoints, refine, error, cap, luma
// and version;
// "" gives the defaults. kInvalidArgument for an unknown key, a threshold that is not a number in
// [0, sqrt(3)], a psnr outside [10, 99], both threshold and psnr, an endpoints value other than
// extreme / inset / lsq, a refine other than 0 / 1, an error other than max / rms, a cap not in
// [1, 16] or given without error=rms, a luma not an integer in [1, 16], a version other than 1 / 2
// / 3. No allocation on success.
Result<VbrOptions> parse_vbr_options(std::string_view options);

// The options string that parse_vbr_options reads back as `o` exactly (threshold printed to
// round-trip; psnr omitted: for resolved options).
std::string vbr_options_string(const VbrOptions& o);

// psnr= (vbr_psnr.cpp): `o` with psnr resolved to the largest threshold reaching it on these
// colors (o itself when o.psnr == 0). The threshold t_safe = sqrt(3)·10^(-psnr/20) always
// reaches the target (each color's error is at most the threshold, so the MSE per channel is at
// most (255·t)²/3); the search bisects log(threshold) between t_safe and 0.5 on a sample of 32
// macro blocks spread over the stream (8 encodes of at most 512 Ki colors), then checks the
// whole stream (one encode and decode, block by block) and lowers the threshold while it misses
// (twice to 0.97·t·sqrt(target MSE / measured MSE), then t_safe). When the stream is the sample the
// check is skipped. The same colors give the same threshold whether in a span or a ColorStream.
// Errors: kIo reading a spilled stream.
Result<VbrOptions> vbr_resolve_psnr(std::span<const Rgb8> colors, const VbrOptions& o);
Result<VbrOptions> vbr_resolve_psnr(const ColorStream& colors, const VbrOptions& o);

// What a vbr payload holds, for benchmarks and `info`.
struct VbrStats {
  std::uint32_t version = 0;
  std::uint64_t colors = 0;
  std::uint64_t blocks = 0;
  std::uint64_t constant_blocks = 0;
  std::uint64_t constant_colors = 0;         // colors that lie in constant blocks
  std::uint64_t blocks_by_bpw[5] = {};       // [0] = constant, [1..4] = bits per weight
  std::uint64_t pair_blocks_by_bpw[4] = {};  // v3: blocks with a weight per pair, [1..3]
  std::uint64_t weight_bits = 0;
  // Where the payload's bits go (their sum is 8 x the payload size): the fixed header and the
  // macro headers / directory; block headers (v1: 32 bits each; v2: 16-bit shapes and chunk
  // headers); the record offsets (v2 only); block colors (endpoints or constants); weights;
  // padding.
  std::uint64_t header_bits = 0, shape_bits = 0, index_bits = 0, color_bits = 0, pad_bits = 0;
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
// ColorCodec::encode_range of vbr without psnr= (options already resolved): each range of whole
// macro blocks encoded by its process, the payloads stitched on the root (block_stitch.hpp).
Result<EncodedPayload> vbr_encode_range(const ColorCodec& vbr,
                                        std::shared_ptr<const ColorStream> range,
                                        std::uint64_t total, std::string_view options,
                                        const StreamEncodeSettings& settings,
                                        const RangeCollective& collective);

}  // namespace voxdag
