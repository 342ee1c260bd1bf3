// The block codec's encoder: quantization and sampling passes, the table, and the in-memory
// encode (see block_encoder.hpp and docs/codecs.md).
#include "block_encoder.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include <fmt/format.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include "block_payload.hpp"
#include "block_search.hpp"
#include "ycocg.hpp"

namespace voxdag::block {

EncodeScratch& encode_scratch() {
  thread_local EncodeScratch s;
  return s;
}

std::array<float, 3> steps_for(double step, double chroma) {
  return {static_cast<float>(step), static_cast<float>(step * chroma * std::sqrt(1.5)),
          static_cast<float>(step * chroma)};
}

// The tree of block b (Morton keys: built into s.tree).
const BlockTree& tree_of(const EncodeJob& job, std::uint64_t b, EncodeScratch& s) {
  if (job.mode == BlockKeys::kPositions) return job.trees.of(b, job.blocks);
  const std::uint64_t first = b * job.options.block;
  const std::size_t len = std::min<std::uint64_t>(job.options.block, job.colors.size() - first);
  s.keys.resize(len);
  job.keys(first, s.keys);
  block::build_block_tree(s.keys, s.tree, job.options.predict);
  return s.tree;
}

// Quantizes block b at `quant`: fills s.q (and dc), returns the block's squared RGB error.
double quantize_block(const EncodeJob& job, std::uint64_t b, const Quantizer& quant,
                      EncodeScratch& s, const BlockTree*& tree_out, Vec3i& qdc, Rgb8* decoded) {
  const std::uint64_t first = b * job.options.block;
  const std::size_t len = std::min<std::uint64_t>(job.options.block, job.colors.size() - first);
  const BlockTree& tree = tree_of(job, b, s);
  tree_out = &tree;
  s.q.resize(tree.merges.size());
  s.leaves.resize(len);
  for (std::size_t i = 0; i < len; ++i) s.leaves[i] = to_ycocg(job.colors[first + i]);
  s.coefs.resize(tree.merges.size());
  Vec3f dc;
  block::forward(tree, s.leaves, dc, s.coefs, s.work);
  s.recon.resize(len);
  block::quantize(tree, s.work, quant, qdc, s.q, s.recon, s.work2);
  double sse = 0;
  for (std::size_t i = 0; i < len; ++i) {
    const Rgb8 d = to_rgb(s.recon[i]), x = job.colors[first + i];
    if (decoded) decoded[i] = d;
    const int dr = int(d.r) - x.r, dg = int(d.g) - x.g, db = int(d.b) - x.b;
    sse += dr * dr + dg * dg + db * db;
  }
  return sse;
}

Quantizer quantizer_for(const BlockOptions& o, double step) {
  Quantizer q;
  q.step = steps_for(step, o.chroma);
  q.rounding = static_cast<float>(o.rounding);
  q.predict = o.predict;
  if (o.lossless) q.step = {1, 1, 1};
  return q;
}

double PassStats::psnr() const {
  if (sse <= 0) return std::numeric_limits<double>::infinity();
  return 10 * std::log10(255.0 * 255.0 * 3.0 * static_cast<double>(colors) / sse);
}

// Quantizes blocks 0, stride, 2·stride, ... at `step` and counts their contexts.
PassStats sampled_pass(const EncodeJob& job, double step, std::uint64_t stride) {
  const Quantizer quant = quantizer_for(job.options, step);
  const std::uint64_t samples = (job.blocks + stride - 1) / stride;
  tbb::combinable<PassStats> acc;
  tbb::parallel_for(std::uint64_t{0}, samples, [&](std::uint64_t k) {
    const std::uint64_t b = k * stride;
    EncodeScratch& s = encode_scratch();
    PassStats& a = acc.local();
    if (job.options.lossless) {
      const BlockTree& tree = tree_of(job, b, s);
      block::count_lossless(tree, job.colors.subspan(b * job.options.block, tree.leaves),
                            a.lossless);
      a.colors += tree.leaves;
      return;
    }
    const BlockTree* tree = nullptr;
    Vec3i qdc;
    a.sse += quantize_block(job, b, quant, s, tree, qdc);
    a.colors += tree->leaves;
    block::count_contexts(*tree, qdc, s.q, a.counts, format_of(job.options));
  });
  PassStats all;
  acc.combine_each([&](const PassStats& p) {
    all.counts.add(p.counts);
    all.lossless.add(p.lossless);
    all.sse += p.sse;
    all.colors += p.colors;
  });
  return all;
}

// The sample of the PSNR search and of the context table: every stride-th block, about 256.
std::uint64_t sample_stride(const EncodeJob& job) {
  return std::max<std::uint64_t>(1, job.blocks / 256);
}

// The table bytes of the sample's counts (lossless or lossy contexts).
std::vector<std::uint8_t> table_of(const BlockOptions& options, const PassStats& sample) {
  return options.lossless ? table_bytes(block::LosslessTable::from_counts(sample.lossless),
                                        table_entries(kBlockVersion))
                          : table_bytes(ContextTable::from_counts(sample.counts),
                                        table_entries(options.version));
}

// Whether the Morton codes of every block of [first, first + n) increase (a stream's piece).
bool keys_increase(const BlockKeySource& keys, std::uint64_t first, std::uint64_t n,
                   std::uint32_t block) {
  const std::uint64_t blocks = n / block + (n % block != 0);
  tbb::combinable<bool> bad;
  tbb::parallel_for(std::uint64_t{0}, blocks, [&](std::uint64_t b) {
    EncodeScratch& s = encode_scratch();
    s.keys.resize(std::min<std::uint64_t>(block, n - b * block));
    keys(first + b * block, s.keys);
    for (std::size_t i = 1; i < s.keys.size(); ++i)
      if (s.keys[i] <= s.keys[i - 1]) bad.local() = true;
  });
  return !bad.combine(std::logical_or<>());
}
}  // namespace voxdag::block

