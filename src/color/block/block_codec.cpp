// The "block" color codec: payload writer and reader, PSNR search, block index and decode cache
// (see block_codec.hpp and docs/codecs.md).
#include "block_codec.hpp"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include <fmt/format.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <xxhash.h>

#include "color/block/lossless_coder.hpp"
#include "color/block_stitch.hpp"  // detail::PayloadSection
#include "color/codec_options.hpp"
#include "core/bytes.hpp"  // bytes::load_le / store_le

namespace voxdag {
namespace {

using block::BlockTree;
using block::ContextCounts;
using block::ContextTable;
using block::kContexts;
using block::Quantizer;
using block::Vec3f;
using block::Vec3i;
using bytes::load_le;
using bytes::store_le;

constexpr std::size_t kIndexEntryBytes = 8;

// Entries of the payload's table: the lossy coder's contexts, or the lossless mode's.
constexpr std::size_t table_entries(bool lossless) {
  return lossless ? block::kLosslessContexts : kContexts;
}

inline Vec3f to_ycocg(Rgb8 c) {
  const float r = c.r, g = c.g, b = c.b;
  return {(r + 2 * g + b) * 0.25f, (r - b) * 0.5f, (2 * g - r - b) * 0.25f};
}

inline std::uint8_t to_u8(float v) {
  const float x = std::nearbyint(v);
  return static_cast<std::uint8_t>(x < 0 ? 0 : (x > 255 ? 255 : x));
}

inline Rgb8 to_rgb(const Vec3f& v) {
  return {to_u8(v[0] + v[1] - v[2]), to_u8(v[0] + v[2]), to_u8(v[0] - v[1] - v[2])};
}

inline std::uint32_t block_checksum(std::span<const std::uint8_t> bytes) {
  return static_cast<std::uint32_t>(XXH3_64bits(bytes.data(), bytes.size()));
}

// Low 32 bits of XXH3 over the header's first 44 bytes, then (seeded by that) table and index.
inline std::uint32_t header_checksum(std::span<const std::uint8_t> head) {
  const std::uint64_t seed = XXH3_64bits(head.data(), 44);
  return static_cast<std::uint32_t>(
      XXH3_64bits_withSeed(head.data() + kBlockHeaderBytes, head.size() - kBlockHeaderBytes, seed));
}

std::array<float, 3> steps_for(double step, double chroma) {
  return {static_cast<float>(step), static_cast<float>(step * chroma * std::sqrt(1.5)),
          static_cast<float>(step * chroma)};
}

// The merge trees of position-keyed blocks: one for full blocks, one for the last.
struct PositionTrees {
  BlockTree full, last;
  PositionTrees(std::uint64_t count, std::uint32_t block) {
    if (count == 0) return;
    full = block::position_tree(static_cast<std::uint32_t>(std::min<std::uint64_t>(count, block)));
    const auto rest = static_cast<std::uint32_t>(count % block);
    last = rest == 0 ? full : block::position_tree(rest);
  }
  const BlockTree& of(std::uint64_t b, std::uint64_t blocks) const {
    return b + 1 == blocks ? last : full;
  }
};

// Per-thread scratch of the encoder and decoder.
struct Scratch {
  std::vector<Vec3f> leaves, coefs, work, work2, recon;
  std::vector<Vec3i> q;
  std::vector<std::uint64_t> keys;
  BlockTree tree;
};

Scratch& scratch() {
  thread_local Scratch s;
  return s;
}

// ---- encoder -------------------------------------------------------------------------------

struct EncodeJob {
  std::span<const Rgb8> colors;
  const BlockKeySource& keys;
  const BlockOptions& options;
  BlockKeys mode = BlockKeys::kPositions;
  std::uint64_t blocks = 0;
  PositionTrees trees;
};

// The tree of block b (Morton keys: built into s.tree).
const BlockTree& tree_of(const EncodeJob& job, std::uint64_t b, Scratch& s) {
  if (job.mode == BlockKeys::kPositions) return job.trees.of(b, job.blocks);
  const std::uint64_t first = b * job.options.block;
  const std::size_t len = std::min<std::uint64_t>(job.options.block, job.colors.size() - first);
  s.keys.resize(len);
  job.keys(first, s.keys);
  block::build_block_tree(s.keys, s.tree, job.options.predict);
  return s.tree;
}

// Quantizes block b at `quant`: fills s.q (and dc), returns the block's squared RGB error.
double quantize_block(const EncodeJob& job, std::uint64_t b, const Quantizer& quant, Scratch& s,
                      const BlockTree*& tree_out, Vec3i& qdc, Rgb8* decoded = nullptr) {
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

// What a pass over some blocks measured at one step: squared RGB error, colors, context counts.
struct PassStats {
  ContextCounts counts;
  block::LosslessCounts lossless;  // the lossless mode's counts
  double sse = 0;
  std::uint64_t colors = 0;
  double psnr() const {
    if (sse <= 0) return std::numeric_limits<double>::infinity();
    return 10 * std::log10(255.0 * 255.0 * 3.0 * static_cast<double>(colors) / sse);
  }
};

// Quantizes blocks 0, stride, 2·stride, ... at `step` and counts their contexts.
PassStats sampled_pass(const EncodeJob& job, double step, std::uint64_t stride) {
  const Quantizer quant = quantizer_for(job.options, step);
  const std::uint64_t samples = (job.blocks + stride - 1) / stride;
  tbb::combinable<PassStats> acc;
  tbb::parallel_for(std::uint64_t{0}, samples, [&](std::uint64_t k) {
    const std::uint64_t b = k * stride;
    Scratch& s = scratch();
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
    block::count_contexts(*tree, qdc, s.q, a.counts);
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

// The largest step whose sampled PSNR reaches `psnr` (within 0.02 dB above it, or the best of
// 10 evaluations): PSNR is close to linear in log step, so a bracket of two evaluations and
// regula falsi (Illinois) in log step converge in a few passes over the sample. `stats` gets the
// sample's pass at the returned step (its context counts make the file's table).
double search_step(const EncodeJob& job, double psnr, std::uint64_t stride, PassStats& stats) {
  const double lo_bound = std::log(0.05), hi_bound = std::log(512.0);
  auto eval = [&](double x, PassStats& st) {
    st = sampled_pass(job, std::exp(x), stride);
    return std::min(st.psnr(), 200.0) - psnr;  // decreasing in x; >= 0 meets the target
  };
  double xl = std::log(3.0), xh = std::log(24.0);
  PassStats sl, sh;
  double fl = eval(xl, sl), fh = eval(xh, sh);
  while (fl < 0 && xl > lo_bound) {  // even the small step misses: go smaller
    xh = xl, fh = fl, sh = std::move(sl);
    xl = std::max(lo_bound, xl - std::log(4.0));
    fl = eval(xl, sl);
  }
  while (fh >= 0 && xh < hi_bound) {  // even the large step meets it: go larger
    xl = xh, fl = fh, sl = std::move(sh);
    xh = std::min(hi_bound, xh + std::log(4.0));
    fh = eval(xh, sh);
  }
  if (fl < 0 || fh >= 0) {  // at a bound of the step range
    stats = fh >= 0 ? std::move(sh) : std::move(sl);
    return std::exp(fh >= 0 ? xh : xl);
  }
  int side = 0;
  double excess = fl;  // the feasible end's true excess (fl may be halved by Illinois)
  for (int it = 0; it < 10 && excess > 0.02; ++it) {
    double x = xh - fh * (xh - xl) / (fh - fl);
    if (!(x > xl && x < xh)) x = 0.5 * (xl + xh);
    PassStats sx;
    const double fx = eval(x, sx);
    if (fx >= 0) {
      xl = x, fl = fx, excess = fx, sl = std::move(sx);
      if (side == -1) fh *= 0.5;  // Illinois: halve the stale end's value
      side = -1;
    } else {
      xh = x, fh = fx;
      if (side == 1) fl *= 0.5;
      side = 1;
    }
  }
  stats = std::move(sl);
  return std::exp(xl);
}

// Table entries as stored (u8) and as the coder uses them (ContextTable or LosslessTable).
template <class Table>
std::vector<std::uint8_t> table_bytes(const Table& t) {
  std::vector<std::uint8_t> v(t.p.size());
  for (std::size_t i = 0; i < t.p.size(); ++i)
    v[i] = static_cast<std::uint8_t>(std::clamp((t.p[i] - 8 + 8) / 16, 0, 255));
  return v;
}

template <class Table>
Table table_from_bytes(const std::uint8_t* p) {
  Table t;
  for (std::size_t i = 0; i < t.p.size(); ++i) t.p[i] = static_cast<block::Prob>(16 * p[i] + 8);
  return t;
}
// The table of the payload's mode from its stored bytes (the other mode's table stays default:
// the bytes hold one table, sized for the mode).
template <class Table>
Table table_for_mode(std::span<const std::uint8_t> bytes, bool mode) {
  return mode && bytes.size() >= Table{}.p.size() ? table_from_bytes<Table>(bytes.data()) : Table{};
}

// The bytes before the blocks: header, table and index (block sizes and checksums), with the
// header checksum.
std::vector<std::uint8_t> payload_head(const BlockOptions& options, BlockKeys mode,
                                       std::uint64_t count, const Quantizer& quant,
                                       std::span<const std::uint8_t> tbytes,
                                       std::span<const std::uint32_t> sizes,
                                       std::span<const std::uint32_t> sums) {
  const std::uint64_t index_at = kBlockHeaderBytes + tbytes.size();
  std::vector<std::uint8_t> out(index_at + sizes.size() * kIndexEntryBytes);
  std::uint8_t* h = out.data();
  store_le<std::uint32_t>(h, kBlockMagic);
  store_le<std::uint32_t>(h + 4, options.lossless ? kBlockVersion : 1);
  store_le<std::uint64_t>(h + 8, count);
  store_le<std::uint32_t>(h + 16, options.block);
  h[20] = static_cast<std::uint8_t>(mode);
  h[21] = options.lossless ? 2 : (options.predict ? 1 : 0);
  store_le<std::uint16_t>(h + 22, 0);
  for (int c = 0; c < 3; ++c) store_le<float>(h + 24 + 4 * c, quant.step[c]);
  store_le<std::uint32_t>(h + 36, static_cast<std::uint32_t>(tbytes.size()));
  store_le<std::uint32_t>(h + 40, 0);
  std::memcpy(h + kBlockHeaderBytes, tbytes.data(), tbytes.size());
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    store_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes, sizes[b]);
    store_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes + 4, sums[b]);
  }
  store_le<std::uint32_t>(h + 44, header_checksum(out));
  return out;
}

// The table bytes of the sample's counts (lossless or lossy contexts).
std::vector<std::uint8_t> table_of(const BlockOptions& options, const PassStats& sample) {
  return options.lossless ? table_bytes(block::LosslessTable::from_counts(sample.lossless))
                          : table_bytes(ContextTable::from_counts(sample.counts));
}

// Whether the Morton codes of every block of [first, first + n) increase (a stream's piece).
bool keys_increase(const BlockKeySource& keys, std::uint64_t first, std::uint64_t n,
                   std::uint32_t block) {
  const std::uint64_t blocks = n / block + (n % block != 0);
  tbb::combinable<bool> bad;
  tbb::parallel_for(std::uint64_t{0}, blocks, [&](std::uint64_t b) {
    Scratch& s = scratch();
    s.keys.resize(std::min<std::uint64_t>(block, n - b * block));
    keys(first + b * block, s.keys);
    for (std::size_t i = 1; i < s.keys.size(); ++i)
      if (s.keys[i] <= s.keys[i - 1]) bad.local() = true;
  });
  return !bad.combine(std::logical_or<>());
}

// ---- decoder -------------------------------------------------------------------------------

struct PayloadView {
  std::uint64_t count = 0, blocks = 0;
  std::uint32_t block = 0;
  BlockKeys keys = BlockKeys::kPositions;
  Quantizer quant;
  bool lossless = false;  // version 2: `ltable` instead of quant and table
  ContextTable table;
  block::LosslessTable ltable;
  std::vector<std::uint64_t> offsets;  // blocks + 1 byte offsets into the payload
};

Result<PayloadView> parse_payload(std::span<const std::uint8_t> p, std::uint64_t count,
                                  bool have_keys) {
  PayloadView v;
  if (p.size() < kBlockHeaderBytes) {
    return fail(ErrorCode::kTruncated,
                fmt::format("block colors: payload of {} bytes is shorter than its {}-byte header",
                            p.size(), kBlockHeaderBytes),
                {}, static_cast<std::int64_t>(p.size()));
  }
  const std::uint8_t* h = p.data();
  if (load_le<std::uint32_t>(h) != kBlockMagic)
    return fail(ErrorCode::kBadMagic, "block colors: bad magic (expected \"BLK1\")", {}, 0);
  const std::uint32_t version = load_le<std::uint32_t>(h + 4);
  if (version != 1 && version != kBlockVersion)
    return fail(ErrorCode::kUnsupported,
                fmt::format("block colors: version {} (this build reads 1 and 2)", version), {}, 4);
  v.count = load_le<std::uint64_t>(h + 8);
  if (v.count != count)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: payload holds {} colors, the scene {}", v.count, count),
                {}, 8);
  v.block = load_le<std::uint32_t>(h + 16);
  if (v.block < kBlockMinColors || v.block > kBlockMaxColors || (v.block & (v.block - 1)) != 0)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: block size {} is not a power of two in [{}, {}]",
                            v.block, kBlockMinColors, kBlockMaxColors),
                {}, 16);
  const std::uint8_t keys = h[20], flags = h[21];
  if (keys > 1)
    return fail(ErrorCode::kCorrupt, fmt::format("block colors: keys {} unknown", keys), {}, 20);
  v.keys = static_cast<BlockKeys>(keys);
  if (v.keys == BlockKeys::kMorton && !have_keys)
    return fail(ErrorCode::kUnsupported,
                "block colors: Morton-keyed payload needs the scene's geometry to decode", {}, 20);
  // Version 1: bit 0 (prediction); version 2 exactly bit 1 (lossless, never with prediction).
  if ((version == 1 && (flags & ~1u) != 0) || (version == 2 && flags != 2u) ||
      load_le<std::uint16_t>(h + 22) != 0)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: flags {:#x} invalid in version {} (reserved bits set)",
                            flags, version),
                {}, 21);
  v.quant.predict = (flags & 1u) != 0;
  v.lossless = (flags & 2u) != 0;
  for (int c = 0; c < 3; ++c) {
    const float s = load_le<float>(h + 24 + 4 * c);
    if (!(s >= 1e-3f && s <= 1e6f) || (v.lossless && s != 1.0f))
      return fail(ErrorCode::kCorrupt,
                  fmt::format("block colors: quantization step {} out of [0.001, 1e6] (1 when "
                              "lossless)",
                              s),
                  {}, 24 + 4 * c);
    v.quant.step[c] = s;
  }
  if (load_le<std::uint32_t>(h + 40) != 0)
    return fail(ErrorCode::kCorrupt, "block colors: reserved header word is not 0", {}, 40);
  const std::size_t entries = table_entries(v.lossless);
  if (load_le<std::uint32_t>(h + 36) != entries)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: table of {} entries, expected {}",
                            load_le<std::uint32_t>(h + 36), entries),
                {}, 36);
  v.blocks = count / v.block + (count % v.block != 0);
  const std::uint64_t index_at = kBlockHeaderBytes + entries;
  const std::uint64_t data_at = index_at + v.blocks * kIndexEntryBytes;
  if (p.size() < data_at)
    return fail(ErrorCode::kTruncated,
                fmt::format("block colors: payload of {} bytes ends inside its table or index of "
                            "{} blocks",
                            p.size(), v.blocks),
                {}, static_cast<std::int64_t>(p.size()));
  if (header_checksum(p.first(data_at)) != load_le<std::uint32_t>(h + 44))
    return fail(ErrorCode::kChecksum,
                "block colors: header checksum mismatch (header, table or index damaged)", {}, 44);
  if (v.lossless) {
    v.ltable = table_from_bytes<block::LosslessTable>(h + kBlockHeaderBytes);
  } else {
    v.table = table_from_bytes<ContextTable>(h + kBlockHeaderBytes);
  }
  v.offsets.resize(v.blocks + 1);
  std::uint64_t at = data_at;
  for (std::uint64_t b = 0; b < v.blocks; ++b) {
    v.offsets[b] = at;
    const std::uint64_t size = load_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes);
    if (size < 5 || size > p.size() - at)
      return fail(ErrorCode::kCorrupt,
                  fmt::format("block colors: block {} of {} bytes at byte {} runs past the "
                              "payload's {} bytes or is shorter than 5",
                              b, size, at, p.size()),
                  {}, static_cast<std::int64_t>(index_at + b * kIndexEntryBytes));
    const std::uint32_t sum = load_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes + 4);
    if (block_checksum(p.subspan(at, size)) != sum)
      return fail(ErrorCode::kChecksum,
                  fmt::format("block colors: checksum mismatch in block {} (bytes {}..{})", b, at,
                              at + size),
                  {}, static_cast<std::int64_t>(at));
    at += size;
  }
  v.offsets[v.blocks] = at;
  if (at != p.size())
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: {} trailing bytes after the last block", p.size() - at),
                {}, static_cast<std::int64_t>(at));
  return v;
}

