// block_decoder.hpp (private) — decoding one block of an accepted block payload, and the
// payload's ColorDecoder (its entry points, open_block_payload and verify_block_payload, are
// declared in block_codec.hpp).
#pragma once

#include <cstdint>
#include <span>

#include "block_payload.hpp"
#include "block_transform.hpp"

namespace voxdag::block {

// Decodes block b of the payload `v` was parsed from into `out` (the block's colors: out.size()
// is the block's length). `trees` are the payload's position trees; `keys` gives the slots'
// Morton codes (called once, for a Morton-keyed payload). Returns false when the coded bytes are
// inconsistent (then `out` holds black). No allocation once this thread's scratch is warm;
// thread-safe (per-thread scratch).
bool decode_block(const PayloadView& v, std::span<const std::uint8_t> payload,
                  const PositionTrees& trees, const BlockKeySource& keys, std::uint64_t b,
                  std::span<Rgb8> out);

}  // namespace voxdag::block
