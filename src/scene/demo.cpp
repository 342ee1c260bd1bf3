// demo_voxels: a procedural colored scene that needs no input file.
//
// Rolling terrain (grass to rock to snow by height), a sphere with a hue gradient, and a torus in
// a checker pattern. Only surface voxels are kept: a voxel is emitted when it is inside a shape
// and one of its 6 neighbours is outside it.
#include <algorithm>
#include <cmath>
#include <functional>

#include "voxdag/scene.hpp"

namespace voxdag {
namespace {

Rgb8 lerp(Rgb8 a, Rgb8 b, double t) {
  t = std::clamp(t, 0.0, 1.0);
  auto mix = [t](std::uint8_t u, std::uint8_t v) {
    return static_cast<std::uint8_t>(std::lround(u + (v - u) * t));
  };
  return {mix(a.r, b.r), mix(a.g, b.g), mix(a.b, b.b)};
}

Rgb8 hue(double h) {
  h = (h - std::floor(h)) * 6.0;
  const double f = h - std::floor(h);
  const auto q = static_cast<std::uint8_t>(std::lround(255 * (1 - f)));
  const auto t = static_cast<std::uint8_t>(std::lround(255 * f));
  switch (static_cast<int>(h)) {
    case 0:
      return {255, t, 0};
    case 1:
      return {q, 255, 0};
    case 2:
      return {0, 255, t};
    case 3:
      return {0, q, 255};
    case 4:
      return {t, 0, 255};
    default:
      return {255, 0, q};
  }
}

// Adds the surface voxels of the solid `inside` within the box [lo, hi).
void add_surface(VoxelSet& v, const std::function<bool(int, int, int)>& inside,
                 const std::function<Rgb8(int, int, int)>& color, int lo[3], int hi[3]) {
  const int n = static_cast<int>(v.resolution());
  for (int z = std::max(lo[2], 0); z < std::min(hi[2], n); ++z)
    for (int y = std::max(lo[1], 0); y < std::min(hi[1], n); ++y)
      for (int x = std::max(lo[0], 0); x < std::min(hi[0], n); ++x) {
        if (!inside(x, y, z)) continue;
        if (inside(x - 1, y, z) && inside(x + 1, y, z) && inside(x, y - 1, z) &&
            inside(x, y + 1, z) && inside(x, y, z - 1) && inside(x, y, z + 1))
          continue;
        v.add(x, y, z, color(x, y, z));
      }
}

}  // namespace

VoxelSet demo_voxels(std::uint32_t levels) {
  VoxelSet v;
  v.levels = std::clamp(levels, kMinLevels, 12u);
  const int n = static_cast<int>(v.resolution());
  const double s = n / 256.0;  // shapes are designed on a 256 grid

  // Terrain: a height field over x, y (z is up), filled down to the lowest neighbour.
  auto height = [&](int x, int y) {
    const double u = x / s, w = y / s;
    return s * (40 + 14 * std::sin(u * 0.045) * std::cos(w * 0.038) + 6 * std::sin((u + w) * 0.11));
  };
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const double h = height(x, y);
      double low = h;
      for (auto [dx, dy] : {std::pair{-1, 0}, {1, 0}, {0, -1}, {0, 1}}) {
        const int nx = std::clamp(x + dx, 0, n - 1), ny = std::clamp(y + dy, 0, n - 1);
        low = std::min(low, height(nx, ny));
      }
      const int top = std::clamp(static_cast<int>(h), 0, n - 1);
      const int bottom = std::clamp(static_cast<int>(low) - 1, 0, top);
      for (int z = bottom; z <= top; ++z) {
        const double t = (z / s - 26) / 34;  // 0 at valleys, 1 at peaks
        Rgb8 c = t < 0.5 ? lerp({60, 130, 50}, {120, 110, 90}, t * 2)
                         : lerp({120, 110, 90}, {240, 240, 245}, (t - 0.5) * 2);
        if (((x / 3) ^ (y / 5)) % 7 == 0) c = lerp(c, {30, 80, 30}, 0.4);  // texture noise
        v.add(x, y, z, c);
      }
    }

  // A sphere with a hue gradient around its axis.
  const double cx = 160 * s, cy = 110 * s, cz = 110 * s, r = 42 * s;
  int slo[3] = {static_cast<int>(cx - r - 2), static_cast<int>(cy - r - 2),
                static_cast<int>(cz - r - 2)};
  int shi[3] = {static_cast<int>(cx + r + 2), static_cast<int>(cy + r + 2),
                static_cast<int>(cz + r + 2)};
  add_surface(
      v,
      [&](int x, int y, int z) {
        const double dx = x + 0.5 - cx, dy = y + 0.5 - cy, dz = z + 0.5 - cz;
        return dx * dx + dy * dy + dz * dz <= r * r;
      },
      [&](int x, int y, int z) {
        const double a = std::atan2(y + 0.5 - cy, x + 0.5 - cx) / (2 * M_PI);
        return lerp(hue(a), {255, 255, 255}, (z + 0.5 - cz) / r * 0.5);
      },
      slo, shi);

  // A torus lying flat, in a red/white checker.
  const double tx = 80 * s, ty = 170 * s, tz = 90 * s, R = 36 * s, tr = 12 * s;
  int tlo[3] = {static_cast<int>(tx - R - tr - 2), static_cast<int>(ty - R - tr - 2),
                static_cast<int>(tz - tr - 2)};
  int thi[3] = {static_cast<int>(tx + R + tr + 2), static_cast<int>(ty + R + tr + 2),
                static_cast<int>(tz + tr + 2)};
  add_surface(
      v,
      [&](int x, int y, int z) {
        const double dx = x + 0.5 - tx, dy = y + 0.5 - ty, dz = z + 0.5 - tz;
        const double q = std::sqrt(dx * dx + dy * dy) - R;
        return q * q + dz * dz <= tr * tr;
      },
      [&](int x, int y, int z) {
        const int k = static_cast<int>(std::floor(x / (6 * s)) + std::floor(y / (6 * s)) +
                                       std::floor(z / (6 * s)));
        return (k & 1) ? Rgb8{200, 30, 40} : Rgb8{245, 240, 230};
      },
      tlo, thi);

  // Shapes overlap the terrain; later shapes paint over.
  (void)v.normalize(DuplicateRule::kLast);
  return v;
}

}  // namespace voxdag
