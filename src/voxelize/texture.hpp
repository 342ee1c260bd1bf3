// Texture sampling for the voxelizer (private header): box-filtered linear-light mip chains and
// trilinear fetches with glTF wrap modes.
#pragma once

#include <cstdint>
#include <vector>

#include "voxdag/mesh.hpp"

namespace voxdag::texture {

// One mip level: w × h RGBA8 texels (sRGB color, linear alpha), row 0 at the top.
struct Level {
  std::uint32_t w = 0, h = 0;
  const std::uint8_t* rgba = nullptr;
  std::vector<std::uint8_t> storage;  // levels >= 1 own their texels
};

// Level 0 points into the Image it was built from, which must outlive the chain.
struct MipChain {
  std::vector<Level> levels;
};

// Box-filtered chain down to 1×1, averaged in linear light (alpha linearly). Odd sizes clamp
// the 2×2 footprint at the last row/column. O(texels).
MipChain build_mips(const Image& img);

// Linear RGB at texture coordinates (u, v), bilinear at the two levels around `lod` (log2 of the
// footprint in level-0 texels) and blended between them. Any finite u, v; no allocation.
void fetch(const MipChain& chain, WrapMode wu, WrapMode wv, float u, float v, float lod,
           float out[3]);

}  // namespace voxdag::texture
