// Mip chains and trilinear texture fetches (see texture.hpp).
#include "voxelize/texture.hpp"

#include <algorithm>
#include <cmath>

#include "voxdag/color.hpp"

namespace voxdag::texture {
namespace {

// sRGB byte -> linear, a local copy so that the fetches inline it. Built on first use (not at
// static initialization, whose order across files is unspecified).
const float* linear_table() {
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
float reduce(float u, WrapMode m) {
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

int wrap(int i, int n, WrapMode m) {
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

// Bilinear fetch of linear RGB at one level; u, v already reduced.
void bilinear(const float* lin, const Level& l, WrapMode wu, WrapMode wv, float u, float v,
              float out[3]) {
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
  const float wa = (1 - fx) * (1 - fy), wb = fx * (1 - fy), wc = (1 - fx) * fy, wd = fx * fy;
  for (int k = 0; k < 3; ++k) {
    out[k] = wa * lin[a[k]] + wb * lin[b[k]] + wc * lin[c[k]] + wd * lin[d[k]];
  }
}

}  // namespace

MipChain build_mips(const Image& img) {
  const float* lin = linear_table();
  MipChain chain;
  Level base;
  base.w = img.width;
  base.h = img.height;
  base.rgba = img.rgba.data();
  chain.levels.push_back(std::move(base));
  while (chain.levels.back().w > 1 || chain.levels.back().h > 1) {
    const Level& src = chain.levels.back();
    Level dst;
    dst.w = std::max(1u, src.w / 2);
    dst.h = std::max(1u, src.h / 2);
    dst.storage.resize(std::size_t{dst.w} * dst.h * 4);
    for (std::uint32_t y = 0; y < dst.h; ++y) {
      const std::uint32_t y0 = std::min(2 * y, src.h - 1), y1 = std::min(2 * y + 1, src.h - 1);
      for (std::uint32_t x = 0; x < dst.w; ++x) {
        const std::uint32_t x0 = std::min(2 * x, src.w - 1), x1 = std::min(2 * x + 1, src.w - 1);
        const std::uint8_t* t[4] = {src.rgba + (std::size_t{y0} * src.w + x0) * 4,
                                    src.rgba + (std::size_t{y0} * src.w + x1) * 4,
                                    src.rgba + (std::size_t{y1} * src.w + x0) * 4,
                                    src.rgba + (std::size_t{y1} * src.w + x1) * 4};
        std::uint8_t* o = dst.storage.data() + (std::size_t{y} * dst.w + x) * 4;
        for (int c = 0; c < 3; ++c) {
          const float s = lin[t[0][c]] + lin[t[1][c]] + lin[t[2][c]] + lin[t[3][c]];
          o[c] = linear_to_srgb(0.25f * s);
        }
        o[3] = static_cast<std::uint8_t>((t[0][3] + t[1][3] + t[2][3] + t[3][3] + 2) / 4);
      }
    }
    dst.rgba = dst.storage.data();
    chain.levels.push_back(std::move(dst));
  }
  return chain;
}

void fetch(const MipChain& chain, WrapMode wu, WrapMode wv, float u, float v, float lod,
           float out[3]) {
  u = reduce(u, wu);
  v = reduce(v, wv);
  const int top = static_cast<int>(chain.levels.size()) - 1;
  lod = std::clamp(lod, 0.0f, static_cast<float>(top));
  const int l0 = static_cast<int>(lod);
  const int l1 = std::min(l0 + 1, top);
  const float f = lod - static_cast<float>(l0);
  const float* lin = linear_table();
  bilinear(lin, chain.levels[l0], wu, wv, u, v, out);
  if (f > 1e-3f && l1 != l0) {
    float o1[3];
    bilinear(lin, chain.levels[l1], wu, wv, u, v, o1);
    for (int k = 0; k < 3; ++k) out[k] = (1 - f) * out[k] + f * o1[k];
  }
}

}  // namespace voxdag::texture
