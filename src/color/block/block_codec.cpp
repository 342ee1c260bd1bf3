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
  block::build_block_tree(s.keys, s.tree);
  return s.tree;
}

// Quantizes block b at `quant`: fills s.q (and dc), returns the block's squared RGB error.
double quantize_block(const EncodeJob& job, std::uint64_t b, const Quantizer& quant, Scratch& s,
                      const BlockTree*& tree_out, Vec3i& qdc) {
  const std::uint64_t first = b * job.options.block;
  const std::size_t len = std::min<std::uint64_t>(job.options.block, job.colors.size() - first);
  const BlockTree& tree = tree_of(job, b, s);
  tree_out = &tree;
  s.leaves.resize(len);
  for (std::size_t i = 0; i < len; ++i) s.leaves[i] = to_ycocg(job.colors[first + i]);
  s.coefs.resize(tree.merges.size());
  Vec3f dc;
  block::forward(tree, s.leaves, dc, s.coefs, s.work);
  s.q.resize(tree.merges.size());
  s.recon.resize(len);
  block::quantize(tree, s.work, quant, qdc, s.q, s.recon, s.work2);
  double sse = 0;
  for (std::size_t i = 0; i < len; ++i) {
    const Rgb8 d = to_rgb(s.recon[i]), x = job.colors[first + i];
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
  return q;
}

// Squared RGB error over blocks first, first + stride, ... at `step`.
double sampled_sse(const EncodeJob& job, double step, std::uint64_t stride,
                   std::uint64_t& colors_out) {
  const Quantizer quant = quantizer_for(job.options, step);
  const std::uint64_t samples = (job.blocks + stride - 1) / stride;
  tbb::combinable<double> sse;
  tbb::combinable<std::uint64_t> colors;
  tbb::parallel_for(std::uint64_t{0}, samples, [&](std::uint64_t k) {
    const std::uint64_t b = k * stride;
    Scratch& s = scratch();
    const BlockTree* tree = nullptr;
    Vec3i qdc;
    sse.local() += quantize_block(job, b, quant, s, tree, qdc);
    colors.local() += tree->leaves;
  });
  colors_out = colors.combine(std::plus<>());
  return sse.combine(std::plus<>());
}

// The largest step whose sampled PSNR reaches the target (bisection in log step).
double search_step(const EncodeJob& job, double psnr) {
  const std::uint64_t stride = std::max<std::uint64_t>(1, job.blocks / 256);
  const double target_mse = 255.0 * 255.0 / std::pow(10.0, psnr / 10.0);
  double lo = std::log(0.05), hi = std::log(512.0);
  for (int it = 0; it < 14; ++it) {
    const double mid = 0.5 * (lo + hi);
    std::uint64_t n = 0;
    const double sse = sampled_sse(job, std::exp(mid), stride, n);
    if (sse <= target_mse * 3.0 * static_cast<double>(n)) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return std::exp(lo);
}

struct FullPass {
  ContextCounts counts;
  double sse = 0;
};

FullPass count_pass(const EncodeJob& job, const Quantizer& quant) {
  tbb::combinable<FullPass> acc;
  tbb::parallel_for(std::uint64_t{0}, job.blocks, [&](std::uint64_t b) {
    Scratch& s = scratch();
    const BlockTree* tree = nullptr;
    Vec3i qdc;
    FullPass& a = acc.local();
    a.sse += quantize_block(job, b, quant, s, tree, qdc);
    block::count_contexts(*tree, qdc, s.q, a.counts);
  });
  FullPass all;
  acc.combine_each([&](const FullPass& p) {
    all.counts.add(p.counts);
    all.sse += p.sse;
  });
  return all;
}

// Table entries as stored (u8) and as the coder uses them.
std::vector<std::uint8_t> table_bytes(const ContextTable& t) {
  std::vector<std::uint8_t> v(kContexts);
  for (std::size_t i = 0; i < kContexts; ++i)
    v[i] = static_cast<std::uint8_t>(std::clamp((t.p[i] - 8 + 8) / 16, 0, 255));
  return v;
}

ContextTable table_from_bytes(const std::uint8_t* p) {
  ContextTable t;
  for (std::size_t i = 0; i < kContexts; ++i) t.p[i] = static_cast<block::Prob>(16 * p[i] + 8);
  return t;
}

// ---- decoder -------------------------------------------------------------------------------

struct PayloadView {
  std::uint64_t count = 0, blocks = 0;
  std::uint32_t block = 0;
  BlockKeys keys = BlockKeys::kPositions;
  Quantizer quant;
  ContextTable table;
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
  if (load_le<std::uint32_t>(h + 4) != kBlockVersion)
    return fail(
        ErrorCode::kUnsupported,
        fmt::format("block colors: version {} (this build reads 1)", load_le<std::uint32_t>(h + 4)),
        {}, 4);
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
  if ((flags & ~1u) != 0 || load_le<std::uint16_t>(h + 22) != 0)
    return fail(ErrorCode::kCorrupt, "block colors: reserved flag bits set", {}, 21);
  v.quant.predict = (flags & 1u) != 0;
  for (int c = 0; c < 3; ++c) {
    const float s = load_le<float>(h + 24 + 4 * c);
    if (!(s >= 1e-3f && s <= 1e6f))
      return fail(ErrorCode::kCorrupt,
                  fmt::format("block colors: quantization step {} out of [0.001, 1e6]", s), {},
                  24 + 4 * c);
    v.quant.step[c] = s;
  }
  if (load_le<std::uint32_t>(h + 40) != 0)
    return fail(ErrorCode::kCorrupt, "block colors: reserved header word is not 0", {}, 40);
  if (load_le<std::uint32_t>(h + 36) != kContexts)
    return fail(ErrorCode::kCorrupt,
                fmt::format("block colors: table of {} entries, expected {}",
                            load_le<std::uint32_t>(h + 36), kContexts),
                {}, 36);
  v.blocks = count / v.block + (count % v.block != 0);
  const std::uint64_t index_at = kBlockHeaderBytes + kContexts;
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
  v.table = table_from_bytes(h + kBlockHeaderBytes);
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
    block::build_block_tree(s.keys, s.tree);
    tree = &s.tree;
  }
  s.q.resize(tree->merges.size());
  Vec3i qdc;
  const auto bytes = payload.subspan(v.offsets[b], v.offsets[b + 1] - v.offsets[b]);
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
    c.streams = false;
    c.lossless = false;
    c.gpu_decodable = false;
    c.uses_geometry = true;
    return c;
  }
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
    if (!opt) return tl::unexpected(opt.error());
    auto payload = encode_block_payload(colors, codes, *opt);
    if (!payload) return tl::unexpected(payload.error());
    if (payload->size() > out.size())
      return fail(ErrorCode::kInvalidArgument, "block output buffer smaller than encode_bound");
    std::memcpy(out.data(), payload->data(), payload->size());
    return payload->size();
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
                  fmt::format("unknown block option '{}' (known: psnr, step, block, round, "
                              "chroma, predict, keys)",
                              key));
    }
    if (!x) return tl::unexpected(x.error());
  }
  if (step_given && psnr_given)
    return fail(ErrorCode::kInvalidArgument, "block options psnr and step exclude each other");
  if (step_given) o.psnr = 0;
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
    tbb::combinable<bool> bad;
    tbb::parallel_for(std::uint64_t{0}, blocks, [&](std::uint64_t b) {
      Scratch& s = scratch();
      const std::uint64_t first = b * options.block;
      s.keys.resize(std::min<std::uint64_t>(options.block, count - first));
      keys(first, s.keys);
      for (std::size_t i = 1; i < s.keys.size(); ++i)
        if (s.keys[i] <= s.keys[i - 1]) bad.local() = true;
    });
    if (bad.combine(std::logical_or<>()))
      return fail(ErrorCode::kInvalidArgument, "block: voxel codes not increasing within a block");
  }
  EncodeJob job{colors, keys, options, mode, blocks, PositionTrees(count, options.block)};
  double step = options.psnr > 0 ? search_step(job, options.psnr) : options.step;
  if (options.psnr <= 0 && !(step > 0))
    return fail(ErrorCode::kInvalidArgument, "block: step must be positive");
  FullPass pass = count_pass(job, quantizer_for(options, step));
  if (options.psnr > 0) {
    // The sample's step may miss the target on the whole stream: shrink until it is met.
    const double target = 255.0 * 255.0 / std::pow(10.0, options.psnr / 10.0) * 3.0 * count;
    for (int i = 0; i < 8 && pass.sse > target && step > 0.02; ++i) {
      step *= 0.97;
      pass = count_pass(job, quantizer_for(options, step));
    }
  }
  const Quantizer quant = quantizer_for(options, step);
  const std::vector<std::uint8_t> tbytes = table_bytes(ContextTable::from_counts(pass.counts));
  const ContextTable table = table_from_bytes(tbytes.data());
  std::vector<std::vector<std::uint8_t>> coded(job.blocks);
  tbb::parallel_for(std::uint64_t{0}, job.blocks, [&](std::uint64_t b) {
    Scratch& s = scratch();
    const BlockTree* tree = nullptr;
    Vec3i qdc;
    quantize_block(job, b, quant, s, tree, qdc);
    block::encode_coefficients(*tree, qdc, s.q, table, coded[b]);
  });
  std::uint64_t data = 0;
  for (const auto& c : coded) data += c.size();
  const std::uint64_t index_at = kBlockHeaderBytes + kContexts;
  std::vector<std::uint8_t> out(index_at + job.blocks * kIndexEntryBytes + data);
  std::uint8_t* h = out.data();
  store_le<std::uint32_t>(h, kBlockMagic);
  store_le<std::uint32_t>(h + 4, kBlockVersion);
  store_le<std::uint64_t>(h + 8, count);
  store_le<std::uint32_t>(h + 16, options.block);
  h[20] = static_cast<std::uint8_t>(mode);
  h[21] = options.predict ? 1 : 0;
  store_le<std::uint16_t>(h + 22, 0);
  for (int c = 0; c < 3; ++c) store_le<float>(h + 24 + 4 * c, quant.step[c]);
  store_le<std::uint32_t>(h + 36, static_cast<std::uint32_t>(kContexts));
  std::memcpy(h + kBlockHeaderBytes, tbytes.data(), kContexts);
  store_le<std::uint32_t>(h + 40, 0);
  const std::uint64_t data_at = index_at + job.blocks * kIndexEntryBytes;
  std::uint64_t at = data_at;
  for (std::uint64_t b = 0; b < job.blocks; ++b) {
    store_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes,
                            static_cast<std::uint32_t>(coded[b].size()));
    store_le<std::uint32_t>(h + index_at + b * kIndexEntryBytes + 4, block_checksum(coded[b]));
    std::memcpy(h + at, coded[b].data(), coded[b].size());
    at += coded[b].size();
  }
  store_le<std::uint32_t>(h + 44, header_checksum(std::span(out).first(data_at)));
  if (report) {
    report->steps = quant.step;
    report->rgb_psnr = pass.sse == 0 ? std::numeric_limits<double>::infinity()
                                     : 10 * std::log10(255.0 * 255.0 * 3.0 * count / pass.sse);
    report->bytes = out.size();
  }
  return out;
}

Result<std::unique_ptr<ColorDecoder>> open_block_payload(std::span<const std::uint8_t> payload,
                                                         std::uint64_t count, BlockKeySource keys) {
  auto view = parse_payload(payload, count, static_cast<bool>(keys));
  if (!view) return tl::unexpected(view.error());
  return std::make_unique<BlockDecoder>(payload, std::move(*view), std::move(keys));
}

Result<void> verify_block_payload(std::span<const std::uint8_t> payload, std::uint64_t count,
                                  BlockKeySource keys) {
  auto view = parse_payload(payload, count, static_cast<bool>(keys));
  if (!view) return tl::unexpected(view.error());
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
  const std::uint64_t index_at = kBlockHeaderBytes + kContexts;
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