// Decodes block b of a parsed payload into out (the block's colors). False when the coded bytes
// are inconsistent (then out holds black).
bool decode_block(const PayloadView& v, std::span<const std::uint8_t> payload,
                  const PositionTrees& trees, const BlockKeySource& keys, std::uint64_t b,
                  std::span<Rgb8> out) {
  Scratch& s = scratch();
  const std::uint64_t first = b * v.block;
  const std::size_t len = out.size();
  const BlockTree* tree = &trees.of(b, v.blocks);
  if (v.keys == BlockKeys::kMorton) {
    s.keys.resize(len);
    keys(first, s.keys);
    block::build_block_tree(s.keys, s.tree, v.quant.predict);
    tree = &s.tree;
  }
  const auto bytes = payload.subspan(v.offsets[b], v.offsets[b + 1] - v.offsets[b]);
  if (v.lossless) {
    if (block::decode_lossless(*tree, bytes, v.ltable, out)) return true;
    std::fill(out.begin(), out.end(), Rgb8{0, 0, 0});
    return false;
  }
  s.q.resize(tree->merges.size());
  Vec3i qdc;
  if (!block::decode_coefficients(*tree, bytes, v.table, qdc, s.q)) {
    std::fill(out.begin(), out.end(), Rgb8{0, 0, 0});
    return false;
  }
  s.leaves.resize(len);
  block::reconstruct(*tree, qdc, s.q, v.quant, s.leaves, s.work);
  for (std::size_t i = 0; i < len; ++i) out[i] = to_rgb(s.leaves[i]);
  return true;
}

