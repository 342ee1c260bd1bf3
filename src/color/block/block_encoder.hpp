// block_encoder.hpp (private) — the block codec's encoder passes: quantizing blocks at a step,
// sampling passes that measure PSNR and count contexts, the table from those counts, and the
// streaming encoder (the in-memory entry point, encode_block_payload, is in block_codec.hpp).
//
// Passes run in parallel over blocks (TBB) with per-thread scratch; the job's inputs are read
// only, so concurrent passes over one job are safe.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "block_codec.hpp"
#include "block_payload.hpp"  // coef_format
#include "block_transform.hpp"
#include "coef_coder.hpp"
#include "lossless_coder.hpp"

namespace voxdag::block {

// What an encoder pass works on: the colors, their keys and options, and the position trees.
struct EncodeJob {
  std::span<const Rgb8> colors;
  const BlockKeySource& keys;
  const BlockOptions& options;
  BlockKeys mode = BlockKeys::kPositions;
  std::uint64_t blocks = 0;
  PositionTrees trees;
};

// Per-thread scratch of the encoder (a block's values, coefficients, keys and tree).
struct EncodeScratch {
  std::vector<Vec3f> leaves, coefs, work, work2, recon;
  std::vector<Vec3i> q;
  std::vector<std::uint64_t> keys;
  BlockTree tree;
};
// This thread's encoder scratch.
EncodeScratch& encode_scratch();

// The quantizer steps (Y, Co, Cg) of a luma step: step, step·chroma·√1.5, step·chroma.
std::array<float, 3> steps_for(double step, double chroma);
// The quantizer of the options at luma step `step` (steps 1 when lossless).
Quantizer quantizer_for(const BlockOptions& o, double step);

// The coefficient coding of the options' payload version (lossy; coef_format).
inline CoefFormat format_of(const BlockOptions& o) {
  return o.lossless ? CoefFormat() : coef_format(o.version);
}

// The tree of block b of the job (Morton keys: built into s.tree; positions: the job's).
const BlockTree& tree_of(const EncodeJob& job, std::uint64_t b, EncodeScratch& s);

// Quantizes block b at `quant`: fills s.q and `qdc`, points `tree_out` at the block's tree,
// writes the decoded colors to `decoded` when given (the block's length of them), and returns
// the block's squared RGB error. No allocation once the scratch is warm.
double quantize_block(const EncodeJob& job, std::uint64_t b, const Quantizer& quant,
                      EncodeScratch& s, const BlockTree*& tree_out, Vec3i& qdc,
                      Rgb8* decoded = nullptr);

// What a pass over some blocks measured at one step: squared RGB error, colors, context counts.
struct PassStats {
  ContextCounts counts;
  LosslessCounts lossless;  // the lossless mode's counts
  double sse = 0;
  std::uint64_t colors = 0;
  // RGB-PSNR of the pass (+inf when exact).
  double psnr() const;
};

// Quantizes blocks 0, stride, 2·stride, ... at `step` and counts their contexts (lossless: only
// counts). Parallel over the blocks.
PassStats sampled_pass(const EncodeJob& job, double step, std::uint64_t stride);

// The sample of the PSNR search and of the context table: every stride-th block, about 256.
std::uint64_t sample_stride(const EncodeJob& job);

// The table bytes of the sample's counts (lossless or lossy contexts).
std::vector<std::uint8_t> table_of(const BlockOptions& options, const PassStats& sample);

// Whether the Morton codes of every block of [first, first + n) increase (a stream's piece).
// Parallel over the blocks.
bool keys_increase(const BlockKeySource& keys, std::uint64_t first, std::uint64_t n,
                   std::uint32_t block);

// The payload encode_block_payload writes for a stream's colors, read piece by piece, by one of
// the processes of `col`, each holding one range of whole blocks starting at color `first` of a
// stream of `total` colors (one process: first 0, total = the stream): a pass checking the keys,
// the search's sample (every stride-th block of the whole stream) read alone and gathered on the
// root, the search there and its step broadcast; where a PSNR is asked, a quantization pass over
// each range per attempt with the squared errors summed over the processes (the in-memory
// encoder's retries, measured before coding); the table of the root's sample broadcast; then one
// coding pass appending the blocks to a PayloadSection (a temporary file when settings.spill)
// and calling settings.compare per piece; the other processes' block sizes, checksums and bytes
// gathered on the root after its own. Returns the whole payload on the root, an empty one
// elsewhere. Memory: the sample (~256 blocks of colors and keys, on the root), one piece's coded
// blocks and decoded colors, 8 bytes of index per block (the root: of the whole stream).
// Errors: those of encode_block_payload, the stream's read errors, the spill file's, the
// collective's, and kInvalidArgument when options.block does not divide the stream's blocks or
// the range is not whole blocks.
Result<EncodedPayload> encode_block_range(const ColorStream& colors, std::uint64_t first,
                                          std::uint64_t total, const BlockOptions& options,
                                          const StreamEncodeSettings& settings,
                                          const RangeCollective& col);

}  // namespace voxdag::block
