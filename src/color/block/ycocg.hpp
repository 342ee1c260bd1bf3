// ycocg.hpp (private) — the block codec's color space: RGB8 <-> YCoCg in floats (lossy mode).
//
// Y = (R+2G+B)/4, Co = (R−B)/2, Cg = (2G−R−B)/4 and its exact inverse, rounded to the nearest
// integer and clamped to [0, 255] on the way back. Pure inline functions; thread-safe.
#pragma once

#include <cmath>
#include <cstdint>

#if defined(__SSE4_1__)
#include <immintrin.h>
#endif

#include "block_transform.hpp"  // Vec3f
#include "coef_coder.hpp"       // Vec4f
#include "voxdag/srgb.hpp"      // Rgb8

namespace voxdag::block {

// The color's Y, Co, Cg.
inline Vec3f to_ycocg(Rgb8 c) {
  const float r = c.r, g = c.g, b = c.b;
  return {(r + 2 * g + b) * 0.25f, (r - b) * 0.5f, (2 * g - r - b) * 0.25f};
}

// v rounded to the nearest integer (ties to even) and clamped to [0, 255].
inline std::uint8_t to_u8(float v) {
  const float x = std::nearbyint(v);
  return static_cast<std::uint8_t>(x < 0 ? 0 : (x > 255 ? 255 : x));
}

// The RGB8 color of a (reconstructed) Y, Co, Cg value.
inline Rgb8 to_rgb(const Vec3f& v) {
  return {to_u8(v[0] + v[1] - v[2]), to_u8(v[0] + v[2]), to_u8(v[0] - v[1] - v[2])};
}

// The same for the fused decoder's node values (lanes Y, Co, Cg, padding 0), bit-identical to
// to_rgb(Vec3f) for every finite value (the tests hold it to that): with SSE4.1 the three sums in
// one register, (Y + Co) − Cg, (Y + Cg) − 0, (Y − Co) − Cg, rounded to even and clamped.
inline Rgb8 to_rgb(const Vec4f& v) {
#if defined(__SSE4_1__)
  const __m128 x = v;
  const __m128 y = _mm_shuffle_ps(x, x, _MM_SHUFFLE(0, 0, 0, 0));
  const __m128 neg2 = _mm_castsi128_ps(_mm_set_epi32(0, static_cast<int>(0x80000000u), 0, 0));
  const __m128 d = _mm_xor_ps(_mm_shuffle_ps(x, x, _MM_SHUFFLE(3, 1, 2, 1)), neg2);  // Co Cg −Co
  const __m128 keep02 = _mm_castsi128_ps(_mm_set_epi32(0, -1, 0, -1));
  const __m128 e = _mm_and_ps(_mm_shuffle_ps(x, x, _MM_SHUFFLE(0, 2, 0, 2)), keep02);  // Cg 0 Cg
  __m128 t =
      _mm_round_ps(_mm_sub_ps(_mm_add_ps(y, d), e), _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  t = _mm_min_ps(_mm_max_ps(t, _mm_setzero_ps()), _mm_set1_ps(255.0f));
  __m128i i = _mm_cvttps_epi32(t);
  i = _mm_packus_epi16(_mm_packus_epi32(i, i), i);
  const auto w = static_cast<std::uint32_t>(_mm_cvtsi128_si32(i));
  return {static_cast<std::uint8_t>(w), static_cast<std::uint8_t>(w >> 8),
          static_cast<std::uint8_t>(w >> 16)};
#else
  return {to_u8(v[0] + v[1] - v[2]), to_u8(v[0] + v[2]), to_u8(v[0] - v[1] - v[2])};
#endif
}

}  // namespace voxdag::block
