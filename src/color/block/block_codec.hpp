// block_codec.hpp (private) — the "block" color codec: a randomly accessible block-transform
// codec (issue 11, section 2).
//
// The stream is cut into blocks of B consecutive colors (B a power of two, default 4096). Per
// block: RGB -> YCoCg (floats), the RAHT-style merge tree of block_transform.hpp over the colors'
// keys (their positions in the block, or their voxels' 3D Morton codes when the decoder is given
// the geometry), uniform quantization with a dead zone (closed loop, optional prediction of each
// high-pass value from the neighbors' means), and the context-adaptive binary range coder of
// coef_coder.hpp, whose probabilities start in every block from one per-file table. A block index
// (byte size and checksum per block) gives random access; a small per-thread cache of decoded
// blocks serves coherent lookups. docs/codecs.md is the byte-level description.
//
// Payload, versions 1, 2, 3 and 4, all little-endian (docs/codecs.md is the byte-level spec):
//   header, 48 bytes: u32 magic "BLK1", u32 version (1 lossy, 2 lossless), u64 color count,
//                     u32 block colors B, u8 keys (0 positions, 1 Morton codes), u8 flags
//                     (version 1: bit 0 prediction; version 2: exactly 2, lossless),
//                     u16 reserved (0), f32 steps Y / Co / Cg (1 when lossless), u32 table
//                     entries (kContexts), u32 reserved (0), u32 header checksum: low 32 bits of
//                     XXH3_64 (seeded by XXH3_64 of bytes 0..43) of the table and index
//   table:            kContexts x u8: initial probability of a 0 bit = 16·v + 8 (in 1/4096)
//   index:            ceil(count / B) x {u32 byte size of the block, u32 low 32 bits of XXH3_64
//                     of the block's bytes}
//   blocks:           the coded blocks, back to back (size = exactly the sum of the index)
// Version 3 (lossy, `version=3`): version 1's header with the word at offset 40 = the index's
// byte length; index = the blocks' sizes as LEB128, then a u32 checksum per 16 blocks (of their
// checksums); blocks in the compact framing of range_coder.hpp (no leading byte, short flush).
// Version 4 (lossy, the default): version 3's layout, a table of kAllContexts entries and the
// merge flags of coef_coder.hpp. `version=1` and `version=3` still write those versions; a
// version-1 build refuses a lossless payload with "version 2 (this build reads 1)".
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "block_transform.hpp"
#include "coef_coder.hpp"
#include "voxdag/color_stream.hpp"

