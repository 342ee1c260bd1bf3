// Texture sampling for the voxelizer (private header): box-filtered linear-light mip chains and
// trilinear fetches with glTF wrap modes.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "voxdag/srgb.hpp"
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
  bool alpha_weighted = false;  // colors are means over the texels' alpha (see build_mips)
};

// Box-filtered chain down to 1×1, averaged in linear light (alpha linearly). Odd sizes clamp
// the 2×2 footprint at the last row/column. With `alpha_weighted` (the image of an alpha-tested
// material) a coarser texel's color is the alpha-weighted mean of its four, so transparent
// texels' colors do not bleed into the opaque ones; four equal alphas give the plain mean.
// O(texels).
MipChain build_mips(const Image& img, bool alpha_weighted = false);

namespace detail {

// sRGB byte -> linear, a local copy so that the fetches inline it. Built on first use (not at
// static initialization, whose order across files is unspecified).
inline const float* linear_table() {
  struct Table {
    float v[256];
    Table() {
      for (int i = 0; i < 256; ++i) v[i] = srgb_to_linear(static_cast<std::uint8_t>(i));
    }
  };
  static const Table table;
  return table.v;
}

// Brings a coordinate into a small range with the same wrapped result, so that integer
// conversions below cannot overflow whatever the mesh's texture coordinates are.
inline float reduce(float u, WrapMode m) {
  switch (m) {
    case WrapMode::kRepeat:
      return u - std::floor(u);
    case WrapMode::kMirror:
      return u - 2.0f * std::floor(0.5f * u);
    case WrapMode::kClamp:
    default:
      return std::clamp(u, -1.0f, 2.0f);
  }
}

inline int wrap(int i, int n, WrapMode m) {
  switch (m) {
    case WrapMode::kRepeat:
      return ((i % n) + n) % n;
    case WrapMode::kMirror: {
      const int p = ((i % (2 * n)) + 2 * n) % (2 * n);
      return p < n ? p : 2 * n - 1 - p;
    }
    case WrapMode::kClamp:
    default:
      return std::clamp(i, 0, n - 1);
  }
}

// Bilinear fetch of linear RGB and alpha (0-1) at one level; u, v already reduced.
inline void bilinear(const float* lin, const Level& l, bool weighted, WrapMode wu, WrapMode wv,
                     float u, float v, float out[4]) {
  const float x = u * static_cast<float>(l.w) - 0.5f, y = v * static_cast<float>(l.h) - 0.5f;
  const float fx0 = std::floor(x), fy0 = std::floor(y);
  const float fx = x - fx0, fy = y - fy0;
  const int n = static_cast<int>(l.w), m = static_cast<int>(l.h);
  int x0 = static_cast<int>(fx0), x1 = x0 + 1, y0 = static_cast<int>(fy0), y1 = y0 + 1;
  // Every wrap mode is the identity inside the image; the common case skips the divisions.
  if (x0 < 0 || x1 >= n) {
    x0 = wrap(x0, n, wu);
    x1 = wrap(x1, n, wu);
  }
  if (y0 < 0 || y1 >= m) {
    y0 = wrap(y0, m, wv);
    y1 = wrap(y1, m, wv);
  }
  const std::uint8_t* a = l.rgba + (std::size_t(y0) * l.w + x0) * 4;
  const std::uint8_t* b = l.rgba + (std::size_t(y0) * l.w + x1) * 4;
  const std::uint8_t* c = l.rgba + (std::size_t(y1) * l.w + x0) * 4;
  const std::uint8_t* d = l.rgba + (std::size_t(y1) * l.w + x1) * 4;
  float wa = (1 - fx) * (1 - fy), wb = fx * (1 - fy), wc = (1 - fx) * fy, wd = fx * fy;
  out[3] = (wa * a[3] + wb * b[3] + wc * c[3] + wd * d[3]) * (1.0f / 255);
  // Alpha-weighted chains: the color of the opaque part of the footprint (plain when opaque).
  if (weighted && (a[3] & b[3] & c[3] & d[3]) != 255) {
    const float s = wa * a[3] + wb * b[3] + wc * c[3] + wd * d[3];
    if (s > 0) {
      wa *= a[3] / s, wb *= b[3] / s, wc *= c[3] / s, wd *= d[3] / s;
    }
  }
  for (int k = 0; k < 3; ++k) {
    out[k] = wa * lin[a[k]] + wb * lin[b[k]] + wc * lin[c[k]] + wd * lin[d[k]];
  }
}

}  // namespace detail

// Linear RGB and alpha (out[3], 0-1: the mean coverage over the footprint, since the levels
// average alpha) at texture coordinates (u, v), bilinear at the two levels around `lod` (log2 of
// the footprint in level-0 texels) and blended between them. Any finite u, v; no allocation.
// Inline: the voxelizer calls it once per (triangle, voxel) piece.
inline void fetch(const MipChain& chain, WrapMode wu, WrapMode wv, float u, float v, float lod,
                  float out[4]) {
  u = detail::reduce(u, wu);
  v = detail::reduce(v, wv);
  const int top = static_cast<int>(chain.levels.size()) - 1;
  lod = std::clamp(lod, 0.0f, static_cast<float>(top));
  const int l0 = static_cast<int>(lod);
  const int l1 = std::min(l0 + 1, top);
  const float f = lod - static_cast<float>(l0);
  const float* lin = detail::linear_table();
  detail::bilinear(lin, chain.levels[l0], chain.alpha_weighted, wu, wv, u, v, out);
  if (f > 1e-3f && l1 != l0) {
    float o1[4];
    detail::bilinear(lin, chain.levels[l1], chain.alpha_weighted, wu, wv, u, v, o1);
    for (int k = 0; k < 4; ++k) out[k] = (1 - f) * out[k] + f * o1[k];
  }
}

}  // namespace voxdag::texture