std::atomic<std::uint64_t> next_decoder_id{1};

class BlockDecoder final : public ColorDecoder {
 public:
  BlockDecoder(std::span<const std::uint8_t> payload, PayloadView view, BlockKeySource keys)
      : payload_(payload),
        v_(std::move(view)),
        trees_(v_.count, v_.block),
        keys_(std::move(keys)),
        id_(next_decoder_id.fetch_add(1)) {}
  std::uint64_t size() const override { return v_.count; }
  Rgb8 at(std::uint64_t i) const override {
    const std::uint64_t b = i / v_.block;
    return cached_block(b)[i - b * v_.block];
  }
  void decode(std::uint64_t first, std::span<Rgb8> out) const override {
    std::uint64_t i = first;
    std::size_t o = 0;
    while (o < out.size()) {
      const std::uint64_t b = i / v_.block, start = b * v_.block;
      const std::size_t len = block_len(b);
      const std::size_t skip = i - start, take = std::min(len - skip, out.size() - o);
      if (skip == 0 && take == len) {
        decode_block(v_, payload_, trees_, keys_, b, out.subspan(o, len));
      } else {
        const std::span<const Rgb8> c = cached_block(b);
        std::copy_n(c.begin() + skip, take, out.begin() + o);
      }
      i += take;
      o += take;
    }
  }
  std::size_t memory_bytes() const override {
    return payload_.size() + v_.offsets.capacity() * 8 +
           (trees_.full.merges.capacity() + trees_.last.merges.capacity()) * sizeof(block::Merge);
  }

