// Decoding the block codec's payloads: one block, the ColorDecoder with its per-thread cache of
// decoded blocks, open and the deep check (see block_decoder.hpp and docs/codecs.md).
#include "block_decoder.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <vector>

#include <fmt/format.h>

#include "ycocg.hpp"

namespace voxdag::block {
namespace {

// Per-thread scratch of the decoder.
struct Scratch {
  std::vector<Vec3f> leaves, work;
  std::vector<Vec4f> nodes;
  std::vector<Vec3i> q;
  std::vector<std::uint64_t> keys;
  std::vector<std::uint32_t> classes;
  BlockTree tree;
  SplitTree split;
};

Scratch& scratch() {
  thread_local Scratch s;
  return s;
}

}  // namespace

bool decode_block(const PayloadView& v, std::span<const std::uint8_t> payload,
                  const PositionTrees& trees, const BlockKeySource& keys, std::uint64_t b,
                  std::span<Rgb8> out) {
  Scratch& s = scratch();
  const std::uint64_t first = b * v.block;
  const std::size_t len = out.size();
  const auto bytes = payload.subspan(v.offsets[b], v.offsets[b + 1] - v.offsets[b]);
  if (v.keys == BlockKeys::kMorton) {
    s.keys.resize(len);
    keys(first, s.keys);
  }
  if (!v.lossless && !v.quant.predict) {  // the fused pass (decode_values) on the split tree
    const SplitTree* split = &trees.split_of(b, v.blocks);
    if (v.keys == BlockKeys::kMorton) {
      build_split_tree(s.keys, s.split);
      split = &s.split;
    }
    s.nodes.resize(2 * len - 1);
    if (!decode_values(*split, bytes, v.table, v.quant.step, s.nodes, s.classes, v.format)) {
      std::fill(out.begin(), out.end(), Rgb8{0, 0, 0});
      return false;
    }
    const Vec4f* leaf = s.nodes.data();
    for (std::size_t i = 0; i < len; ++i) out[i] = to_rgb(leaf[i]);
    return true;
  }
  const BlockTree* tree = &trees.of(b, v.blocks);
  if (v.keys == BlockKeys::kMorton) {
    build_block_tree(s.keys, s.tree, v.quant.predict);
    tree = &s.tree;
  }
  if (v.lossless) {
    if (decode_lossless(*tree, bytes, v.ltable, out)) return true;
    std::fill(out.begin(), out.end(), Rgb8{0, 0, 0});
    return false;
  }
  s.q.resize(tree->merges.size());
  Vec3i qdc;
  if (!decode_coefficients(*tree, bytes, v.table, qdc, s.q, v.format)) {
    std::fill(out.begin(), out.end(), Rgb8{0, 0, 0});
    return false;
  }
  s.leaves.resize(len);
  reconstruct(*tree, qdc, s.q, v.quant, s.leaves, s.work);
  for (std::size_t i = 0; i < len; ++i) out[i] = to_rgb(s.leaves[i]);
  return true;
}

}  // namespace voxdag::block

namespace voxdag {
namespace {

using block::decode_block;
using block::parse_payload;
using block::PayloadView;
using block::PositionTrees;

std::atomic<std::uint64_t> next_decoder_id{1};

class BlockDecoder final : public ColorDecoder {
 public:
  BlockDecoder(std::span<const std::uint8_t> payload, PayloadView view, BlockKeySource keys)
      : payload_(payload),
        v_(std::move(view)),
        trees_(v_.count, v_.block),
        keys_(std::move(keys)),
        id_(next_decoder_id.fetch_add(1)),
        cache_slots_(std::clamp<std::uint32_t>((1u << 18) / v_.block, 8, kCacheSlots)) {}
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
           (trees_.full.merges.capacity() + trees_.last.merges.capacity()) * sizeof(block::Merge) +
           (trees_.full_split.splits.capacity() + trees_.last_split.splits.capacity()) *
               (sizeof(block::Split) + 4);
  }

 private:
  std::size_t block_len(std::uint64_t b) const {
    return static_cast<std::size_t>(std::min<std::uint64_t>(v_.block, v_.count - b * v_.block));
  }
  // The decoded colors of block b from this thread's cache: direct-mapped by block index
  // (consecutive blocks, i.e. nearby voxels in Morton order, never evict each other), 1024
  // slots, of which a decoder uses cache_slots_ (256 Ki colors' worth, 8 to 1024: 64 blocks of
  // 4096 colors, 512 of 512), each keyed by decoder id and block.
  std::span<const Rgb8> cached_block(std::uint64_t b) const {
    struct Entry {
      std::uint64_t owner = 0, block = 0;
      std::vector<Rgb8> colors;
    };
    thread_local std::array<Entry, kCacheSlots> cache;
    Entry& e = cache[b % cache_slots_];
    if (e.owner == id_ && e.block == b) return e.colors;
    e.owner = id_;
    e.block = b;
    e.colors.resize(block_len(b));
    decode_block(v_, payload_, trees_, keys_, b, e.colors);
    return e.colors;
  }
  static constexpr std::uint32_t kCacheSlots = 1024;
  std::span<const std::uint8_t> payload_;  // borrowed
  PayloadView v_;
  PositionTrees trees_;
  BlockKeySource keys_;
  std::uint64_t id_;
  std::uint32_t cache_slots_;  // slots of the per-thread cache this decoder uses
};
}  // namespace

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

}  // namespace voxdag
