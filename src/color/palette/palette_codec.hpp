// palette_codec.hpp (private) — the palette color codec: lossless, randomly accessible, for
// streams with few distinct colors (a global palette, blocks of variable length with local
// palettes and variable index widths, after Dado et al., EG 2016).
//
// Reached at run time through find_codec("palette"); this header gives the registry the
// singleton and tests the layout constants. The payload layout is specified in docs/codecs.md
// ("palette — payload, version 1").
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/bytes.hpp"
#include "voxdag/color_stream.hpp"

namespace voxdag {

inline constexpr std::uint32_t kPaletteMagic = 0x314c4150u;  // "PAL1"
inline constexpr std::uint32_t kPaletteVersion = 1;
inline constexpr std::size_t kPaletteHeaderBytes = 40;
inline constexpr std::uint32_t kPaletteMacroSize = 16384;   // colors per macro block
inline constexpr std::uint32_t kPaletteMaxColors = 65536;   // distinct colors, at most
inline constexpr std::size_t kPaletteBlockHeaderBytes = 6;  // 48-bit block headers
inline constexpr std::size_t kPalettePadding = 8;           // zero bytes after the bit stream

// The palette codec singleton ("palette"). It takes no options (""). encode() fails with
// kInvalidArgument when the stream holds more than kPaletteMaxColors distinct colors (the
// message says how many were seen), so callers choosing a lossless codec can move on.
const ColorCodec& palette_codec();

}  // namespace voxdag