 private:
  std::size_t block_len(std::uint64_t b) const {
    return static_cast<std::size_t>(std::min<std::uint64_t>(v_.block, v_.count - b * v_.block));
  }
  // The decoded colors of block b from this thread's cache (8 blocks, round robin).
  std::span<const Rgb8> cached_block(std::uint64_t b) const {
    struct Entry {
      std::uint64_t owner = 0, block = 0;
      std::vector<Rgb8> colors;
    };
    struct Cache {
      std::array<Entry, 8> e;
      unsigned next = 0;
    };
    thread_local Cache cache;
    for (Entry& e : cache.e)
      if (e.owner == id_ && e.block == b) return e.colors;
    Entry& e = cache.e[cache.next];
    cache.next = (cache.next + 1) % cache.e.size();
    e.owner = id_;
    e.block = b;
    e.colors.resize(block_len(b));
    decode_block(v_, payload_, trees_, keys_, b, e.colors);
    return e.colors;
  }
  std::span<const std::uint8_t> payload_;  // borrowed
  PayloadView v_;
  PositionTrees trees_;
  BlockKeySource keys_;
  std::uint64_t id_;
};

// ---- streaming encoder ---------------------------------------------------------------------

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

// The payload encode_block_payload writes for a stream's colors, read piece by piece, by one of
// the processes of `col`, each holding one range of whole blocks (one process: the stream):
// a pass checking the keys, the search's sample (every stride-th block of the whole stream)
// read alone and gathered on the root, the search there and its step broadcast; where a PSNR is
// asked, a quantization pass over each range per attempt with the squared errors summed over the
// processes (the in-memory encoder's retries, measured before coding); the table of the root's
// sample broadcast; then one coding pass appending the blocks to a PayloadSection (a temporary
// file when settings.spill) and calling settings.compare per piece; the other processes' block
// sizes, checksums and bytes gathered on the root after its own. Memory: the sample (~256
// blocks of colors and keys, on the root), one piece's coded blocks and decoded colors, 8 bytes
// of index per block (the root: of the whole stream).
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
    sample_colors.resize(at + n);
    std::memcpy(sample_colors.data() + at, b.data() + 8, 3 * n);
    if (mode == BlockKeys::kMorton) {
      sample_codes.resize(at + n);
      std::memcpy(sample_codes.data() + at, b.data() + 8 + 3 * n, 8 * n);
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
        acc.local() += quantize_block(pj.job, b, quant, scratch(), tree, qdc);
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
      Scratch& sc = scratch();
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
  // The other processes' blocks after the root's: u64 blocks, their sizes and checksums, bytes.
  std::vector<std::uint8_t> coded_range;
  if (!col.root) {
    coded_range.resize(8 + 8 * sizes.size());
    store_le<std::uint64_t>(coded_range.data(), sizes.size());
    std::memcpy(coded_range.data() + 8, sizes.data(), 4 * sizes.size());
    std::memcpy(coded_range.data() + 8 + 4 * sizes.size(), sums.data(), 4 * sums.size());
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

// ---- options -------------------------------------------------------------------------------

Result<double> parse_number(std::string_view key, std::string_view value, double lo, double hi) {
  double x = 0;
  const auto r = std::from_chars(value.data(), value.data() + value.size(), x);
  if (r.ec != std::errc() || r.ptr != value.data() + value.size() || !(x >= lo && x <= hi))
    return fail(
        ErrorCode::kInvalidArgument,
        fmt::format("block option {}={}: expected a number in [{}, {}]", key, value, lo, hi));
  return x;
}

class BlockCodec final : public ColorCodec {
 public:
  std::string_view name() const override { return "block"; }
  CodecCapabilities capabilities() const override {
    CodecCapabilities c;
    c.random_access = false;  // at() decodes a whole block (cached per thread)
    c.streams = true;         // encode_stream: sample pass, quantization passes, coding pass
    c.lossless = false;
    c.gpu_decodable = false;
    c.uses_geometry = true;
    return c;
  }
  // block:lossless (payload version 2); auto:lossless measures it (color/auto_codec.hpp).
  std::optional<std::string> lossless_options() const override { return "lossless"; }
  std::size_t encode_bound(std::uint64_t count) const override {
    // Header, table, index at the smallest block size, and per color at most 3 x (zero, sign,
    // two flags, a 22-bit Exp-Golomb code of 45 bits) = 147 bits; 64 per block for the DC and
    // the coder's flush.
    const std::uint64_t blocks = count / kBlockMinColors + 1;
    return kBlockHeaderBytes + kContexts + blocks * (kIndexEntryBytes + 64) + count * 19;
  }
  Result<std::size_t> encode(std::span<const Rgb8> colors, std::string_view options,
                             std::span<std::uint8_t> out) const override {
    return encode_with_codes(colors, options, {}, out);
  }
  Result<std::size_t> encode_with_codes(std::span<const Rgb8> colors, std::string_view options,
                                        const SlotCodes& codes,
                                        std::span<std::uint8_t> out) const override {
    auto opt = parse_block_options(options);
    VOXDAG_RETURN_IF_ERROR(opt);
    auto payload = encode_block_payload(colors, codes, *opt);
    VOXDAG_RETURN_IF_ERROR(payload);
    if (payload->size() > out.size())
      return fail(ErrorCode::kInvalidArgument, "block output buffer smaller than encode_bound");
    std::memcpy(out.data(), payload->data(), payload->size());
    return payload->size();
  }
  Result<EncodedPayload> encode_stream(std::shared_ptr<const ColorStream> colors,
                                       std::string_view options,
                                       const StreamEncodeSettings& settings) const override {
    auto opt = parse_block_options(options);
    VOXDAG_RETURN_IF_ERROR(opt);
    return encode_block_range(*colors, 0, colors->size(), *opt, settings, RangeCollective{});
  }
  // Ranges of whole blocks encode apart once the root's sample has fixed the step and table.
  std::uint64_t range_unit(std::string_view options) const override {
    auto opt = parse_block_options(options);
    return opt ? opt->block : 0;
  }
  Result<EncodedPayload> encode_range(std::shared_ptr<const ColorStream> range, std::uint64_t first,
                                      std::uint64_t total, std::string_view options,
                                      const StreamEncodeSettings& settings,
                                      const RangeCollective& collective) const override {
    auto opt = parse_block_options(options);
    VOXDAG_RETURN_IF_ERROR(opt);
    return encode_block_range(*range, first, total, *opt, settings, collective);
  }
  Result<std::unique_ptr<ColorDecoder>> open(std::span<const std::uint8_t> payload,
                                             std::uint64_t count) const override {
    return open_block_payload(payload, count);
  }
  Result<std::unique_ptr<ColorDecoder>> open_with_codes(std::span<const std::uint8_t> payload,
                                                        std::uint64_t count,
                                                        SlotCodes codes) const override {
    return open_block_payload(payload, count, std::move(codes));
  }
};

}  // namespace

Result<BlockOptions> parse_block_options(std::string_view options) {
  BlockOptions o;
  bool step_given = false, psnr_given = false;
  for (const auto& [key, value, has_value] : detail::split_codec_options(options)) {
    if (key == "lossless") {  // "lossless", "lossless=1" or "lossless=0"
      if (has_value && value != "0" && value != "1")
        return fail(ErrorCode::kInvalidArgument,
                    fmt::format("block option lossless={}: expected 0 or 1", value));
      o.lossless = !has_value || value == "1";
      continue;
    }
    if (!has_value)
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("block option '{}' needs a value (e.g. psnr=38.5)", key));
    Result<double> x = 0.0;
    if (key == "psnr") {
      x = parse_number(key, value, 10, 99);
      if (x) o.psnr = *x, psnr_given = true;
    } else if (key == "step") {
      x = parse_number(key, value, 0.05, 10000);
      if (x) o.step = *x, step_given = true;
    } else if (key == "block") {
      x = parse_number(key, value, kBlockMinColors, kBlockMaxColors);
      if (x) {
        o.block = static_cast<std::uint32_t>(*x);
        if (o.block != *x || (o.block & (o.block - 1)) != 0)
          return fail(
              ErrorCode::kInvalidArgument,
              fmt::format("block option block={}: expected a power of two in [64, 65536]", value));
      }
    } else if (key == "round") {
      x = parse_number(key, value, 0, 0.5);
      if (x) o.rounding = *x;
    } else if (key == "chroma") {
      x = parse_number(key, value, 0.25, 8);
      if (x) o.chroma = *x;
    } else if (key == "predict") {
      if (value != "0" && value != "1")
        return fail(ErrorCode::kInvalidArgument,
                    fmt::format("block option predict={}: expected 0 or 1", value));
      o.predict = value == "1";
    } else if (key == "keys") {
      if (value != "position" && value != "morton" && value != "auto")
        return fail(ErrorCode::kInvalidArgument,
                    fmt::format("block option keys={}: expected position, morton or auto", value));
      if (value == "auto") {
        o.keys.reset();
      } else {
        o.keys = value == "morton" ? BlockKeys::kMorton : BlockKeys::kPositions;
      }
    } else {
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("unknown block option '{}' (known: psnr, step, lossless, block, "
                              "round, chroma, predict, keys)",
                              key));
    }
    VOXDAG_RETURN_IF_ERROR(x);
  }
  if (step_given && psnr_given)
    return fail(ErrorCode::kInvalidArgument, "block options psnr and step exclude each other");
  if (step_given) o.psnr = 0;
  if (o.lossless) {
    if (step_given || psnr_given || o.predict)
      return fail(ErrorCode::kInvalidArgument,
                  "block option lossless excludes psnr, step and predict=1");
    o.psnr = 0;
    o.step = 1;
  }
  return o;
}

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
      Scratch& s = scratch();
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
      block::encode_coefficients(*tree, qdc, s.q, table, coded[b]);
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

