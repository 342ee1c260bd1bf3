// Mip chains and trilinear texture fetches (see texture.hpp).
#include "voxelize/texture.hpp"

#include <algorithm>
#include <cmath>

#include "voxdag/srgb.hpp"

namespace voxdag::texture {

MipChain build_mips(const Image& img, bool alpha_weighted) {
  const float* lin = detail::linear_table();
  MipChain chain;
  chain.alpha_weighted = alpha_weighted;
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
        const int asum = t[0][3] + t[1][3] + t[2][3] + t[3][3];
        const bool equal = t[0][3] == t[1][3] && t[1][3] == t[2][3] && t[2][3] == t[3][3];
        for (int c = 0; c < 3; ++c) {
          if (alpha_weighted && !equal) {
            float s = 0;
            for (int k = 0; k < 4; ++k) s += lin[t[k][c]] * static_cast<float>(t[k][3]);
            o[c] = linear_to_srgb(s / static_cast<float>(asum));  // asum > 0: not all equal
            continue;
          }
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

}  // namespace voxdag::texture
