// bc1_codec.hpp (private) — the bc1 color codec: DXT1-style blocks of 16 consecutive colors.
//
// Reached at run time through find_codec("bc1"); this header gives the registry the singleton
// and tests the layout constants. The payload layout is specified in docs/codecs.md ("bc1 —
// payload, version 1").
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/bytes.hpp"
#include "voxdag/color_stream.hpp"

namespace voxdag {

inline constexpr std::uint32_t kBc1Magic = 0x53314342u;  // "BC1S"
inline constexpr std::uint32_t kBc1Version = 1;
inline constexpr std::size_t kBc1HeaderBytes = 16;

// The bc1 codec singleton ("bc1"). It takes no options ("" only).
const ColorCodec& bc1_codec();

}  // namespace voxdag