Result<std::unique_ptr<ColorDecoder>> open_block_payload(std::span<const std::uint8_t> payload,
                                                         std::uint64_t count, BlockKeySource keys) {
  auto view = parse_payload(payload, count, static_cast<bool>(keys));
  VOXDAG_RETURN_IF_ERROR(view);
  return std::make_unique<BlockDecoder>(payload, std::move(*view), std::move(keys));
}

Result<void> verify_block_payload(std::span<const std::uint8_t> payload, std::uint64_t count,
                                  BlockKeySource keys) {
  auto view = parse_payload(payload, count, static_cast<bool>(keys));
  VOXDAG_RETURN_IF_ERROR(view);
  const PositionTrees trees(view->count, view->block);
  std::vector<Rgb8> colors(view->block);
  for (std::uint64_t b = 0; b < view->blocks; ++b) {
    const std::size_t len = std::min<std::uint64_t>(view->block, count - b * view->block);
    if (!decode_block(*view, payload, trees, keys, b, std::span(colors).first(len)))
      return fail(ErrorCode::kCorrupt,
                  fmt::format("block colors: block {} (bytes {}..{}) does not decode", b,
                              view->offsets[b], view->offsets[b + 1]),
                  {}, static_cast<std::int64_t>(view->offsets[b]));
  }
  return {};
}

