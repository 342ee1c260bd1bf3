// libFuzzer target for the block codec's decoder behind its checksums (fuzz_codec_block covers
// open() itself, where almost every mutation fails a checksum). Input byte 0 % 3 picks the mode:
//   0:    payload — bytes 1..4 the color count, byte 5 bit 0 whether Morton keys come from the
//         input's own bytes, the rest a payload whose checksums are rewritten to match
//         (block_payload_fix_checksums) before open(); an accepted payload must decode the same
//         through at() and decode(), and verify_block_payload must not crash.
//   1:    coefficients — bytes 1..2 the block size n (1..4096), byte 3 bit 0 the framing
//         (compact when set), bit 1 version 4's merge flags (with the compact framing), the rest
//         one coded block given to decode_coefficients over the position tree of n; on success,
//         reconstruct() runs. The fused decoder (decode_values) must give the same verdict and,
//         without prediction, bit-identical leaves.
//   2:    lossless — bytes 1..2 the block size n, the rest one block of the lossless mode given to
//         decode_lossless over the position tree of n (uniform table); on success it is coded
//         again from the decoded colors, and that decodes to the same colors.
#include <cstdint>
#include <cstring>
#include <vector>

#include "color/block/block_codec.hpp"
#include "color/block/block_transform.hpp"
#include "color/block/coef_coder.hpp"
#include "color/block/lossless_coder.hpp"
#include "fuzz_util.hpp"

namespace voxdag::fuzz {
namespace {

void payload_mode(Bytes& in) {
  const std::uint32_t count = in.u32() % (1u << 18);
  const bool morton = (in.u8() & 1) != 0;
  const auto rest = in.rest();
  std::vector<std::uint8_t> p(rest.begin(), rest.end());
  block_payload_fix_checksums(p);
  // Keys: increasing codes with gaps taken from the count (any increasing keys are valid input).
  SlotCodes keys;
  if (morton) {
    keys = [count](std::uint64_t first, std::span<std::uint64_t> out) {
      for (std::size_t i = 0; i < out.size(); ++i) out[i] = (first + i) * (3 + count % 7);
    };
  }
  (void)verify_block_payload(p, count, keys);
  auto d = open_block_payload(p, count, keys);
  if (!d) {
    VOXDAG_FUZZ_CHECK(d.error().code != ErrorCode::kOk && d.error().offset >= 0);
    return;
  }
  std::vector<Rgb8> seq(count);
  (*d)->decode(0, seq);
  for (std::uint64_t i = 0; i < count; ++i) VOXDAG_FUZZ_CHECK((*d)->at(i) == seq[i]);
}

// Bytes 1..2 as a block size n in 1..4096, and the position tree of n (cached per size).
const block::BlockTree& tree_from(Bytes& in) {
  const std::uint32_t lo = in.u8(), hi = in.u8();
  const std::uint32_t n = 1 + (lo | hi << 8) % 4096;
  static thread_local std::vector<block::BlockTree> trees(4097);
  block::BlockTree& tree = trees[n];
  if (tree.leaves != n) tree = block::position_tree(n);
  return tree;
}

void coefficient_mode(Bytes& in) {
  const block::BlockTree& tree = tree_from(in);
  const std::uint32_t n = tree.leaves;
  const std::uint8_t how = in.u8();
  const block::CoefFormat format =
      (how & 2) != 0
          ? block::kMergeFlagFormat
          : block::CoefFormat((how & 1) != 0 ? block::Framing::kCompact : block::Framing::kLzma);
  const auto rest = in.rest();
  block::Vec3i dc;
  std::vector<block::Vec3i> q(tree.merges.size());
  const block::ContextTable table = block::ContextTable::uniform();
  // The fused decoder (decode_values) must agree with the two-pass one on every input: the same
  // verdict and, without prediction, bit-identical leaves.
  block::Quantizer plain;
  plain.predict = false;
  plain.step = {1.5f, 2.0f, 0.75f};
  static thread_local std::vector<block::SplitTree> splits(4097);
  block::SplitTree& split = splits[n];
  if (split.leaves != n) split = block::position_split_tree(n);
  std::vector<block::Vec4f> nodes(2 * n - 1);
  std::vector<std::uint32_t> classes;
  const bool fused = block::decode_values(split, rest, table, plain.step, nodes, classes, format);
  const bool ok = block::decode_coefficients(tree, rest, table, dc, q, format);
  VOXDAG_FUZZ_CHECK(fused == ok);
  if (!ok) return;
  block::Quantizer quant;
  std::vector<block::Vec3f> leaves(n), work;
  block::reconstruct(tree, dc, q, quant, leaves, work);
  block::reconstruct(tree, dc, q, plain, leaves, work);
  for (std::uint32_t i = 0; i < n; ++i)
    VOXDAG_FUZZ_CHECK(std::memcmp(leaves[i].data(), &nodes[i], sizeof(block::Vec3f)) == 0);
}

void lossless_mode(Bytes& in) {
  const block::BlockTree& tree = tree_from(in);
  const std::uint32_t n = tree.leaves;
  const auto rest = in.rest();
  const auto table = block::LosslessTable::uniform();
  std::vector<Rgb8> colors(n), again(n);
  if (!block::decode_lossless(tree, rest, table, colors)) return;
  std::vector<std::uint8_t> coded;
  block::encode_lossless(tree, colors, table, coded);
  VOXDAG_FUZZ_CHECK(block::decode_lossless(tree, coded, table, again));
  VOXDAG_FUZZ_CHECK(again == colors);
}

}  // namespace
}  // namespace voxdag::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  voxdag::fuzz::Bytes in(data, size);
  switch (in.u8() % 3) {
    case 0:
      voxdag::fuzz::payload_mode(in);
      break;
    case 1:
      voxdag::fuzz::coefficient_mode(in);
      break;
    default:
      voxdag::fuzz::lossless_mode(in);
  }
  return 0;
}
