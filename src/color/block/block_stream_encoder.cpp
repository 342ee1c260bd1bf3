// The block codec's streaming encoder: the bytes of encode_block_payload from a ColorStream read
// piece by piece (see block_encoder.hpp and docs/codecs.md "Streaming encode").
#include <algorithm>
#include <cmath>
#include <functional>

#include <fmt/format.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include "block_encoder.hpp"
#include "block_payload.hpp"
#include "block_search.hpp"
#include "color/block_stitch.hpp"  // detail::PayloadSection

namespace voxdag::block {
namespace {

// One piece of a ColorStream (whole codec blocks from slot `first`) as an EncodeJob: its keys
// offset to the stream's slots.
struct PieceJob {
  BlockKeySource keys;
  EncodeJob job;
  PieceJob(std::span<const Rgb8> piece, std::uint64_t first, const BlockKeySource& stream_keys,
           const BlockOptions& options, BlockKeys mode)
      : keys(stream_keys ? BlockKeySource([&stream_keys, first](std::uint64_t f,
                                                                std::span<std::uint64_t> out) {
          stream_keys(first + f, out);
        })
                         : BlockKeySource()),
        job{piece,
            keys,
            options,
            mode,
            piece.size() / options.block + (piece.size() % options.block != 0),
            PositionTrees(piece.size(), options.block)} {}
};

}  // namespace

Result<EncodedPayload> encode_block_stream(const ColorStream& colors, const BlockOptions& options,
                                           const StreamEncodeSettings& settings) {
  const std::uint64_t count = colors.size(), B = options.block;
  const BlockKeySource& keys = settings.codes;
  const BlockKeys mode = options.keys.value_or(keys ? BlockKeys::kMorton : BlockKeys::kPositions);
  if (mode == BlockKeys::kMorton && !keys)
    return fail(ErrorCode::kInvalidArgument,
                "block option keys=morton needs the voxels' codes (leaf colors of a scene)");
  if (options.psnr <= 0 && !(options.step > 0))
    return fail(ErrorCode::kInvalidArgument, "block: step must be positive");
  if (colors.block_colors() % B != 0)
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("block: block={} does not divide the stream's blocks of {} colors", B,
                            colors.block_colors()));
  const std::uint64_t blocks = count / B + (count % B != 0);
  const std::uint64_t stride = std::max<std::uint64_t>(1, blocks / 256);
  // The keys checked piece by piece, and the sample's blocks read alone: this pass reads only
  // the sample's colors (a stream borrowed from part files or spilled is read whole once, by the
  // coding pass, unless a PSNR is searched).
  for (std::uint64_t first = 0; mode == BlockKeys::kMorton && first < count;
       first += colors.block_colors())
    if (!keys_increase(keys, first, std::min(colors.block_colors(), count - first), options.block))
      return fail(ErrorCode::kInvalidArgument, "block: voxel codes not increasing within a block");
  std::vector<Rgb8> sample_colors;
  for (std::uint64_t b = 0; b < blocks; b += stride) {
    const std::size_t at = sample_colors.size();
    sample_colors.resize(at + std::min(B, count - b * B));
    VOXDAG_RETURN_IF_ERROR(colors.read(b * B, std::span<Rgb8>(sample_colors).subspan(at)));
  }
  Result<void> r;
  // The sample as a stream of its own: its block k is the stream's block k·stride.
  const BlockKeySource sample_keys =
      keys ? BlockKeySource([&keys, stride, B](std::uint64_t f, std::span<std::uint64_t> out) {
        keys(f / B * stride * B + f % B, out);
      })
           : BlockKeySource();
  const std::uint64_t sample_blocks = sample_colors.size() / B + (sample_colors.size() % B != 0);
  const EncodeJob sample_job{sample_colors, sample_keys,   options,
                             mode,          sample_blocks, PositionTrees(sample_colors.size(), B)};
  PassStats sample;
  double step = options.step;
  if (options.psnr > 0) {
    step = search_step(sample_job, options.psnr, 1, sample);
  } else {
    sample = sampled_pass(sample_job, step, 1);
  }
  const double target = 255.0 * 255.0 / std::pow(10.0, options.psnr / 10.0) * 3.0 * count;
  double sse = 0;
  for (int attempt = 0; options.psnr > 0; ++attempt) {
    const Quantizer quant = quantizer_for(options, step);
    sse = 0;
    r = colors.for_each_block([&](std::uint64_t first, std::span<const Rgb8> piece) {
      const PieceJob pj(piece, first, keys, options, mode);
      tbb::combinable<double> acc;
      tbb::parallel_for(std::uint64_t{0}, pj.job.blocks, [&](std::uint64_t b) {
        const BlockTree* tree = nullptr;
        Vec3i qdc;
        acc.local() += quantize_block(pj.job, b, quant, encode_scratch(), tree, qdc);
      });
      sse += acc.combine(std::plus<>());  // sums of integers: exact in any order
      return Result<void>{};
    });
    VOXDAG_RETURN_IF_ERROR(r);
    if (sse <= target || attempt == 8 || step <= 0.02) break;
    step *= 0.97;
    sample = sampled_pass(sample_job, step, 1);
  }
  const Quantizer quant = quantizer_for(options, step);
  const std::vector<std::uint8_t> tbytes = table_of(options, sample);
  const auto table = table_for_mode<ContextTable>(tbytes, !options.lossless);
  const auto ltable = table_for_mode<block::LosslessTable>(tbytes, options.lossless);
  detail::PayloadSection section;
  VOXDAG_RETURN_IF_ERROR(section.open(settings.spill, settings.spill_dir));
  std::vector<std::uint32_t> sizes, sums;
  sizes.reserve(blocks);
  sums.reserve(blocks);
  std::vector<std::vector<std::uint8_t>> coded;
  std::vector<Rgb8> decoded;
  r = colors.for_each_block([&](std::uint64_t first, std::span<const Rgb8> piece) -> Result<void> {
    const PieceJob pj(piece, first, keys, options, mode);
    coded.resize(pj.job.blocks);
    if (!options.lossless && settings.compare) decoded.resize(piece.size());
    tbb::parallel_for(std::uint64_t{0}, pj.job.blocks, [&](std::uint64_t b) {
      EncodeScratch& sc = encode_scratch();
      coded[b].clear();
      if (options.lossless) {
        const BlockTree& tree = tree_of(pj.job, b, sc);
        block::encode_lossless(tree, piece.subspan(b * B, tree.leaves), ltable, coded[b]);
        return;
      }
      const BlockTree* tree = nullptr;
      Vec3i qdc;
      quantize_block(pj.job, b, quant, sc, tree, qdc,
                     settings.compare ? decoded.data() + b * B : nullptr);
      block::encode_coefficients(*tree, qdc, sc.q, table, coded[b]);
    });
    for (const auto& c : coded) {
      sizes.push_back(static_cast<std::uint32_t>(c.size()));
      sums.push_back(block_checksum(c));
      if (auto a = section.append(c.data(), c.size()); !a) return a;
    }
    if (!settings.compare) return {};
    return settings.compare(piece, options.lossless ? piece : std::span<const Rgb8>(decoded));
  });
  VOXDAG_RETURN_IF_ERROR(r);
  VOXDAG_RETURN_IF_ERROR(section.flush());
  std::vector<std::uint8_t> head = payload_head(options, mode, count, quant, tbytes, sizes, sums);
  EncodedPayload out;
  if (section.file()) {
    out.append(std::move(head));
    out.append(section.file());
  } else {
    head.insert(head.end(), section.memory().begin(), section.memory().end());
    out.append(std::move(head));
  }
  return out;
}

}  // namespace voxdag::block
