// The block codec's streaming encoder: the bytes of encode_block_payload from a ColorStream read
// piece by piece (see block_encoder.hpp and docs/codecs.md "Streaming encode").
#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>

#include <fmt/format.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include "block_encoder.hpp"
#include "block_payload.hpp"
#include "block_search.hpp"
#include "color/block_stitch.hpp"  // detail::PayloadSection
#include "core/bytes.hpp"          // bytes::load_le / store_le

namespace voxdag::block {
namespace {

using voxdag::bytes::load_le;
using voxdag::bytes::store_le;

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

Result<EncodedPayload> encode_block_range(const ColorStream& colors, std::uint64_t first,
                                          std::uint64_t total, const BlockOptions& options,
                                          const StreamEncodeSettings& settings,
                                          const RangeCollective& col) {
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
  if (first % B != 0 || first + count > total || (first + count != total && count % B != 0))
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("block: the range [{}, {}) of {} colors is not whole blocks of {}",
                            first, first + count, total, B));
  const std::uint64_t blocks = count / B + (count % B != 0);
  const std::uint64_t all_blocks = total / B + (total % B != 0), first_block = first / B;
  const std::uint64_t stride = std::max<std::uint64_t>(1, all_blocks / 256);
  // The keys checked piece by piece, and the sample's blocks read alone: this pass reads only
  // the sample's colors (a stream borrowed from part files or spilled is read whole once, by the
  // coding pass, unless a PSNR is searched).
  for (std::uint64_t at = 0; mode == BlockKeys::kMorton && at < count; at += colors.block_colors())
    if (!keys_increase(keys, at, std::min(colors.block_colors(), count - at), options.block))
      return fail(ErrorCode::kInvalidArgument, "block: voxel codes not increasing within a block");
  // This range's share of the sample (the stream's blocks k·stride), as u64 colors, the colors
  // and (Morton keys) their codes; gathered on the root in stream order.
  std::vector<std::uint8_t> mine(8);
  {
    std::vector<Rgb8> c;
    std::vector<std::uint64_t> k;
    for (std::uint64_t g = (first_block + stride - 1) / stride * stride; g < first_block + blocks;
         g += stride) {
      const std::uint64_t b = g - first_block, at = c.size(), n = std::min(B, count - b * B);
      c.resize(at + n);
      VOXDAG_RETURN_IF_ERROR(colors.read(b * B, std::span<Rgb8>(c).subspan(at)));
      if (mode != BlockKeys::kMorton) continue;
      k.resize(at + n);
      keys(b * B, std::span<std::uint64_t>(k).subspan(at));
    }
    store_le<std::uint64_t>(mine.data(), c.size());
    const auto* cb = reinterpret_cast<const std::uint8_t*>(c.data());
    mine.insert(mine.end(), cb, cb + 3 * c.size());
    const auto* kb = reinterpret_cast<const std::uint8_t*>(k.data());
    mine.insert(mine.end(), kb, kb + 8 * k.size());
  }
  std::vector<Rgb8> sample_colors;
  std::vector<std::uint64_t> sample_codes;
  auto gathered = col.gather(std::move(mine), [&](int, std::vector<std::uint8_t> b) {
    const std::uint64_t n = load_le<std::uint64_t>(b.data());
    const std::size_t at = sample_colors.size();
    if (n == 0) return Result<void>{};  // a range holding none of the sample's blocks
    sample_colors.resize(at + n);
    bytes::copy_bytes(sample_colors.data() + at,
                      std::span<const std::uint8_t>(b).subspan(8, 3 * n));
    if (mode == BlockKeys::kMorton) {
      sample_codes.resize(at + n);
      bytes::copy_bytes(sample_codes.data() + at,
                        std::span<const std::uint8_t>(b).subspan(8 + 3 * n, 8 * n));
    }
    return Result<void>{};
  });
  VOXDAG_RETURN_IF_ERROR(gathered);
  Result<void> r;
  // The sample as a stream of its own: its block k is the stream's block k·stride.
  const BlockKeySource sample_keys =
      mode == BlockKeys::kMorton
          ? BlockKeySource([&sample_codes](std::uint64_t f, std::span<std::uint64_t> out) {
              std::copy_n(sample_codes.begin() + f, out.size(), out.begin());
            })
          : BlockKeySource();
  const std::uint64_t sample_blocks = sample_colors.size() / B + (sample_colors.size() % B != 0);
  const EncodeJob sample_job{sample_colors, sample_keys,   options,
                             mode,          sample_blocks, PositionTrees(sample_colors.size(), B)};
  PassStats sample;
  double step = options.step;
  if (col.root && options.psnr > 0) {
    step = search_step(sample_job, options.psnr, 1, sample);
  } else if (col.root) {
    sample = sampled_pass(sample_job, step, 1);
  }
  std::vector<std::uint8_t> step_bytes(8);
  store_le<double>(step_bytes.data(), step);
  col.broadcast(step_bytes);
  step = load_le<double>(step_bytes.data());
  const double target = 255.0 * 255.0 / std::pow(10.0, options.psnr / 10.0) * 3.0 * total;
  double sse = 0;
  for (int attempt = 0; options.psnr > 0; ++attempt) {
    const Quantizer quant = quantizer_for(options, step);
    sse = 0;
    r = colors.for_each_block([&](std::uint64_t at, std::span<const Rgb8> piece) {
      const PieceJob pj(piece, at, keys, options, mode);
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
    sse = col.sum(sse);  // integers again: every process gets the same sum
    if (sse <= target || attempt == 8 || step <= 0.02) break;
    step *= 0.97;
    if (col.root) sample = sampled_pass(sample_job, step, 1);
  }
  const Quantizer quant = quantizer_for(options, step);
  std::vector<std::uint8_t> tbytes =
      col.root ? table_of(options, sample) : std::vector<std::uint8_t>();
  col.broadcast(tbytes);
  const auto table = table_for_mode<ContextTable>(tbytes, !options.lossless);
  const auto ltable = table_for_mode<block::LosslessTable>(tbytes, options.lossless);
  detail::PayloadSection section;
  VOXDAG_RETURN_IF_ERROR(section.open(settings.spill, settings.spill_dir));
  std::vector<std::uint32_t> sizes, sums;
  sizes.reserve(col.root ? all_blocks : blocks);
  sums.reserve(col.root ? all_blocks : blocks);
  std::vector<std::vector<std::uint8_t>> coded;
  std::vector<Rgb8> decoded;
  r = colors.for_each_block([&](std::uint64_t at, std::span<const Rgb8> piece) -> Result<void> {
    const PieceJob pj(piece, at, keys, options, mode);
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
      block::encode_coefficients(*tree, qdc, sc.q, table, coded[b], block::format_of(options));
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
  // The other processes' blocks after the root's: u64 blocks, their sizes and checksums, bytes.
  std::vector<std::uint8_t> coded_range;
  if (!col.root) {
    coded_range.resize(8 + 8 * sizes.size());
    store_le<std::uint64_t>(coded_range.data(), sizes.size());
    bytes::copy_bytes(coded_range.data() + 8, std::span<const std::uint32_t>(sizes));
    bytes::copy_bytes(coded_range.data() + 8 + 4 * sizes.size(),
                      std::span<const std::uint32_t>(sums));
    EncodedPayload p;
    if (section.file()) p.append(section.file());
    VOXDAG_ASSIGN_OR_RETURN(const std::vector<std::uint8_t> f, detail::payload_bytes(p));
    coded_range.insert(coded_range.end(), f.begin(), f.end());
    coded_range.insert(coded_range.end(), section.memory().begin(), section.memory().end());
  }
  r = col.gather(std::move(coded_range), [&](int process, std::vector<std::uint8_t> b) {
    if (process == 0) return Result<void>{};
    const std::uint64_t n = load_le<std::uint64_t>(b.data());
    const std::uint8_t* at = b.data() + 8;
    sizes.insert(sizes.end(), reinterpret_cast<const std::uint32_t*>(at),
                 reinterpret_cast<const std::uint32_t*>(at) + n);
    sums.insert(sums.end(), reinterpret_cast<const std::uint32_t*>(at + 4 * n),
                reinterpret_cast<const std::uint32_t*>(at + 4 * n) + n);
    return section.append(at + 8 * n, b.size() - 8 - 8 * n);
  });
  VOXDAG_RETURN_IF_ERROR(r);
  if (!col.root) return EncodedPayload{};
  VOXDAG_RETURN_IF_ERROR(section.flush());
  if (sizes.size() != all_blocks)
    return fail(ErrorCode::kCorrupt, fmt::format("block: the ranges hold {} blocks, the stream {}",
                                                 sizes.size(), all_blocks));
  std::vector<std::uint8_t> head = payload_head(options, mode, total, quant, tbytes, sizes, sums);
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