namespace voxdag {

using block::block_checksum;
using block::BlockTree;
using block::ContextTable;
using block::encode_scratch;
using block::EncodeJob;
using block::EncodeScratch;
using block::keys_increase;
using block::PassStats;
using block::payload_head;
using block::PositionTrees;
using block::quantize_block;
using block::Quantizer;
using block::quantizer_for;
using block::sample_stride;
using block::sampled_pass;
using block::search_step;
using block::table_for_mode;
using block::table_of;
using block::Vec3i;

Result<std::vector<std::uint8_t>> encode_block_payload(std::span<const Rgb8> colors,
                                                       const BlockKeySource& keys,
                                                       const BlockOptions& options,
                                                       BlockEncodeReport* report) {
  const std::uint64_t count = colors.size();
  const BlockKeys mode = options.keys.value_or(keys ? BlockKeys::kMorton : BlockKeys::kPositions);
  const std::uint64_t blocks = count / options.block + (count % options.block != 0);
  if (mode == BlockKeys::kMorton) {
    if (!keys)
      return fail(ErrorCode::kInvalidArgument,
                  "block option keys=morton needs the voxels' codes (leaf colors of a scene)");
    if (!keys_increase(keys, 0, count, options.block))
      return fail(ErrorCode::kInvalidArgument, "block: voxel codes not increasing within a block");
  }
  EncodeJob job{colors, keys, options, mode, blocks, PositionTrees(count, options.block)};
  if (options.psnr <= 0 && !(options.step > 0))
    return fail(ErrorCode::kInvalidArgument, "block: step must be positive");
  // The step (searched on the sample, or given) and the sample's context counts at that step,
  // which make the file's table; then one coding pass over every block. Where the sample's step
  // misses the target on the whole stream, shrink it by 3 % and code again (at most 8 times).
  PassStats sample;
  double step = options.step;
  if (options.psnr > 0) {
    step = search_step(job, options.psnr, sample_stride(job), sample);
  } else {
    sample = sampled_pass(job, step, sample_stride(job));
  }
  const double target = 255.0 * 255.0 / std::pow(10.0, options.psnr / 10.0) * 3.0 * count;
  Quantizer quant;
  std::vector<std::uint8_t> tbytes;
  std::vector<std::vector<std::uint8_t>> coded(job.blocks);
  double sse = 0;
  for (int attempt = 0;; ++attempt) {
    quant = quantizer_for(options, step);
    tbytes = table_of(options, sample);
    const auto table = table_for_mode<ContextTable>(tbytes, !options.lossless);
    const auto ltable = table_for_mode<block::LosslessTable>(tbytes, options.lossless);
    tbb::combinable<double> acc;
    tbb::parallel_for(std::uint64_t{0}, job.blocks, [&](std::uint64_t b) {
      EncodeScratch& s = encode_scratch();
      coded[b].clear();
      if (options.lossless) {
        const BlockTree& tree = tree_of(job, b, s);
        block::encode_lossless(tree, colors.subspan(b * options.block, tree.leaves), ltable,
                               coded[b]);
        return;
      }
      const BlockTree* tree = nullptr;
      Vec3i qdc;
      acc.local() += quantize_block(job, b, quant, s, tree, qdc);
      block::encode_coefficients(*tree, qdc, s.q, table, coded[b], block::format_of(options));
    });
    sse = acc.combine(std::plus<>());
    if (options.psnr <= 0 || sse <= target || attempt == 8 || step <= 0.02) break;
    step *= 0.97;
    sample = sampled_pass(job, step, sample_stride(job));
  }
  std::vector<std::uint32_t> sizes(job.blocks), sums(job.blocks);
  std::uint64_t data = 0;
  for (std::uint64_t b = 0; b < job.blocks; ++b) {
    sizes[b] = static_cast<std::uint32_t>(coded[b].size());
    sums[b] = block_checksum(coded[b]);
    data += coded[b].size();
  }
  std::vector<std::uint8_t> out = payload_head(options, mode, count, quant, tbytes, sizes, sums);
  out.reserve(out.size() + data);
  for (const auto& c : coded) out.insert(out.end(), c.begin(), c.end());
  if (report) {
    report->steps = quant.step;
    report->rgb_psnr = sse == 0 ? std::numeric_limits<double>::infinity()
                                : 10 * std::log10(255.0 * 255.0 * 3.0 * count / sse);
    report->bytes = out.size();
  }
  return out;
}

}  // namespace voxdag