namespace voxdag {

inline constexpr std::uint32_t kBlockMagic = 0x314B4C42u;  // "BLK1"
inline constexpr std::uint32_t kBlockVersion = 2;          // written for lossless payloads only
inline constexpr std::size_t kBlockHeaderBytes = 48;
inline constexpr std::uint32_t kBlockDefaultColors = 4096;
inline constexpr std::uint32_t kBlockMinColors = 64, kBlockMaxColors = 65536;
inline constexpr double kBlockDefaultPsnr = 38.5;

// How a block's merge tree is keyed.
enum class BlockKeys : std::uint8_t {
  kPositions = 0,  // positions 0..n-1 in the block: the payload alone decodes
  kMorton = 1,     // the voxels' 3D Morton codes: the decoder needs the geometry (leaf streams)
};

// Settings of the block encoder, parsed from e.g. "psnr=38.5", "step=12", "block=1024".
struct BlockOptions {
  // Target RGB-PSNR in dB over the whole stream: the encoder searches the largest step that
  // reaches it (0: use `step`). Default 38.5.
  double psnr = kBlockDefaultPsnr;
  double step = 0;  // luma quantization step (orthonormal units); used when psnr == 0
  std::uint32_t block = kBlockDefaultColors;  // colors per block, a power of two in [64, 65536]
  double rounding = 0.35;  // quantizer rounding offset in [0, 0.5]: smaller = wider dead zone
  double chroma = 1.0;  // Co step = chroma·√1.5·step, Cg step = chroma·step (RGB-MSE optimal at 1)
  bool predict = false;  // predict high-pass values from the neighbors' means (predict=1)
  // Exact colors (`lossless`): integer YCoCg-R and reversible integer lifting over the same merge
  // tree, coefficients coded as they are (payload version 2). Excludes psnr, step and predict.
  bool lossless = false;
  // keys=position|morton|auto (default auto: Morton codes when the caller gives the slots'
  // voxel codes, i.e. leaf streams of a scene; positions otherwise).
  std::optional<BlockKeys> keys;
  // Lossy payload version (version=1|3|4, default 4): 3 is the compact layout (a variable-length
  // index with a checksum per 16 blocks, blocks framed without LZMA's 5 flush bytes); 4 is 3 with
  // a flag per merge before its channels' zero flags (fewer coder decisions, fewer bits). All
  // three decode to the same colors at the same options. Excludes lossless (version 2).
  std::uint32_t version = 4;
};

// Parses "key=value[,key=value]" with keys psnr, step, lossless (alone or =0/1), block, round,
// chroma, predict, keys, version.
// kInvalidArgument for an unknown key, a malformed or out-of-range value. No allocation on
// success.
Result<BlockOptions> parse_block_options(std::string_view options);

// The 3D Morton codes of the voxels of slots [first, first + codes.size()) of the stream, for
// payloads keyed by Morton codes. Must be increasing (they are for a leaf stream).
using BlockKeySource = SlotCodes;

// What the encoder chose and measured.
struct BlockEncodeReport {
  std::array<float, 3> steps{};
  double rgb_psnr = 0;  // of the decoded stream against the input (+inf when identical)
  std::size_t bytes = 0;
};

// Encodes `colors` into a new payload, keyed by Morton codes when options.keys says so (or is
// auto and `keys` is given; `keys` is then called once per block and pass), else by positions.
// Cost: the PSNR search quantizes a sample of ~256 blocks (every blocks/256-th) at 3-6 steps
// (regula falsi in log step), the sample's context counts at the chosen step make the file's
// table, then one coding pass over all blocks (repeated with a 3 % smaller step in the rare case
// the whole stream misses the target);
// parallel over blocks (TBB); memory: the coded blocks plus per-thread scratch of ~60 bytes per
// block color. Errors: kInvalidArgument for keys=morton without keys, or codes not increasing
// within a block.
Result<std::vector<std::uint8_t>> encode_block_payload(std::span<const Rgb8> colors,
                                                       const BlockKeySource& keys,
                                                       const BlockOptions& options,
                                                       BlockEncodeReport* report = nullptr);

// Opens a payload of `count` colors: checks the header, table, index and every block's
// checksum (O(payload bytes), no decoding). `keys` is required for Morton-keyed payloads
// (kUnsupported without it). The decoder borrows the payload (the caller keeps it alive and
// unchanged) and keeps a u64 offset per block.
// Errors: kBadMagic, kUnsupported (version, keys), kTruncated, kCorrupt, kChecksum; messages
// name the byte offset.
Result<std::unique_ptr<ColorDecoder>> open_block_payload(std::span<const std::uint8_t> payload,
                                                         std::uint64_t count,
                                                         BlockKeySource keys = {});

// Decodes every block of an accepted payload and reports the first one whose coded bytes are
// inconsistent (kCorrupt naming the block's byte offset): the deep check of `info`, tests and
// the fuzz target; open() only checks checksums. Cost: a full decode.
Result<void> verify_block_payload(std::span<const std::uint8_t> payload, std::uint64_t count,
                                  BlockKeySource keys = {});

// Rewrites the header and block checksums of `payload` to match its bytes, where its header and
// index can be read (otherwise leaves it alone): lets fuzzers and tests reach the decoder behind
// the checksums. Returns whether it did. No allocation.
bool block_payload_fix_checksums(std::span<std::uint8_t> payload);

// The block codec singleton ("block"). encode_with_codes / open_with_codes with the slots' codes
// use Morton keys (keys=auto); plain encode / open handle position-keyed payloads only.
const ColorCodec& block_codec();

}  // namespace voxdag