bool block_payload_fix_checksums(std::span<std::uint8_t> p) {
  if (p.size() < kBlockHeaderBytes) return false;
  std::uint8_t* h = p.data();
  const std::uint64_t count = load_le<std::uint64_t>(h + 8);
  const std::uint32_t block = load_le<std::uint32_t>(h + 16);
  if (block < kBlockMinColors || (block & (block - 1)) != 0 || block > kBlockMaxColors)
    return false;
  const std::uint64_t blocks = count / block + (count % block != 0);
  const std::uint64_t index_at =
      kBlockHeaderBytes + table_entries(load_le<std::uint32_t>(h + 4) == 2);
  if (blocks > p.size() / kIndexEntryBytes) return false;
  const std::uint64_t data_at = index_at + blocks * kIndexEntryBytes;
  if (p.size() < data_at) return false;
  std::uint64_t at = data_at;
  for (std::uint64_t b = 0; b < blocks; ++b) {
    const std::uint64_t size = load_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes);
    if (size > p.size() - at) break;
    store_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes + 4,
                            block_checksum(p.subspan(at, size)));
    at += size;
  }
  store_le<std::uint32_t>(h + 44, header_checksum(p.first(data_at)));
  return true;
}

const ColorCodec& block_codec() {
  static const BlockCodec codec;
  return codec;
}

}  // namespace voxdag
